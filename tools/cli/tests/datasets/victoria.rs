//! Victoria Park tuning runs on the first minutes (ignored: prints GPS RMSE per configuration).

use kalmap_cli::dataset::{self, victoria_park};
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
