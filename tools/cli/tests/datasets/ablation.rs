//! What each improvement buys, on Dataset6 (all five robots). Ignored: prints the table.

use crate::common::run_mrclam;
use kalmap_cli::dataset::mrclam::MrclamConfig;
use kalmap_datasets::mrclam::{Calibration, FITTED_RANGE_DISTORTION};
use kalmap_ekf::{Linearisation, Mode};

fn row(name: &str, config: &MrclamConfig) {
    let mut cells = Vec::new();
    for robot in 1..=5 {
        let loc = run_mrclam(6, robot, Mode::Localization, config, None);
        let slam = run_mrclam(6, robot, Mode::Slam, config, None);
        cells.push(format!(
            "{:.3} {:.3} {:.3} {:4.1}",
            loc.core.position_rmse_m,
            slam.core.position_rmse_m,
            slam.core.landmark_rmse_m.unwrap_or(f64::NAN),
            slam.core.nees_mean
        ));
    }
    println!("{name:<28} | {}", cells.join(" | "));
}

#[test]
#[ignore = "prints the ablation table (a few seconds in release)"]
fn ablation_table() {
    let base = MrclamConfig::default();
    println!("config (loc slam lm slam-nees) per robot 1..5");
    row("defaults", &base);
    row(
        "no calibration",
        &MrclamConfig {
            calibration: Calibration::default(),
            ..base
        },
    );
    let only = |f: fn(&mut Calibration)| {
        let mut c = Calibration::default();
        f(&mut c);
        MrclamConfig {
            calibration: c,
            ..base
        }
    };
    row("lag only", &only(|c| c.control_delay_s = 0.2));
    row(
        "scale only",
        &only(|c| {
            c.v_scale = 0.93;
            c.w_scale = 0.91
        }),
    );
    row("meas delay only", &only(|c| c.measurement_delay_s = 0.05));
    for (r, b) in [
        (0.25, 0.0124),
        (0.35, 0.0124),
        (0.5, 0.0124),
        (0.35, 0.02),
        (0.5, 0.02),
    ] {
        let mut f = base.filter;
        f.range_sigma_m = r;
        f.bearing_sigma_rad = b;
        row(
            &format!("sigma r {r} b {b}"),
            &MrclamConfig { filter: f, ..base },
        );
    }
    // Iterated updates and the time-stamp jitter term of R (off in the defaults: see README).
    for (iterations, stamp_sigma_s) in
        [(2, 0.0), (5, 0.0), (10, 0.0), (1, 0.05), (1, 0.1), (5, 0.1)]
    {
        let mut f = base.filter;
        f.update_iterations = iterations;
        f.stamp_sigma_s = stamp_sigma_s;
        row(
            &format!("iekf {iterations} stamp σ {stamp_sigma_s} s"),
            &MrclamConfig { filter: f, ..base },
        );
    }
    // First-estimates Jacobians in slam (localization is unchanged by them).
    for (name, linearisation) in [
        ("fej", Linearisation::FirstEstimates),
        ("oc-ekf", Linearisation::ObservabilityConstrained),
    ] {
        let mut f = base.filter;
        f.linearisation = linearisation;
        row(name, &MrclamConfig { filter: f, ..base });
    }
    // The cameras' radial range distortion divided out (off in the defaults: see README),
    // with the range σ it leaves room for, and with the OC-EKF.
    let mut corrected = base;
    corrected.calibration.range_distortion = FITTED_RANGE_DISTORTION;
    row("range distortion", &corrected);
    for r in [0.3, 0.2] {
        let mut c = corrected;
        c.filter.range_sigma_m = r;
        row(&format!("range distortion σr {r}"), &c);
    }
    let mut c = corrected;
    c.filter.linearisation = Linearisation::ObservabilityConstrained;
    row("range distortion + oc-ekf", &c);
    if std::env::var_os("ABLATION_ALL").is_none() {
        return;
    }
    for k in [0.25, 0.5, 2.0, 4.0] {
        let mut n = base.noise;
        n.v_const *= k;
        n.v_per_v2 *= k;
        n.v_per_w2 *= k;
        n.w_const *= k;
        n.w_per_w2 *= k;
        row(
            &format!("odometry noise x{k}"),
            &MrclamConfig { noise: n, ..base },
        );
    }
}
