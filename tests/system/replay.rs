//! Replay determinism: `kalmap replay --rate max` of a recording into a fresh estimator (same
//! world, seed and mode) gives the recorded run's estimates bit for bit, none lost.

use super::recording_group::{kalmap, record};
use super::support::{Proc, TestDomain, logger_is_up, read, stop_all, topic, wait_until};
use kalmap_protocol::Estimate;
use std::time::Duration;

fn bits(e: &Estimate) -> Vec<u64> {
    let mut v = vec![
        e.stamp_ns,
        e.x_m.to_bits(),
        e.y_m.to_bits(),
        e.theta_rad.to_bits(),
    ];
    v.extend(e.pose_cov.iter().map(|c| c.to_bits()));
    for l in e.landmarks.iter() {
        v.push(u64::from(l.landmark_id));
        v.extend([l.x_m, l.y_m].iter().chain(&l.cov_m2).map(|c| c.to_bits()));
    }
    v
}

#[test]
fn replay_into_a_live_estimator_reproduces_the_recorded_estimates() {
    let _serial = super::support::exclusive();
    let recorded_domain = TestDomain::new("rpa");
    let original = record(&recorded_domain, "sim:loop", "slam");
    let expected: Vec<Estimate> = topic(&read(&original), "/kalmap/estimate");

    let domain = TestDomain::new("rpb");
    let replayed = domain.path("replayed.mcap");
    let mut logger = Proc::spawn(
        &domain,
        "logger",
        "kalmap-logger",
        &[
            "--out",
            replayed.to_str().expect("utf-8"),
            "--dataset",
            "sim:loop",
        ],
    );
    let mut estimator = Proc::spawn(
        &domain,
        "estimator",
        "kalmap-estimator",
        &["--dataset", "sim:loop", "--seed", "1", "--mode", "slam"],
    );
    wait_until("the logger to subscribe", Duration::from_secs(10), || {
        logger_is_up(&domain)
    });
    let out = kalmap(
        &domain,
        &["replay", original.to_str().expect("utf-8"), "--rate", "max"],
        Duration::from_secs(90),
    );
    eprintln!("{out}");
    stop_all(&mut [&mut estimator, &mut logger], Duration::from_secs(10));
    let got: Vec<Estimate> = topic(&read(&replayed), "/kalmap/estimate");
    assert_eq!(got.len(), expected.len(), "every estimate, none lost");
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!(bits(g), bits(e), "estimate at {} ns", e.stamp_ns);
    }
}
