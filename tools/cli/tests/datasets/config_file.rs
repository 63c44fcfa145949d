//! `kalmap eval --print-config` and `--dataset-config FILE`: the documented defaults as a
//! file, read back as the same run; a file that changes some keys; flags over the file; bad
//! files refused with the file and the key.

use crate::common::{mrclam_dir, run_mrclam};
use kalmap_cli::dataset::mrclam::MrclamConfig;
use kalmap_ekf::{Linearisation, Mode};
use kalmap_test_support::eval_json;
use std::path::Path;
use std::process::{Command, Output};

fn kalmap_eval(args: &[&str]) -> Output {
    Command::new(kalmap_test_support::bin("kalmap"))
        .arg("eval")
        .args(args)
        .output()
        .expect("run kalmap eval")
}

fn printed_config(args: &[&str]) -> String {
    let out = kalmap_eval(&[args, &["--print-config"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

/// The report without its wall time.
fn scores(mut report: serde_json::Value) -> serde_json::Value {
    report.as_object_mut().expect("an object").remove("wall_s");
    report
}

fn dataset6() -> String {
    format!("mrclam:{}", mrclam_dir(6).display())
}

#[test]
fn the_printed_defaults_read_back_as_the_same_run() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let file = dir.path().join("defaults.toml");
    let dataset = dataset6();
    let printed = printed_config(&["--dataset", &dataset, "--robot", "2"]);
    for key in [
        "range_sigma_m = 0.5",
        "update_iterations = 1",
        "control_delay_s = 0.2",
    ] {
        assert!(printed.contains(key), "{key} in\n{printed}");
    }
    std::fs::write(&file, &printed).expect("written");
    let file_arg = file.display().to_string();
    let args = ["--dataset", dataset.as_str(), "--robot", "2"];
    let with_file = eval_json(&[&args[..], &["--dataset-config", &file_arg]].concat());
    let without = eval_json(&args);
    assert_eq!(without["dataset_config"], "defaults");
    assert_eq!(with_file["dataset_config"], file_arg.as_str());
    // The same run otherwise.
    let only_scores = |mut r: serde_json::Value| {
        r.as_object_mut()
            .expect("an object")
            .remove("dataset_config");
        scores(r)
    };
    assert_eq!(only_scores(with_file), only_scores(without));
    // Victoria Park's print as well (reading the file back prints it again).
    let park = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/victoria_park/rfs_slam_processed"
    );
    let park = format!("victoria-park:{park}");
    let printed = printed_config(&["--dataset", &park]);
    assert!(printed.contains("speed_density"), "{printed}");
    std::fs::write(&file, &printed).expect("written");
    let again = printed_config(&["--dataset", &park, "--dataset-config", &file_arg]);
    assert_eq!(again, printed);
}

#[test]
fn a_file_of_three_keys_runs_the_plain_ekf_of_the_ablation() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let file = dir.path().join("plain.toml");
    std::fs::write(
        &file,
        "# the plain EKF\n[filter]\nupdate_iterations = 1\nlinearisation = \"current\"\n\
         cauchy_half_weight_nis = 0\n",
    )
    .expect("written");
    let mut plain = MrclamConfig::default();
    plain.filter.update_iterations = 1;
    plain.filter.linearisation = Linearisation::Current;
    plain.filter.cauchy_half_weight_nis = 0.0;
    let expected = run_mrclam(6, 2, Mode::Slam, &plain, None);
    let dataset = dataset6();
    let file_arg = file.display().to_string();
    let report = eval_json(&[
        "--dataset",
        &dataset,
        "--robot",
        "2",
        "--dataset-config",
        &file_arg,
    ]);
    assert_eq!(
        report["landmark_rmse_m"].as_f64(),
        expected.core.landmark_rmse_m
    );
    assert_eq!(
        report["position_rmse_m"].as_f64(),
        Some(expected.core.position_rmse_m)
    );
    assert_eq!(report["update_iterations"], 1);
    assert_eq!(report["dataset_config"], file_arg.as_str());
    assert_eq!(report["linearisation"], "current");
    // Not the defaults' run (0.142 m; this one 1.652 m): the file took effect.
    let landmarks = expected.core.landmark_rmse_m.expect("slam maps landmarks");
    assert!(landmarks > 0.4, "{landmarks}");
    // A flag overrides the file.
    let printed = printed_config(&[
        "--dataset",
        &dataset,
        "--dataset-config",
        &file_arg,
        "--linearisation",
        "first-estimates",
    ]);
    assert!(
        printed.contains("linearisation = \"first-estimates\""),
        "{printed}"
    );
    assert!(printed.contains("update_iterations = 1"), "{printed}");
}

fn refused(args: &[&str], says: &[&str]) {
    let out = kalmap_eval(args);
    assert!(!out.status.success(), "{args:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    for s in says {
        assert!(stderr.contains(s), "{args:?}: {s:?} in {stderr}");
    }
}

#[test]
fn a_bad_config_file_is_refused_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).expect("written");
        path.display().to_string()
    };
    let dataset = dataset6();
    let typo = write("typo.toml", "[filter]\nrange_sigma = 0.3\n");
    refused(
        &["--dataset", &dataset, "--dataset-config", &typo],
        &["typo.toml", "unknown key `filter.range_sigma`"],
    );
    let wrong = write("wrong.toml", "[calibration]\nv_scale = \"fast\"\n");
    refused(
        &["--dataset", &dataset, "--dataset-config", &wrong],
        &["wrong.toml", "`calibration.v_scale`", "expected f64"],
    );
    let zero = write("zero.toml", "[filter]\nrange_sigma_m = 0\n");
    refused(
        &["--dataset", &dataset, "--dataset-config", &zero],
        &[
            "zero.toml",
            "`filter.range_sigma_m` = 0 must be a number > 0",
        ],
    );
    let missing = dir.path().join("missing.toml");
    let missing = missing.display().to_string();
    refused(
        &["--dataset", &dataset, "--dataset-config", &missing],
        &["cannot read", "missing.toml"],
    );
    refused(
        &["--dataset", "sim:loop", "--dataset-config", &typo],
        &["configure a recorded dataset"],
    );
    refused(
        &["--dataset", "sim:loop", "--print-config"],
        &["configure a recorded dataset"],
    );
    assert!(Path::new(&typo).exists());
}

#[test]
fn the_docs_show_the_mrclam_defaults_the_program_prints() {
    let readme = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/datasets.md"
    ))
    .expect("docs/datasets.md reads");
    let marker = "<!-- kalmap eval --dataset mrclam:… --print-config -->\n```toml\n";
    let start = readme
        .find(marker)
        .expect("the defaults block in docs/datasets.md")
        + marker.len();
    let block = &readme[start..start + readme[start..].find("```").expect("its end")];
    let printed = printed_config(&["--dataset", &dataset6()]);
    // The printed header names the dataset; the docs leave it out.
    let (header, body) = printed.split_once('\n').expect("a header line");
    assert!(header.starts_with("# "), "{header}");
    assert_eq!(
        block, body,
        "update the block in docs/datasets.md to what --print-config prints"
    );
}
