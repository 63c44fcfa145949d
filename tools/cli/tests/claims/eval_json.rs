//! `kalmap eval --json` on the simulator and on MRCLAM Dataset6, as a user runs it.

use kalmap_test_support::eval_json;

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
