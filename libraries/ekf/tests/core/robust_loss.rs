//! The Cauchy loss on observations: an observation of prior NIS d² is fused as a Gaussian one
//! with R scaled by (1 + d²/c), in the plain and the iterated update, in localization and slam;
//! the gate and the reported NIS stay the unweighted ones.

use super::common::{config, one_landmark_filter, sighting_of_7};
use kalmap_ekf::filter::{Observation, UpdateOutcome};
use kalmap_ekf::{Ekf, FilterConfig, Mode};
use nalgebra::Matrix3;

const LANDMARK: [f64; 2] = [4.0, 3.0];
const LANDMARK_VAR_M2: f64 = 1e-4;
const POSE_VAR: f64 = 1e-4;

/// A filter at the origin with σ 0.01 (m, m, rad), with landmark 7 (σ 0.01 m) in its map
/// (localization) or its state (prior-slam).
fn filter(config: FilterConfig, mode: Mode) -> Ekf {
    let cov = Matrix3::from_diagonal_element(POSE_VAR);
    one_landmark_filter(config, cov, LANDMARK, LANDMARK_VAR_M2, mode)
}

fn observation(pose: [f64; 3], bearing_error_rad: f64) -> Observation {
    sighting_of_7(LANDMARK, pose, bearing_error_rad)
}

fn used_nis(outcome: UpdateOutcome) -> f64 {
    match outcome {
        UpdateOutcome::Used { nis } => nis,
        other => panic!("not fused: {other:?}"),
    }
}

fn largest_difference(a: &Ekf, b: &Ekf) -> f64 {
    let mean = (a.state().mean() - b.state().mean()).amax();
    let cov = (a.state().cov().to_dense() - b.state().cov().to_dense()).amax();
    mean.max(cov)
}

#[test]
fn the_cauchy_loss_fuses_with_r_scaled_by_one_plus_the_nis_over_its_scale() {
    // In localization R also carries the map landmark's covariance, which the weight scales
    // with it: the reference puts that into its R by hand.
    for mode in [Mode::Localization, Mode::PriorSlam] {
        for iterations in [1, 5] {
            for c in [0.5, 1.0, 4.0] {
                let base = FilterConfig {
                    update_iterations: iterations,
                    ..config()
                };
                let z = observation([0.01, -0.01, 0.01], 0.03);
                let mut robust = filter(
                    FilterConfig {
                        cauchy_half_weight_nis: c,
                        ..base
                    },
                    mode,
                );
                let nis = used_nis(robust.update(&z));
                let plain_nis = used_nis(filter(base, mode).update(&z));
                assert_eq!(
                    nis, plain_nis,
                    "{mode} {iterations}: the NIS is the unweighted one"
                );
                assert!(nis > 1.0, "a visible weight: NIS {nis}");
                let scale = (1.0 + nis / c).sqrt();
                let scaled = FilterConfig {
                    range_sigma_m: base.range_sigma_m * scale,
                    bearing_sigma_rad: base.bearing_sigma_rad * scale,
                    ..base
                };
                let landmark_var = match mode {
                    Mode::Localization => LANDMARK_VAR_M2 * scale * scale,
                    _ => LANDMARK_VAR_M2,
                };
                let pose_cov = Matrix3::from_diagonal_element(POSE_VAR);
                let mut reference =
                    one_landmark_filter(scaled, pose_cov, LANDMARK, landmark_var, mode);
                reference.update(&z);
                let d = largest_difference(&robust, &reference);
                assert!(d < 1e-12, "{mode} {iterations} c {c}: {d:e}");
            }
        }
    }
}

#[test]
fn a_sighting_far_out_in_the_gate_pulls_less_and_one_on_the_prediction_as_much() {
    let cauchy = FilterConfig {
        cauchy_half_weight_nis: 1.0,
        ..config()
    };
    let pull = |config: FilterConfig, bearing_error_rad: f64| {
        let mut ekf = filter(config, Mode::Localization);
        ekf.update(&observation([0.0, 0.0, 0.0], bearing_error_rad));
        ekf.state().pose().norm()
    };
    // 0.04 rad against an innovation σ of about 0.015: NIS about 7, inside the gate.
    let (plain, robust) = (pull(config(), 0.04), pull(cauchy, 0.04));
    assert!(
        robust < 0.8 * plain,
        "robust {robust} against plain {plain}"
    );
    // On the prediction there is no innovation and nothing to weigh: no pull either way.
    assert_eq!(pull(cauchy, 0.0), pull(config(), 0.0));
    // Outside the gate both reject.
    let far = observation([0.0, 0.0, 0.0], 2.5);
    let mut ekf = filter(cauchy, Mode::Localization);
    assert!(matches!(ekf.update(&far), UpdateOutcome::Rejected { .. }));
}
