//! The launched group tracks ground truth, and its estimates at `--rate max` equal
//! `kalmap eval`'s bit for bit.

use super::support::{GroupSpec, TestDomain, read, start_group, stop_all, topic};
use kalmap_cli::sim_eval::{EvalOptions, run};
use kalmap_ekf::Mode;
use kalmap_protocol::{Estimate, GroundTruth};
use kalmap_sim::Scenario;
use std::collections::HashMap;
use std::time::Duration;

/// `kalmap eval --dataset sim:loop --mode slam` over seeds 0–49 has a mean position RMSE of
/// 0.98 m and its worst error on seed 1 stays under 2.5 m; the group must do the same.
const POSITION_BOUND_M: f64 = 2.5;

#[test]
fn group_tracks_truth_and_equals_eval_bit_for_bit() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("trk");
    let mut group = start_group(&domain, &GroupSpec::default());
    assert!(
        group.robot.wait(Duration::from_secs(60)).success(),
        "robot: {}",
        group.robot.log()
    );
    stop_all(
        &mut [&mut group.sensor, &mut group.estimator, &mut group.logger],
        Duration::from_secs(10),
    );
    let recording = read(&group.recording);
    assert!(recording.complete, "the logger finished its file");
    let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    let truth: HashMap<u64, GroundTruth> = topic::<GroundTruth>(&recording, "/kalmap/ground_truth")
        .into_iter()
        .map(|g| (g.stamp_ns, g))
        .collect();

    let options = EvalOptions {
        scenario: Scenario::builtin("loop").expect("built-in"),
        mode: Mode::Slam,
        seed: 1,
        prior: None,
        map: None,
        association: Default::default(),
    };
    let offline = run(&options).expect("eval");
    assert_eq!(
        estimates.len(),
        offline.steps.len(),
        "one estimate per tick, none lost"
    );

    let mut worst = 0.0f64;
    for (e, step) in estimates.iter().zip(&offline.steps) {
        assert_eq!(e.stamp_ns, step.stamp_ns);
        let t = truth
            .get(&e.stamp_ns)
            .expect("truth at every estimate stamp");
        worst = worst.max(((e.x_m - t.x_m).powi(2) + (e.y_m - t.y_m).powi(2)).sqrt());
        // Bit-for-bit: the same inputs through the same code, whatever the process boundaries.
        assert_eq!(
            [e.x_m.to_bits(), e.y_m.to_bits(), e.theta_rad.to_bits()],
            [
                step.pose[0].to_bits(),
                step.pose[1].to_bits(),
                step.pose[2].to_bits()
            ],
            "pose at {}",
            e.stamp_ns
        );
        for r in 0..3 {
            for c in 0..3 {
                assert_eq!(
                    e.pose_cov[3 * r + c].to_bits(),
                    step.pose_cov[(r, c)].to_bits(),
                    "covariance at {}",
                    e.stamp_ns
                );
            }
        }
    }
    eprintln!(
        "worst position error of the launched group: {worst:.3} m over {} estimates",
        estimates.len()
    );
    assert!(
        worst < POSITION_BOUND_M,
        "position error reached {worst:.3} m"
    );
}
