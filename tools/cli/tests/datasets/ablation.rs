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
    let with = |iterations: u32, linearisation: Linearisation, cauchy: f64| {
        let mut f = base.filter;
        f.update_iterations = iterations;
        f.linearisation = linearisation;
        f.cauchy_half_weight_nis = cauchy;
        MrclamConfig { filter: f, ..base }
    };
    let calibrated = |config: &MrclamConfig, w_scale: f64, range_distortion: [f64; 2]| {
        let mut c = *config;
        c.calibration.w_scale = w_scale;
        c.calibration.range_distortion = range_distortion;
        c
    };
    let (oc, fej, current) = (
        Linearisation::ObservabilityConstrained,
        Linearisation::FirstEstimates,
        Linearisation::Current,
    );
    let (none, fitted) = ([0.0, 0.0], FITTED_RANGE_DISTORTION);
    // The three parts of the defaults, each taken out ...
    row("without the oc-ekf (plain)", &with(1, current, 0.0));
    row("fej instead of the oc-ekf", &with(1, fej, 0.0));
    row(
        "without the range correction",
        &calibrated(&base, 0.97, none),
    );
    row(
        "w_scale 0.91 (all commands)",
        &calibrated(&base, 0.91, fitted),
    );
    // ... and each alone on the plain EKF with ω 0.91 (the gain over all commands, short ones
    // included) and no range correction.
    let plain = calibrated(&with(1, current, 0.0), 0.91, none);
    row("plain ekf, w_scale 0.91", &plain);
    row("plain + oc-ekf", &calibrated(&base, 0.91, none));
    row(
        "plain + range correction",
        &calibrated(&plain, 0.91, fitted),
    );
    row("plain + w_scale 0.97", &calibrated(&plain, 0.97, none));
    // What the defaults leave out: iterated updates and a Cauchy loss, alone, together, and
    // with FEJ, ω scale 0.91 and no range correction.
    row("+ iterated updates (5)", &with(5, oc, 0.0));
    row("+ cauchy loss", &with(1, oc, 1.0));
    row("+ both", &with(5, oc, 1.0));
    row(
        "5 iter + cauchy + fej, w 0.91",
        &calibrated(&with(5, fej, 1.0), 0.91, none),
    );
    for w_scale in [0.94, 0.96, 0.98, 1.0] {
        row(
            &format!("w_scale {w_scale}"),
            &calibrated(&base, w_scale, fitted),
        );
    }
    // No calibration but Dataset1's erratum fix, then one part of it at a time.
    let only = |f: fn(&mut Calibration)| {
        let mut c = Calibration {
            fix_known_errata: true,
            ..Calibration::default()
        };
        f(&mut c);
        MrclamConfig {
            calibration: c,
            ..base
        }
    };
    row("no calibration", &only(|_| {}));
    row("lag only", &only(|c| c.control_delay_s = 0.2));
    row(
        "scales only",
        &only(|c| {
            c.v_scale = 0.93;
            c.w_scale = 0.97
        }),
    );
    row("meas delay only", &only(|c| c.measurement_delay_s = 0.05));
    row(
        "range correction only",
        &only(|c| c.range_distortion = FITTED_RANGE_DISTORTION),
    );
    for (r, b) in [
        (0.2, 0.0124),
        (0.3, 0.0124),
        (0.4, 0.0124),
        (0.6, 0.0124),
        (0.5, 0.01),
        (0.5, 0.015),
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
    // The time-stamp jitter term of R (off in the defaults: see README).
    for stamp_sigma_s in [0.05, 0.1] {
        let mut f = base.filter;
        f.stamp_sigma_s = stamp_sigma_s;
        row(
            &format!("stamp σ {stamp_sigma_s} s"),
            &MrclamConfig { filter: f, ..base },
        );
    }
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
