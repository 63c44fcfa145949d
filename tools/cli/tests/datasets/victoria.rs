//! Victoria Park tuning runs on the first minutes (ignored: prints GPS RMSE per configuration).

use kalmap_cli::dataset::{self, victoria_park};
use kalmap_ekf::Linearisation;
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/victoria_park/rfs_slam_processed")
}

fn row(name: &str, config: &victoria_park::VictoriaConfig) {
    let data = victoria_park::load(&dir(), config).expect("reads");
    let setup = victoria_park::setup(&data, config);
    let run = dataset::run(&data.spec, setup).expect("runs");
    let r = dataset::report::score(&data.spec, &run);
    println!(
        "{name:<40} gps {:.2} m  landmarks {}  used {}  {:.2} s",
        r.gps_rmse_m.unwrap_or(f64::NAN),
        r.core.landmarks_mapped,
        r.core.observations_used,
        r.core.wall_s
    );
}

#[test]
#[ignore = "prints Victoria Park tuning rows"]
fn victoria_tuning() {
    let end_s = std::env::var("VP_END_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .or(Some(200.0));
    let base = victoria_park::VictoriaConfig {
        end_s,
        ..Default::default()
    };
    row("defaults", &base);
    let mut dr = base;
    dr.limits.min_m = 1e9;
    row("dead reckoning", &dr);
    for (r, b) in [(0.5, 0.01), (0.5, 0.02), (1.0, 0.02), (1.0, 0.035)] {
        let mut c = base;
        c.filter.range_sigma_m = r;
        c.filter.bearing_sigma_rad = b;
        row(&format!("σr {r} σb {b}"), &c);
    }
    for k in [10.0, 0.1] {
        let mut c = base;
        c.noise.speed_density *= k;
        c.noise.steering_density *= k;
        row(&format!("control noise x{k}"), &c);
    }
}

/// The compressed EKF (Victoria Park's default) against the dense filter on the first 400 s:
/// the same association decisions and the same estimate to rounding.
#[test]
fn compressed_filter_equals_the_dense_one_on_victoria_park() {
    let compressed = victoria_park::VictoriaConfig {
        end_s: Some(400.0),
        ..Default::default()
    };
    assert!(compressed.compressed, "the default");
    let dense = victoria_park::VictoriaConfig {
        compressed: false,
        ..compressed
    };
    let data = victoria_park::load(&dir(), &compressed).expect("reads");
    let a = dataset::run(&data.spec, victoria_park::setup(&data, &dense)).expect("runs");
    let b = dataset::run(&data.spec, victoria_park::setup(&data, &compressed)).expect("runs");
    let (ea, eb) = (a.estimator.ekf(), b.estimator.ekf());
    assert_eq!(ea.global_updates(), 0);
    assert!(eb.global_updates() >= 10, "{}", eb.global_updates());
    let (ca, cb) = (ea.counters(), eb.counters());
    assert_eq!(ca.observations_used, cb.observations_used);
    assert_eq!(ca.landmarks_initialised, cb.landmarks_initialised);
    assert_eq!(ca.landmarks_removed, cb.landmarks_removed);
    assert!(
        ca.landmarks_removed > 100,
        "tentative landmarks removed in intervals"
    );
    assert_eq!(a.records.len(), b.records.len());
    let worst_pose_m = a.largest_position_difference_m(&b);
    eprintln!(
        "first 400 s: {} global updates, poses within {worst_pose_m:.1e} m",
        eb.global_updates()
    );
    assert!(worst_pose_m < 1e-6, "pose {worst_pose_m:e} m");
    let (ma, mb) = (ea.current_map(), eb.current_map());
    assert!(ma.len() > 100);
    assert_eq!(ma.len(), mb.len());
    for (x, y) in ma.iter().zip(mb.iter()) {
        assert_eq!(x.id, y.id);
        assert!(
            (x.position_m - y.position_m).norm() < 1e-6,
            "landmark {}",
            x.id
        );
        let relative = (x.cov_m2 - y.cov_m2).abs().max() / x.cov_m2.abs().max();
        assert!(relative < 1e-6, "landmark {} covariance {relative:e}", x.id);
    }
    // P itself, read through the last interval.
    let (pa, pb) = (
        ea.covariance_now().to_dense(),
        eb.covariance_now().to_dense(),
    );
    let relative = (&pa - &pb).abs().max() / pa.abs().max();
    assert!(relative < 1e-6, "P {relative:e}");
}

/// The whole run: the defaults (first-estimate Jacobians) within the GPS error a plain
/// maximum-likelihood EKF SLAM reaches (3.2 m), and better than the plain EKF's Jacobians.
#[test]
fn the_defaults_track_gps_and_first_estimates_beat_plain_jacobians_on_victoria_park() {
    // Measured: gps_rmse_m 3.03 m (283 landmarks) with the defaults, 4.53 m (284) with the
    // plain EKF, whose spurious heading information turns the map as it grows.
    let gps_rmse = |config: &victoria_park::VictoriaConfig| {
        let data = victoria_park::load(&dir(), config).expect("reads");
        let run = dataset::run(&data.spec, victoria_park::setup(&data, config)).expect("runs");
        let r = dataset::report::score(&data.spec, &run);
        let rmse = r.gps_rmse_m.expect("GPS to score against");
        let clean = r.gps_rmse_clean_m.expect("GPS to score against");
        eprintln!(
            "gps_rmse_m {rmse:.2}, without {} glitches {clean:.2}, median {:.2}",
            r.gps_glitches,
            r.gps_median_m.unwrap_or(f64::NAN)
        );
        // A glitch is a fix the vehicle cannot have made: a handful of the 4 466 fixes.
        assert!((1..=10).contains(&r.gps_glitches), "{}", r.gps_glitches);
        assert!(clean <= rmse);
        rmse
    };
    let defaults = victoria_park::VictoriaConfig::default();
    assert_eq!(defaults.filter.linearisation, Linearisation::FirstEstimates);
    let mut plain = defaults;
    plain.filter.linearisation = Linearisation::Current;
    let (fej, plain) = (gps_rmse(&defaults), gps_rmse(&plain));
    eprintln!("gps_rmse_m: first estimates {fej:.2}, plain {plain:.2}");
    assert!(fej <= 3.2, "{fej}");
    assert!(plain > 1.3 * fej, "plain {plain} against {fej}");
}
