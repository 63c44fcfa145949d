//! Running `kalmap eval` as a user does and reading its JSON.

use std::process::Command;

/// `kalmap eval <args…> --json`'s report, run as a user runs it; panics with its stderr if it
/// fails. (The dataset tests share this file.)
pub fn eval_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_kalmap"))
        .arg("eval")
        .args(args)
        .arg("--json")
        .output()
        .expect("run kalmap eval");
    assert!(
        out.status.success(),
        "kalmap eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("eval prints one JSON object")
}

/// `kalmap eval --dataset <dataset> --mode slam <extra…> --json`'s report.
pub fn eval_slam(dataset: &str, extra: &[&str]) -> serde_json::Value {
    eval_json(&[&["--dataset", dataset, "--mode", "slam"], extra].concat())
}

/// `mrclam:` and the repository's Dataset6.
pub fn dataset6() -> String {
    format!(
        "mrclam:{}",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/mrclam/Dataset6")
    )
}
