//! `kalmap eval --covariance`: MRCLAM runs the dense filter by default, the flag switches to the
//! compressed one, and the two give the same figures to rounding, on real data and simulated.

use super::eval_json::{dataset6, eval_slam};
use std::process::Command;

fn eval(extra: &[&str]) -> serde_json::Value {
    eval_slam(&dataset6(), &[&["--robot", "3"], extra].concat())
}

const FIGURES: [&str; 5] = [
    "position_rmse_m",
    "heading_rmse_rad",
    "landmark_rmse_m",
    "nees_mean",
    "nis_mean",
];

fn figure(report: &serde_json::Value, key: &str) -> f64 {
    report[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {report}"))
}

#[test]
fn the_covariance_flag_picks_the_filter_and_both_give_the_same_figures() {
    let default = eval(&[]);
    let dense = eval(&["--covariance", "dense"]);
    let compressed = eval(&["--covariance", "compressed"]);
    assert_eq!(default["covariance"], "dense");
    assert_eq!(dense["covariance"], "dense");
    assert_eq!(compressed["covariance"], "compressed");
    for key in FIGURES {
        let (d, c) = (figure(&dense, key), figure(&compressed, key));
        assert_eq!(figure(&default, key), d, "{key}: the default is dense");
        assert!(
            (d - c).abs() <= 1e-9 * d.abs(),
            "{key}: dense {d}, compressed {c}"
        );
    }
    assert_eq!(dense["observations_used"], compressed["observations_used"]);
    assert_eq!(dense["global_updates"], 0);

    // A simulated world takes it too (a scenario's `covariance`, which the flag overrides).
    let dense = eval_slam("sim:open-path", &["--covariance", "dense"]);
    let compressed = eval_slam("sim:open-path", &["--covariance", "compressed"]);
    for key in FIGURES {
        let (d, c) = (figure(&dense, key), figure(&compressed, key));
        assert!(
            (d - c).abs() <= 1e-9 * d.abs(),
            "sim {key}: dense {d}, compressed {c}"
        );
    }

    let unknown = Command::new(kalmap_test_support::bin("kalmap"))
        .args(["eval", "--covariance", "sparse"])
        .output()
        .expect("run kalmap eval");
    let stderr = String::from_utf8_lossy(&unknown.stderr);
    assert!(stderr.contains("expected dense or compressed"), "{stderr}");
}
