//! `kill -9` of the logger and of the estimator: the other processes never block or exit, a
//! new logger records, a new estimator starts fresh (and says so) and tracks again.

use super::support::{
    EstimateProbe, GroupSpec, Proc, TestDomain, loggers_up, read, start_group, status_json,
    stop_all, topic, wait_until,
};
use kalmap_protocol::{Estimate, GroundTruth, estimate_flags};
use std::collections::HashMap;
use std::time::Duration;

#[test]
fn peers_survive_kill_9_of_the_logger_and_the_estimator() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("crash");
    let mut group = start_group(
        &domain,
        &GroupSpec {
            rate: "10",
            ..GroupSpec::default()
        },
    );
    let mut probe = EstimateProbe::new(&domain);
    let mut count = || probe.poll().count;
    wait_until("estimates", Duration::from_secs(20), || count() >= 30);

    // The logger dies; nobody notices.
    group.logger.kill9();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        group.robot.alive() && group.sensor.alive() && group.estimator.alive(),
        "peers kept running"
    );
    let before = count();
    wait_until(
        "estimates after the logger died",
        Duration::from_secs(10),
        || count() >= before + 20,
    );
    let second = domain.path("second.mcap");
    let mut logger = Proc::spawn(
        &domain,
        "logger-2",
        "kalmap-logger",
        &["--out", second.to_str().expect("utf-8")],
    );
    wait_until("the new logger", Duration::from_secs(10), || {
        loggers_up(&domain) >= 1
    });

    // The estimator dies; the robot and sensor go on; a new one starts fresh.
    std::thread::sleep(Duration::from_millis(300));
    group.estimator.kill9();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        group.robot.alive() && group.sensor.alive() && logger.alive(),
        "peers kept running"
    );
    let mut estimator = Proc::spawn(
        &domain,
        "estimator-2",
        "kalmap-estimator",
        &["--dataset", "sim:loop", "--seed", "1"],
    );
    let restarted = count();
    wait_until(
        "estimates from the new estimator",
        Duration::from_secs(20),
        || count() >= restarted + 50,
    );

    let status = status_json(&domain, "0.3", Duration::from_secs(10));
    assert_eq!(
        status["estimator"]["joined_late"], true,
        "status says the estimator started fresh mid-run: {status}"
    );

    stop_all(
        &mut [
            &mut group.robot,
            &mut group.sensor,
            &mut estimator,
            &mut logger,
        ],
        Duration::from_secs(10),
    );
    let recording = read(&second);
    let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    let truth: HashMap<u64, GroundTruth> = topic::<GroundTruth>(&recording, "/kalmap/ground_truth")
        .into_iter()
        .map(|g| (g.stamp_ns, g))
        .collect();
    let instances: Vec<u64> =
        estimates
            .iter()
            .map(|e| e.estimator_instance)
            .fold(Vec::new(), |mut v, i| {
                if v.last() != Some(&i) {
                    v.push(i);
                }
                v
            });
    assert_eq!(
        instances.len(),
        2,
        "the new logger saw the old and the new estimator"
    );
    let fresh: Vec<&Estimate> = estimates
        .iter()
        .filter(|e| e.estimator_instance == instances[1])
        .collect();
    assert!(
        fresh
            .iter()
            .all(|e| e.has_flag(estimate_flags::JOINED_LATE)),
        "the new estimator says it joined late"
    );
    assert_eq!(
        fresh.first().map(|e| e.seq),
        Some(0),
        "it counts its estimates from zero"
    );
    for e in &fresh {
        let Some(t) = truth.get(&e.stamp_ns) else {
            continue;
        };
        let error = ((e.x_m - t.x_m).powi(2) + (e.y_m - t.y_m).powi(2)).sqrt();
        assert!(
            error < 2.5,
            "the restarted estimator tracks: error {error:.3} m at {}",
            e.stamp_ns
        );
    }
}
