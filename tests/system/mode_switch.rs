//! Mode switches slam → localization → prior-slam → slam during one run: every request is
//! acknowledged, the recorded estimates change mode exactly at the acknowledged `seq`, and no
//! `seq` is missing on any topic.

use super::support::{
    EstimateProbe, GroupSpec, Proc, TestDomain, read, start_group, topic, wait_until,
};
use kalmap_protocol::{Estimate, EstimatorMode};
use std::collections::BTreeMap;
use std::time::Duration;

fn switch(domain: &TestDomain, mode: &str) -> serde_json::Value {
    let mut p = Proc::spawn(
        domain,
        &format!("mode-{mode}"),
        "kalmap",
        &["mode", mode, "--json"],
    );
    let status = p.wait(Duration::from_secs(10));
    let log = p.log();
    assert!(status.success(), "kalmap mode {mode} failed: {log}");
    let line = log
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON reply: {log}"));
    serde_json::from_str(line).expect("reply JSON")
}

#[test]
fn switches_land_exactly_at_the_acknowledged_estimate() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("mod");
    let mut group = start_group(
        &domain,
        &GroupSpec {
            rate: "40",
            ..GroupSpec::default()
        },
    );
    let mut probe = EstimateProbe::new(&domain);
    let mut wait_for_estimates = |count: u64| {
        let target = probe.poll().latest_seq + count;
        wait_until("estimates", Duration::from_secs(20), || {
            probe.poll().latest_seq >= target
        });
    };
    let mut acks = Vec::new();
    for mode in ["localization", "prior-slam", "slam"] {
        wait_for_estimates(40);
        let reply = switch(&domain, mode);
        assert_eq!(reply["accepted"], true, "{mode}: {reply}");
        assert_eq!(reply["new_mode"], mode);
        acks.push((reply["first_estimate_seq"].as_u64().expect("seq"), mode));
    }
    wait_for_estimates(40);
    group.stop(Duration::from_secs(10));

    let recording = read(&group.recording);
    let recorded: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    assert!(recorded.len() > 160);
    for e in &recorded {
        let expected = acks
            .iter()
            .rev()
            .find(|(seq, _)| e.seq >= *seq)
            .map_or("slam", |(_, m)| *m);
        let mode = EstimatorMode::try_from(e.mode).expect("valid mode");
        assert_eq!(
            mode.as_str(),
            expected,
            "estimate {} (switches at {acks:?})",
            e.seq
        );
    }
    // No seq missing on any topic, from the first message the logger saw.
    let mut seqs: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    // Raw topics only: the visualization channels (`/tf`, `/kalmap/viz/*`) carry no seq.
    let raw = |t: &str| t.starts_with("/kalmap/") && !t.starts_with("/kalmap/viz/");
    for m in recording.messages.iter().filter(|m| raw(&m.topic)) {
        seqs.entry(m.topic.as_str())
            .or_default()
            .push(m.value["seq"].as_u64().expect("seq"));
    }
    for topic_name in [
        "/kalmap/odometry",
        "/kalmap/ground_truth",
        "/kalmap/scan",
        "/kalmap/estimate",
        "/kalmap/state",
    ] {
        let s = seqs
            .get(topic_name)
            .unwrap_or_else(|| panic!("{topic_name} recorded"));
        assert!(
            s.windows(2).all(|w| w[1] == w[0] + 1),
            "{topic_name}: seq gap or repeat"
        );
    }
}
