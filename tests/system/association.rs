//! The estimator scores its association against the truth ids the sensor sends along with
//! hidden ids: over `sim:loop` with clutter (2 per scan), 10 % missed detections and hidden
//! ids, a jcbb group at `--rate max` reports in its last estimate, and in `kalmap status`, the
//! same association figures as `kalmap eval` over the same seed (the group is bit-exact with
//! eval, so the counts must be equal, not close).
//!
//! A scan that is due but saw nothing reaches the filter in `kalmap eval` but arrives at the
//! estimator as an empty scan, which it cannot tell from a clock tick and skips. With a
//! clutter model (the track score) the filter ignores empty scans, so here every figure is
//! compared exactly, the tentative landmarks' too (`landmarks_created`, `ambiguous` and the
//! confirmation votes).

use super::support::{GroupSpec, TestDomain, read, start_group, status_json, stop_all, topic};
use kalmap_cli::sim_eval::{EvalOptions, run};
use kalmap_ekf::{AssociationMethod, Mode};
use kalmap_protocol::{Estimate, Scan};
use kalmap_sim::Scenario;
use std::time::Duration;

#[test]
fn group_association_figures_equal_eval_with_hidden_ids_and_clutter() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("asc");
    let mut scenario = Scenario::builtin("loop").expect("built-in");
    scenario.sensor.clutter_per_scan = 2.0;
    scenario.sensor.miss_probability = 0.1;
    scenario.sensor.hide_ids = true;
    let file = domain.path("cluttered-loop.toml");
    std::fs::write(&file, scenario.to_toml().expect("toml")).expect("scenario file");
    let dataset = format!("sim:{}", file.display());
    let seed = 19; // false, missed and ambiguous matches, votes on clutter: no figure is trivial
    let mut group = start_group(
        &domain,
        &GroupSpec {
            dataset: &dataset,
            seed,
            association: "jcbb",
            ..GroupSpec::default()
        },
    );
    assert!(
        group.robot.wait(Duration::from_secs(60)).success(),
        "robot: {}",
        group.robot.log()
    );
    // The estimator is still up: ask it through `kalmap status`.
    let status = status_json(&domain, "0.3", Duration::from_secs(20));
    stop_all(
        &mut [&mut group.sensor, &mut group.estimator, &mut group.logger],
        Duration::from_secs(10),
    );
    let recording = read(&group.recording);
    let scans: Vec<Scan> = topic(&recording, "/kalmap/scan");
    let observations: Vec<_> = scans.iter().flat_map(|s| s.observations.iter()).collect();
    assert!(!observations.is_empty());
    assert!(
        observations
            .iter()
            .all(|o| !o.has_id() && o.truth().is_some()),
        "ids hidden, truth recorded"
    );
    assert!(
        observations.iter().any(|o| o.truth() == Some(None)),
        "clutter recorded as such"
    );
    let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    let last = estimates.last().expect("estimates").association_stats;

    let offline = run(&EvalOptions {
        association: scenario.association_config(AssociationMethod::Jcbb),
        scenario: scenario.clone(),
        mode: Mode::Slam,
        seed,
        prior: None,
        map: None,
    })
    .expect("eval");
    let a = offline.report.association.expect("simulated truth");
    eprintln!("eval: {a:?}\ngroup: {last:?}");
    assert_eq!(
        [a.true_matches, a.false_matches, a.missed_matches],
        [last.true_matches, last.false_matches, last.missed_matches]
    );
    assert_eq!(
        [a.spurious_landmarks as u64, a.duplicate_landmarks as u64],
        [last.spurious_landmarks, last.duplicate_landmarks]
    );
    assert_eq!(
        [a.landmarks_created, a.ambiguous],
        [last.landmarks_created, last.ambiguous]
    );
    assert_eq!(
        [a.confirmations, a.false_confirmations],
        [last.confirmations, last.false_confirmations]
    );
    assert_eq!(a.precision.to_bits(), last.precision.to_bits());
    assert_eq!(a.recall.to_bits(), last.recall.to_bits());
    assert_eq!(last.scored_observations, observations.len() as u64);

    // `kalmap status` shows the same figures under eval's key names.
    let s = &status["estimator"]["association"];
    assert_eq!(s["method"], "jcbb", "{status}");
    assert_eq!(s["landmarks_created"], last.landmarks_created, "{status}");
    let json = serde_json::to_value(a).expect("report JSON");
    for key in [
        "precision",
        "recall",
        "spurious_landmarks",
        "duplicate_landmarks",
        "true_matches",
        "false_matches",
        "missed_matches",
    ] {
        assert_eq!(s[key], json[key], "{key}: {status}");
    }
}
