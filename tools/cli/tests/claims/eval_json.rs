//! Running `kalmap eval` as a user does and reading its JSON.

use std::process::Command;

/// `kalmap eval --dataset <dataset> --mode slam --json <extra…>`'s report; panics with its
/// stderr if it fails.
pub fn eval_slam(dataset: &str, extra: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_kalmap"))
        .args(["eval", "--dataset", dataset, "--mode", "slam", "--json"])
        .args(extra)
        .output()
        .expect("run kalmap eval");
    assert!(
        out.status.success(),
        "kalmap eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("eval prints one JSON object")
}

/// `mrclam:` and the repository's Dataset6.
pub fn dataset6() -> String {
    format!(
        "mrclam:{}",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/mrclam/Dataset6")
    )
}
