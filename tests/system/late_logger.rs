//! A logger started late receives the current estimate within one update; two loggers record
//! at the same time.

use super::support::{
    EstimateProbe, GroupSpec, Proc, TestDomain, loggers_up, read, start_group, topic, wait_until,
};
use kalmap_protocol::Estimate;
use std::time::Duration;

#[test]
fn late_logger_gets_the_current_estimate_and_two_loggers_record() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("late");
    let mut group = start_group(
        &domain,
        &GroupSpec {
            rate: "1",
            ..GroupSpec::default()
        },
    );
    let mut probe = EstimateProbe::new(&domain);
    wait_until("a few estimates", Duration::from_secs(20), || {
        probe.poll().latest_seq >= 5
    });
    let before = probe.latest_seq;
    let late_file = domain.path("late.mcap");
    let mut late = Proc::spawn(
        &domain,
        "late-logger",
        "kalmap-logger",
        &["--out", late_file.to_str().expect("utf-8")],
    );
    wait_until("the late logger", Duration::from_secs(10), || {
        loggers_up(&domain) >= 2
    });
    let at_ready = probe.poll().latest_seq;
    std::thread::sleep(Duration::from_millis(800));
    assert!(
        late.stop(Duration::from_secs(10)).success(),
        "late logger: {}",
        late.log()
    );
    group.stop(Duration::from_secs(10));

    let late_estimates: Vec<Estimate> = topic(&read(&late_file), "/kalmap/estimate");
    let first = late_estimates
        .first()
        .expect("the late logger recorded estimates");
    // History hands over the estimate that was current when it subscribed: not seq 0, and at
    // most one update behind what was published by the time it was ready.
    assert!(
        first.seq >= before,
        "first seq {} older than {before}",
        first.seq
    );
    assert!(
        first.seq + 1 >= at_ready,
        "first seq {} more than one update behind {at_ready}",
        first.seq
    );
    assert!(
        late_estimates.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "contiguous after that"
    );

    let early: Vec<Estimate> = topic(&read(&group.recording), "/kalmap/estimate");
    let overlap = early
        .iter()
        .filter(|e| late_estimates.iter().any(|l| l.seq == e.seq))
        .count();
    assert_eq!(
        overlap,
        late_estimates.len(),
        "both loggers recorded the same estimates while both ran"
    );
}
