//! The seed claim: on `sim:open-path`, priors on two landmarks halve the final position error
//! and the landmark RMSE of plain SLAM, and the first sighting of a prior landmark shrinks the
//! robot's position covariance at least 3×.

use kalmap_cli::sim_eval::{EvalOptions, TickPhase, run_with};
use kalmap_ekf::{Mode, pipeline::Input};
use kalmap_sim::Scenario;

const SEEDS: u64 = 20;

fn position_trace(estimator: &kalmap_ekf::Estimator) -> f64 {
    let p = estimator.ekf().state().pose_cov();
    p[(0, 0)] + p[(1, 1)]
}

#[test]
fn priors_halve_the_error_of_slam_on_an_open_path() {
    let scenario = Scenario::builtin("open-path").expect("built-in");
    let prior_ids = scenario
        .priors
        .as_ref()
        .expect("open-path has priors")
        .ids
        .clone();
    let (mut slam_final, mut slam_map, mut prior_final, mut prior_map) = (0.0, 0.0, 0.0, 0.0);
    let mut worst_drop = f64::INFINITY;
    let mut drops = Vec::new();
    for seed in 0..SEEDS {
        let slam = EvalOptions {
            scenario: scenario.clone(),
            mode: Mode::Slam,
            seed,
            prior: None,
            map: None,
            association: Default::default(),
        };
        let slam = run_with(&slam, |_, _, _| {}).expect("slam run");
        slam_final += slam.report.final_position_error_m;
        slam_map += slam.report.landmark_rmse_m.expect("slam maps landmarks");

        // Track the robot's position covariance around the first sighting of a prior landmark.
        let mut before = f64::NAN;
        let mut drop = None;
        let options = EvalOptions {
            scenario: scenario.clone(),
            mode: Mode::PriorSlam,
            seed,
            prior: None,
            map: None,
            association: Default::default(),
        };
        let prior = run_with(&options, |phase, tick, estimator| {
            let sees_prior = tick.inputs.iter().any(|i| match i {
                Input::Scan { observations, .. } => observations
                    .iter()
                    .any(|o| prior_ids.contains(&o.landmark_id)),
                Input::Control { .. } => false,
            });
            match phase {
                TickPhase::Before => before = position_trace(estimator),
                TickPhase::After if sees_prior && drop.is_none() => {
                    drop = Some(before / position_trace(estimator))
                }
                TickPhase::After => {}
            }
        })
        .expect("prior-slam run");
        prior_final += prior.report.final_position_error_m;
        prior_map += prior
            .report
            .landmark_rmse_m
            .expect("prior-slam maps landmarks");
        let drop = drop.expect("a prior landmark is seen");
        worst_drop = worst_drop.min(drop);
        drops.push(drop);
    }
    let n = SEEDS as f64;
    let (slam_final, slam_map, prior_final, prior_map) =
        (slam_final / n, slam_map / n, prior_final / n, prior_map / n);
    let mean_drop = drops.iter().sum::<f64>() / n;
    eprintln!(
        "open-path over {SEEDS} seeds: final position error slam {slam_final:.3} m, prior-slam {prior_final:.3} m \
         (ratio {:.3}); landmark RMSE slam {slam_map:.3} m, prior-slam {prior_map:.3} m (ratio {:.3}); \
         position covariance drop at the first prior sighting: mean {mean_drop:.2}x, worst {worst_drop:.2}x",
        prior_final / slam_final,
        prior_map / slam_map
    );
    assert!(
        prior_final <= 0.5 * slam_final,
        "final error {prior_final} vs slam {slam_final}"
    );
    assert!(
        prior_map <= 0.5 * slam_map,
        "landmark RMSE {prior_map} vs slam {slam_map}"
    );
    assert!(
        worst_drop >= 3.0,
        "covariance drop at the first prior sighting only {worst_drop:.2}x"
    );
}
