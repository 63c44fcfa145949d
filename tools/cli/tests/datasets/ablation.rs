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
    // The three parts of the default update, each taken out, and each alone on the plain EKF
    // (single updates at the current estimate, Gaussian loss).
    let with = |iterations: u32, linearisation: Linearisation, cauchy: f64| {
        let mut f = base.filter;
        f.update_iterations = iterations;
        f.linearisation = linearisation;
        f.cauchy_half_weight_nis = cauchy;
        MrclamConfig { filter: f, ..base }
    };
    let (fej, current) = (Linearisation::FirstEstimates, Linearisation::Current);
    row("without iterated updates", &with(1, fej, 1.0));
    row("without fej", &with(5, current, 1.0));
    row("without cauchy loss", &with(5, fej, 0.0));
    row("plain ekf", &with(1, current, 0.0));
    row("plain + iterated updates", &with(5, current, 0.0));
    row("plain + fej", &with(1, fej, 0.0));
    row("plain + cauchy loss", &with(1, current, 1.0));
    row(
        "plain + oc-ekf",
        &with(1, Linearisation::ObservabilityConstrained, 0.0),
    );
    // The OC-EKF's projection in every iteration, with the defaults' other two parts.
    row(
        "defaults with the oc-ekf",
        &with(5, Linearisation::ObservabilityConstrained, 1.0),
    );
    for cauchy in [0.5, 2.0, 4.0] {
        row(
            &format!("cauchy half-weight nis {cauchy}"),
            &with(5, fej, cauchy),
        );
    }
    for iterations in [2, 3, 10] {
        row(
            &format!("iterations {iterations}"),
            &with(iterations, fej, 1.0),
        );
    }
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
    // The time-stamp jitter term of R (off in the defaults: see README).
    for stamp_sigma_s in [0.05, 0.1] {
        let mut f = base.filter;
        f.stamp_sigma_s = stamp_sigma_s;
        row(
            &format!("stamp σ {stamp_sigma_s} s"),
            &MrclamConfig { filter: f, ..base },
        );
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
    c.filter.update_iterations = 1;
    c.filter.linearisation = Linearisation::ObservabilityConstrained;
    row("range distortion + oc-ekf, single updates", &c);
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
