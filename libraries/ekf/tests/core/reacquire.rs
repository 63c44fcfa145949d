//! Re-acquisition when lost: the pose covariance is inflated in place (cross-covariances kept,
//! P stays PSD), and only while every observation is gated out after `lost_after_s` without a
//! fused one.

use super::common::{circle_inputs, new_ekf, ring_landmarks};
use kalmap_ekf::{Estimator, Input};

#[test]
fn inflating_scales_the_pose_block_only_and_keeps_p_psd() {
    let mut estimator = Estimator::new(new_ekf());
    for input in circle_inputs(200, &ring_landmarks(12), 6, 3) {
        estimator.process(&input).expect("in order");
    }
    let before = estimator.ekf().state().cov().to_dense();
    let mut ekf = estimator.into_ekf();
    ekf.inflate_pose_covariance(2.0);
    let after = ekf.state().cov().to_dense();
    let n = before.nrows();
    assert!(n > 3, "landmarks mapped");
    for i in 0..n {
        for j in 0..n {
            let factor = if i < 3 && j < 3 { 2.0 } else { 1.0 };
            assert_eq!(after[(i, j)], factor * before[(i, j)], "({i}, {j})");
        }
    }
    let smallest = after.clone().symmetric_eigen().eigenvalues.min();
    assert!(smallest >= 0.0, "smallest eigenvalue {smallest:e}");
}

#[test]
fn a_consistent_run_never_inflates_and_a_fault_that_gates_everything_out_does() {
    let healthy = run_with_ranges_long_from_20_s(0.0);
    assert_eq!(healthy.pose_inflations(), 0);

    // From 20 s on every range is 3 m long: gated out, nothing fused, the filter inflates its
    // pose covariance scan after scan until the (still wrong) ranges pass the gate.
    let faulty = run_with_ranges_long_from_20_s(3.0);
    assert!(faulty.pose_inflations() > 0, "inflated while lost");
}

/// The circle run with every range `extra_m` long from 20 s on, without recovery (the
/// inflation is what a filter falls back on when re-localizing is off or finds no fix).
fn run_with_ranges_long_from_20_s(extra_m: f64) -> Estimator {
    let mut estimator = Estimator::new(new_ekf());
    estimator.set_recovery_config(kalmap_ekf::RecoveryConfig {
        enabled: false,
        ..Default::default()
    });
    for mut input in circle_inputs(600, &ring_landmarks(12), 6, 4) {
        if let Input::Scan {
            stamp_ns,
            observations,
        } = &mut input
            && *stamp_ns >= 20_000_000_000
        {
            for o in observations {
                o.z.range_m += extra_m;
            }
        }
        estimator.process(&input).expect("in order");
    }
    estimator
}

#[test]
fn inflation_stops_at_the_caps_however_long_everything_is_gated_out() {
    // From 20 s on every range is 1 km long: nothing fits a pose σ of metres, so without a cap
    // the pose covariance would double every scan until σ reached a kilometre.
    let faulty = run_with_ranges_long_from_20_s(1000.0);
    let health = kalmap_ekf::HealthConfig::default();
    let cov = faulty.ekf().state().pose_cov();
    let position_sigma = (cov[(0, 0)] + cov[(1, 1)]).sqrt();
    let heading_sigma = cov[(2, 2)].sqrt();
    assert!(faulty.pose_inflations() > 0, "inflated while lost");
    // One doubling can overshoot a cap by √2 in σ; prediction adds its noise on top.
    assert!(
        position_sigma < 2.0 * health.lost_position_sigma_max_m,
        "position σ {position_sigma} m after {} inflations",
        faulty.pose_inflations()
    );
    assert!(
        heading_sigma < 2.0 * health.lost_heading_sigma_max_rad,
        "heading σ {heading_sigma} rad"
    );
}
