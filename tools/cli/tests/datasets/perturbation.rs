//! The perturbation suite: MRCLAM Dataset6, every robot, slam and localization, with the
//! odometry's ω and v scales 10 % off the defaults and with a kidnap (the pose estimate moved
//! 2 m and 90° at 300 s). Targets: no run's position RMSE above twice the unperturbed run's,
//! and a kidnap recovered within 30 s of sim time. Prints the table.
//!
//! `cargo test --release -p kalmap-cli --test datasets perturbation -- --ignored --nocapture`

use crate::common::mrclam_dir;
use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_cli::dataset::{self, Kidnap};
use kalmap_ekf::Mode;
use nalgebra::Vector3;

const KIDNAP_AFTER_S: f64 = 300.0;

struct Outcome {
    rmse_m: f64,
    recoveries: u64,
    /// Seconds from the kidnap until the position error is back under the bound.
    recovered_after_s: Option<f64>,
}

fn run(robot: u32, mode: Mode, config: &MrclamConfig, kidnap: bool, bound_m: f64) -> Outcome {
    let data = mrclam::load(&mrclam_dir(6), robot, config).expect("dataset reads");
    let setup = mrclam::setup(&data, config, mode, None, None);
    let start_ns = setup.start_stamp_ns;
    let fault = kidnap.then(|| Kidnap {
        after_s: KIDNAP_AFTER_S,
        offset: Vector3::new(2.0, 0.0, std::f64::consts::FRAC_PI_2),
    });
    let run = dataset::run_with_kidnap(&data.spec, setup, fault, |_, _, _| {}).expect("runs");
    let report = dataset::report::score(&data.spec, &run);
    let truth = data.spec.truth.as_ref().expect("Dataset6 has ground truth");
    let kidnap_ns = start_ns + (KIDNAP_AFTER_S * 1e9) as u64;
    let recovered_after_s = run
        .records
        .iter()
        .filter(|r| r.stamp_ns > kidnap_ns)
        .find(|r| {
            truth
                .at(r.stamp_ns)
                .is_some_and(|t| (r.pose.xy() - t.xy()).norm() <= bound_m)
        })
        .map(|r| (r.stamp_ns - kidnap_ns) as f64 * 1e-9);
    Outcome {
        rmse_m: report.core.position_rmse_m,
        recoveries: run.estimator.recoveries(),
        recovered_after_s,
    }
}

#[test]
#[ignore = "release: 50 full Dataset6 runs (~10 s); prints the table"]
fn perturbation_suite_on_dataset6() {
    let defaults = MrclamConfig::default();
    let scaled = |v: f64, w: f64| {
        let mut c = defaults;
        c.calibration.v_scale *= v;
        c.calibration.w_scale *= w;
        c
    };
    let cases = [
        ("ω −10 %", scaled(1.0, 0.9)),
        ("ω +10 %", scaled(1.0, 1.1)),
        ("v −10 %", scaled(0.9, 1.0)),
        ("v +10 %", scaled(1.1, 1.0)),
    ];
    let mut misses = Vec::new();
    for mode in [Mode::Slam, Mode::Localization] {
        println!("{mode}: position RMSE (m) per robot; ! above twice the unperturbed run's");
        let base: Vec<f64> = (1..=5)
            .map(|r| run(r, mode, &defaults, false, 0.0).rmse_m)
            .collect();
        let row = |v: &[String]| v.join("  ");
        println!(
            "  {:<10} {}",
            "defaults",
            row(&base.iter().map(|b| format!("{b:.3} ")).collect::<Vec<_>>())
        );
        for (name, config) in &cases {
            let cells: Vec<String> = (1..=5u32)
                .map(|r| {
                    let rmse = run(r, mode, config, false, 0.0).rmse_m;
                    let b = base[r as usize - 1];
                    let miss = rmse.is_nan() || rmse > 2.0 * b;
                    if miss {
                        misses.push(format!("{mode} {name} robot {r}: {rmse:.3} > 2 × {b:.3}"));
                    }
                    format!("{rmse:.3}{}", if miss { "!" } else { " " })
                })
                .collect();
            println!("  {name:<10} {}", row(&cells));
        }
        // Recovered: the error back within twice the unperturbed RMSE (at least 0.3 m).
        let cells: Vec<String> = (1..=5u32)
            .map(|r| {
                let b = base[r as usize - 1];
                let o = run(r, mode, &defaults, true, (2.0 * b).max(0.3));
                let late = o.recovered_after_s.is_none_or(|s| s > 30.0);
                if late {
                    misses.push(format!(
                        "{mode} kidnap robot {r}: recovered after {:?} s",
                        o.recovered_after_s
                    ));
                }
                if o.rmse_m.is_nan() || o.rmse_m > 2.0 * b {
                    misses.push(format!(
                        "{mode} kidnap robot {r}: {:.3} > 2 × {b:.3}",
                        o.rmse_m
                    ));
                }
                format!(
                    "{:.3} ({} rec., back in {})",
                    o.rmse_m,
                    o.recoveries,
                    o.recovered_after_s
                        .map_or("never".to_owned(), |s| format!("{s:.1} s"))
                )
            })
            .collect();
        println!("  {:<10} {}", "kidnap", row(&cells));
    }
    assert!(
        misses.is_empty(),
        "{} misses:\n{}",
        misses.len(),
        misses.join("\n")
    );
}
