//! The launcher: a clean Ctrl-C stops the group in order, exits 130, leaves a finished
//! recording and removes the domain's shared-memory and root files.

use super::support::{Proc, TestDomain, read, topic, wait_until};
use kalmap_protocol::Estimate;
use std::time::Duration;

#[test]
fn ctrl_c_stops_the_group_and_leaves_no_files() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("lch");
    let recording = domain.path("launch.mcap");
    let config = domain.path("group.toml");
    let toml = format!(
        r#"
[launch]
name = "test"
grace_period_s = 5.0
record = "{record}"

[[process]]
name = "logger"
bin = "kalmap-logger"
args = ["--out", "{{record}}"]
required = true

[[process]]
name = "estimator"
bin = "kalmap-estimator"
required = true

[[process]]
name = "sensor"
bin = "kalmap-sensor"
required = true

[[process]]
name = "robot"
bin = "kalmap-robot"
args = ["--rate", "10"]
required = true
"#,
        record = recording.display()
    );
    std::fs::write(&config, toml).expect("config");
    let mut launcher = Proc::spawn(
        &domain,
        "launch",
        "kalmap-launch",
        &[config.to_str().expect("utf-8"), "--domain", &domain.name],
    );
    wait_until("the group to run", Duration::from_secs(20), || {
        launcher.log().contains("[estimator]") && recording.exists()
    });
    std::thread::sleep(Duration::from_millis(1500));
    launcher.signal(libc::SIGINT);
    let status = launcher.wait(Duration::from_secs(30));
    assert_eq!(
        status.code(),
        Some(130),
        "exit code after an interrupt; log:\n{}",
        launcher.log()
    );
    let log = launcher.log();
    // Piped, nobody's output carries terminal colour codes (a log file, a CI page).
    assert!(
        !log.contains('\u{1b}'),
        "ANSI escapes in a piped log:\n{log:?}"
    );
    // The status line says what the estimator is doing (the last one is printed at the stop).
    let status = log
        .lines()
        .rfind(|l| l.starts_with("[launch]") && l.contains("  mode "))
        .unwrap_or_else(|| panic!("no status line with a mode in\n{log}"));
    assert!(status.contains("mode slam"), "{status}");
    let landmarks = number_after(status, "landmarks ");
    assert!(landmarks.is_some(), "a landmark count: {status}");
    // The summary scores the run against the simulator's truth and names the recording.
    let summary = &log[log
        .find("[launch] summary")
        .unwrap_or_else(|| panic!("no summary in\n{log}"))..];
    let rmse = number_after(summary, "position RMSE ");
    assert!(
        rmse.is_some_and(|v| v.is_finite() && v >= 0.0),
        "a position RMSE: {summary}"
    );
    assert!(
        summary.contains(&format!("recording {}", recording.display())),
        "{summary}"
    );
    assert!(summary.contains(" plot "), "how to draw it: {summary}");
    let order: Vec<usize> = [
        "stopping robot",
        "stopping sensor",
        "stopping estimator",
        "stopping logger",
    ]
    .iter()
    .map(|n| {
        log.find(n)
            .unwrap_or_else(|| panic!("{n} missing in\n{log}"))
    })
    .collect();
    assert!(
        order.windows(2).all(|w| w[0] < w[1]),
        "producers stop first, the logger last:\n{log}"
    );
    let rec = read(&recording);
    assert!(rec.complete, "the recording is finished");
    assert!(!topic::<Estimate>(&rec, "/kalmap/estimate").is_empty());
    assert_eq!(
        domain.leftovers(),
        Vec::<String>::new(),
        "no shared memory or root files left"
    );
}

/// The number right after `key` in `text`.
fn number_after(text: &str, key: &str) -> Option<f64> {
    let rest = &text[text.find(key)? + key.len()..];
    rest.split_whitespace().next()?.parse().ok()
}
