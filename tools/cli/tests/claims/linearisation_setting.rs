//! A scenario's `linearisation` reaches the filter unless `--linearisation` overrides it: the
//! flag's default once silently replaced the TOML's choice with `current`.

use super::eval_json::{dataset6, eval_slam};
use std::path::Path;

fn eval(scenario: &Path, flag: Option<&str>) -> serde_json::Value {
    let dataset = format!("sim:{}", scenario.display());
    match flag {
        Some(linearisation) => eval_slam(&dataset, &["--linearisation", linearisation]),
        None => eval_slam(&dataset, &[]),
    }
}

/// The figures that depend on the filter's arithmetic (not `wall_s`).
fn figures(report: &serde_json::Value) -> [f64; 3] {
    ["position_rmse_m", "heading_rmse_rad", "nees_mean"].map(|key| {
        report[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} in {report}"))
    })
}

#[test]
fn a_scenario_file_chooses_the_linearisation_and_the_flag_overrides_it() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/example.toml");
    let text = std::fs::read_to_string(&example).expect("read the example scenario");
    // Top-level keys must come before the first table.
    let fej = format!("linearisation = \"first-estimates\"\n{text}");
    let dir = std::env::temp_dir().join(format!("kalmap-linearisation-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let plain_path = dir.join("plain.toml");
    let fej_path = dir.join("fej.toml");
    std::fs::write(&plain_path, &text).expect("write scenario");
    std::fs::write(&fej_path, fej).expect("write scenario");

    let plain = figures(&eval(&plain_path, None));
    let from_file = figures(&eval(&fej_path, None));
    let from_flag = figures(&eval(&plain_path, Some("first-estimates")));
    let overridden = figures(&eval(&fej_path, Some("current")));
    std::fs::remove_dir_all(&dir).ok();

    assert_ne!(plain, from_file, "FEJ from the file changes the estimate");
    assert_eq!(from_file, from_flag, "the file's FEJ is the flag's FEJ");
    assert_eq!(
        overridden, plain,
        "--linearisation current overrides the file"
    );
}

#[test]
fn mrclam_reports_its_default_update_and_the_flag_overrides_the_linearisation() {
    let run = |extra: &[&str]| eval_slam(&dataset6(), &[&["--robot", "3"], extra].concat());
    let default = run(&[]);
    assert_eq!(default["linearisation"], "observability-constrained");
    assert_eq!(default["update_iterations"], 1);
    assert_eq!(default["cauchy_half_weight_nis"], 0.0);
    let current = run(&["--linearisation", "current"]);
    assert_eq!(current["linearisation"], "current");
    assert_ne!(figures(&default), figures(&current));
}
