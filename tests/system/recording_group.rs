//! A group whose logger and world the recording tests choose (`--dataset` for every process,
//! extra logger flags), run at `--rate max` to the end and stopped in order.

use super::support::{Proc, TestDomain, logger_is_up, stop_all, wait_until};
use std::path::PathBuf;
use std::time::Duration;

/// Starts logger, estimator and sensor (`dataset`, `seed`, `mode`), then the robot.
pub fn start(
    domain: &TestDomain,
    dataset: &str,
    mode: &str,
    logger_args: &[&str],
) -> (Proc, Proc, Proc, Proc, PathBuf) {
    let recording = domain.path("run.mcap");
    let out = recording.to_str().expect("utf-8 path");
    let mut args = vec!["--out", out, "--dataset", dataset, "--seed", "1"];
    args.extend_from_slice(logger_args);
    let logger = Proc::spawn(domain, "logger", "kalmap-logger", &args);
    let estimator = Proc::spawn(
        domain,
        "estimator",
        "kalmap-estimator",
        &["--dataset", dataset, "--seed", "1", "--mode", mode],
    );
    let sensor = Proc::spawn(
        domain,
        "sensor",
        "kalmap-sensor",
        &["--dataset", dataset, "--seed", "1"],
    );
    wait_until("the logger to subscribe", Duration::from_secs(10), || {
        logger_is_up(domain)
    });
    let robot = Proc::spawn(
        domain,
        "robot",
        "kalmap-robot",
        &[
            "--dataset",
            dataset,
            "--seed",
            "1",
            "--rate",
            "max",
            "--linger-s",
            "1.5",
        ],
    );
    (logger, estimator, sensor, robot, recording)
}

/// A whole run of `dataset` in `mode`, every process stopped with SIGINT (logger last).
pub fn record(domain: &TestDomain, dataset: &str, mode: &str) -> PathBuf {
    let (mut logger, mut estimator, mut sensor, mut robot, recording) =
        start(domain, dataset, mode, &[]);
    assert!(
        robot.wait(Duration::from_secs(90)).success(),
        "robot: {}",
        robot.log()
    );
    stop_all(
        &mut [&mut sensor, &mut estimator, &mut logger],
        Duration::from_secs(10),
    );
    recording
}

/// Runs `kalmap ARGS…` in `domain` to completion (bounded); returns its output (stdout and
/// stderr together).
pub fn kalmap(domain: &TestDomain, args: &[&str], timeout: Duration) -> String {
    let mut p = Proc::spawn(domain, "kalmap", "kalmap", args);
    let status = p.wait(timeout);
    let log = p.log();
    assert!(status.success(), "kalmap {args:?}: {log}");
    log
}
