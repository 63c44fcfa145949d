//! A kidnapped robot through the process group: on `sim:kidnap` the simulated robot is carried
//! 2 m and turned 90° on its second lap, which odometry does not see. In localization, slam and
//! prior-slam the estimator finds itself again against its map: `kalmap status` counts one
//! recovery and says `ok` at the end, one estimate carries `RECOVERED`, and the position error
//! is back under the unkidnapped bound within 30 s of the kidnap and stays there.

use super::support::{GroupSpec, TestDomain, read, start_group, status_json, stop_all, topic};
use kalmap_protocol::{Estimate, GroundTruth, estimate_flags};
use kalmap_sim::Scenario;
use std::collections::HashMap;
use std::time::Duration;

/// The group's tracking bound on the loop (see tracking.rs).
const POSITION_BOUND_M: f64 = 2.5;
const RECOVERED_WITHIN_S: f64 = 30.0;

fn kidnapped_group_recovers(mode: &str) {
    let domain = TestDomain::new(&format!("kid-{mode}"));
    let mut group = start_group(
        &domain,
        &GroupSpec {
            dataset: "sim:kidnap",
            mode,
            ..GroupSpec::default()
        },
    );
    assert!(
        group.robot.wait(Duration::from_secs(90)).success(),
        "robot: {}",
        group.robot.log()
    );
    let status = status_json(&domain, "0.3", Duration::from_secs(20));
    stop_all(
        &mut [&mut group.sensor, &mut group.estimator, &mut group.logger],
        Duration::from_secs(10),
    );
    let health = &status["estimator"]["health"];
    assert_eq!(health["recoveries"], 1, "{mode}: {status}");
    assert_eq!(health["state"], "ok", "{mode}: {status}");

    let recording = read(&group.recording);
    let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    let truth: HashMap<u64, GroundTruth> = topic::<GroundTruth>(&recording, "/kalmap/ground_truth")
        .into_iter()
        .map(|g| (g.stamp_ns, g))
        .collect();
    let recovered: Vec<&Estimate> = estimates
        .iter()
        .filter(|e| e.flags & estimate_flags::RECOVERED != 0)
        .collect();
    assert_eq!(recovered.len(), 1, "{mode}: one estimate says RECOVERED");

    let scenario = Scenario::builtin("kidnap").expect("built-in");
    let kidnap = scenario.kidnap.expect("the scenario kidnaps");
    let kidnap_ns = scenario.epoch_ns + (kidnap.at_s * 1e9) as u64;
    let error = |e: &Estimate| {
        let t = truth
            .get(&e.stamp_ns)
            .expect("truth at every estimate stamp");
        ((e.x_m - t.x_m).powi(2) + (e.y_m - t.y_m).powi(2)).sqrt()
    };
    let before: f64 = estimates
        .iter()
        .filter(|e| e.stamp_ns < kidnap_ns)
        .map(error)
        .fold(0.0, f64::max);
    assert!(before < POSITION_BOUND_M, "{mode}: {before:.2} m before");
    let back_ns = kidnap_ns + (RECOVERED_WITHIN_S * 1e9) as u64;
    assert!(
        recovered[0].stamp_ns > kidnap_ns && recovered[0].stamp_ns <= back_ns,
        "{mode}: recovered {:.1} s after the kidnap",
        (recovered[0].stamp_ns as f64 - kidnap_ns as f64) * 1e-9
    );
    let after: f64 = estimates
        .iter()
        .filter(|e| e.stamp_ns >= back_ns)
        .map(error)
        .fold(0.0, f64::max);
    eprintln!(
        "{mode}: worst error {before:.2} m before the kidnap, {after:.2} m from 30 s after; recovered {:.1} s after it",
        (recovered[0].stamp_ns - kidnap_ns) as f64 * 1e-9
    );
    assert!(after < POSITION_BOUND_M, "{mode}: {after:.2} m after");
}

#[test]
fn a_kidnapped_robot_recovers_in_every_mode_through_the_group() {
    let _serial = super::support::exclusive();
    for mode in ["localization", "slam", "prior-slam"] {
        kidnapped_group_recovers(mode);
    }
}
