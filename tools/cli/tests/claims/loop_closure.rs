//! Loop closure on `sim:loop`: at the first re-observation of the first landmark the robot's
//! position covariance drops at least 5×, and every landmark's covariance shrinks.

use kalmap_cli::sim_eval::{EvalOptions, TickPhase, run_with};
use kalmap_ekf::{Mode, pipeline::Input};
use kalmap_sim::Scenario;
use std::collections::HashMap;

/// A sighting after this long unseen counts as a re-observation.
const GAP_NS: u64 = 30_000_000_000;

#[test]
fn closing_the_loop_shrinks_every_covariance() {
    let scenario = Scenario::builtin("loop").expect("built-in");
    let mut worst_drop = f64::INFINITY;
    for seed in 0..10 {
        let mut first_landmark: Option<u32> = None;
        let mut last_seen_ns = 0u64;
        let mut closed = false;
        let mut before_trace = 0.0;
        let mut before_landmarks: HashMap<u32, f64> = HashMap::new();
        let mut result: Option<(f64, usize, usize)> = None;
        let options = EvalOptions {
            scenario: scenario.clone(),
            mode: Mode::Slam,
            seed,
            prior: None,
            map: None,
            association: Default::default(),
        };
        run_with(&options, |phase, tick, estimator| {
            let state = estimator.ekf().state();
            let seen: Vec<u32> = tick
                .inputs
                .iter()
                .flat_map(|i| match i {
                    Input::Scan { observations, .. } => {
                        observations.iter().map(|o| o.landmark_id).collect()
                    }
                    Input::Control { .. } => Vec::new(),
                })
                .collect();
            match phase {
                TickPhase::Before => {
                    let p = state.pose_cov();
                    before_trace = p[(0, 0)] + p[(1, 1)];
                    before_landmarks = state
                        .landmarks()
                        .map(|(id, _, c)| (id, c.trace()))
                        .collect();
                }
                TickPhase::After => {
                    if first_landmark.is_none() {
                        first_landmark = seen.first().copied();
                    }
                    let Some(first) = first_landmark else { return };
                    if !seen.contains(&first) {
                        return;
                    }
                    if !closed
                        && tick.stamp_ns - last_seen_ns.max(scenario.epoch_ns) > GAP_NS
                        && last_seen_ns > 0
                    {
                        closed = true;
                        let p = state.pose_cov();
                        let drop = before_trace / (p[(0, 0)] + p[(1, 1)]);
                        let shrunk = state
                            .landmarks()
                            .filter(|(id, _, c)| {
                                before_landmarks.get(id).is_some_and(|b| c.trace() < *b)
                            })
                            .count();
                        result = Some((drop, shrunk, before_landmarks.len()));
                    }
                    last_seen_ns = tick.stamp_ns;
                }
            }
        })
        .expect("loop run");
        let (drop, shrunk, total) = result.expect("the first landmark is seen again");
        eprintln!(
            "seed {seed}: loop closure drops the position covariance {drop:.1}x; {shrunk}/{total} landmarks shrink"
        );
        assert_eq!(
            shrunk, total,
            "seed {seed}: every landmark's covariance shrinks"
        );
        worst_drop = worst_drop.min(drop);
    }
    eprintln!("worst loop-closure drop over 10 seeds: {worst_drop:.1}x");
    assert!(worst_drop >= 5.0, "loop closure drop only {worst_drop:.1}x");
}

#[test]
fn the_example_scenario_file_loads_and_runs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/example.toml"
    );
    let scenario = Scenario::from_spec(&format!("sim:{path}")).expect("example scenario parses");
    assert_eq!(scenario.world().expect("world").landmarks.len(), 9);
    let options = EvalOptions {
        scenario,
        mode: Mode::PriorSlam,
        seed: 3,
        prior: None,
        map: None,
        association: Default::default(),
    };
    let run = kalmap_cli::sim_eval::run(&options).expect("runs");
    assert_eq!(run.report.landmarks_mapped, 9);
    // A smoke bound: a diverged filter is metres off; this run measures about 1 m.
    assert!(
        run.report.position_rmse_m < 3.0,
        "tracks: {}",
        run.report.position_rmse_m
    );
}
