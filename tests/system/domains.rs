//! Two groups in different domains with identical service names run in parallel without
//! seeing each other's messages.

use super::support::{GroupSpec, TestDomain, read, start_group, stop_all, topic};
use kalmap_protocol::{Estimate, GroundTruth};
use kalmap_sim::{RobotSim, Scenario};
use std::time::Duration;

#[test]
fn two_domains_do_not_cross_talk() {
    let _serial = super::support::exclusive();
    let (a, b) = (TestDomain::new("doma"), TestDomain::new("domb"));
    let mut group_a = start_group(
        &a,
        &GroupSpec {
            seed: 1,
            ..GroupSpec::default()
        },
    );
    let mut group_b = start_group(
        &b,
        &GroupSpec {
            seed: 2,
            ..GroupSpec::default()
        },
    );
    for group in [&mut group_a, &mut group_b] {
        assert!(
            group.robot.wait(Duration::from_secs(60)).success(),
            "robot: {}",
            group.robot.log()
        );
        stop_all(
            &mut [&mut group.sensor, &mut group.estimator, &mut group.logger],
            Duration::from_secs(10),
        );
    }
    let scenario = Scenario::builtin("loop").expect("built-in");
    for (group, seed) in [(&group_a, 1), (&group_b, 2)] {
        let recording = read(&group.recording);
        let truth: Vec<GroundTruth> = topic(&recording, "/kalmap/ground_truth");
        let expected: Vec<[f64; 3]> = RobotSim::new(&scenario, seed)
            .map(|t| [t.truth[0], t.truth[1], t.truth[2]])
            .collect();
        assert_eq!(
            truth.len(),
            expected.len(),
            "seed {seed}: every tick once, nothing foreign"
        );
        for (g, e) in truth.iter().zip(&expected) {
            assert_eq!(
                [g.x_m, g.y_m, g.theta_rad],
                *e,
                "seed {seed}: only its own robot's truth"
            );
        }
        let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
        let first = estimates.first().expect("estimates").estimator_instance;
        assert!(
            estimates.iter().all(|e| e.estimator_instance == first),
            "seed {seed}: one estimator only"
        );
    }
}
