//! The iterated update: gated and reported like the plain EKF; its iterations reach the
//! maximum a posteriori of the prior and the observation, which the plain EKF misses when the
//! prior is far off on a curved measurement function.

use crate::common::{config, one_landmark_filter, sighting_of_7};
use kalmap_ekf::filter::{FilterConfig, Observation};
use kalmap_ekf::observation::RangeBearingModel;
use kalmap_ekf::{Ekf, Mode};
use nalgebra::{Matrix3, Vector2, Vector3};

const LANDMARK: [f64; 2] = [4.0, 3.0];
const TRUE_POSE: [f64; 3] = [0.3, -0.2, 0.6];

fn filter(iterations: u32, mode: Mode) -> Ekf {
    let config = FilterConfig {
        update_iterations: iterations,
        gate_probability: 1.0 - 1e-12,
        ..config()
    };
    // The prior believes θ = 0 with σ 0.5 rad; the truth is 0.6 rad.
    let cov = Matrix3::from_diagonal(&Vector3::new(0.04, 0.04, 0.25));
    one_landmark_filter(config, cov, LANDMARK, 1e-10, mode)
}

fn observation() -> Observation {
    sighting_of_7(LANDMARK, TRUE_POSE, 0.0)
}

/// ‖P₀⁻¹(x − x₀) − Hᵀ R⁻¹ (z − h(x))‖ for the pose x after the update: zero at the MAP.
fn map_gradient(ekf: &Ekf, prior: &Ekf) -> f64 {
    let x = ekf.state().pose();
    let x0 = prior.state().pose();
    let p0 = prior.state().pose_cov();
    let model = RangeBearingModel::new([0.2, 0.05]);
    let pred = model
        .predict(&x, &Vector2::from(LANDMARK))
        .expect("in range");
    let z = observation().z.as_vector();
    let nu = Vector2::new(
        z[0] - pred.z[0],
        kalmap_ekf::angle::wrap_angle(z[1] - pred.z[1]),
    );
    let r = config().measurement_cov_at(1.0);
    let g = p0.try_inverse().expect("invertible") * (x - x0)
        - pred.jac_pose.transpose() * r.try_inverse().expect("invertible") * nu;
    g.norm()
}

#[test]
fn the_gate_and_the_reported_nis_use_the_prior_linearisation() {
    for mode in [Mode::Localization, Mode::PriorSlam] {
        let plain = filter(1, mode).update(&observation());
        let iterated = filter(5, mode).update(&observation());
        assert_eq!(plain, iterated, "{mode}");
    }
}

#[test]
fn iterations_reach_the_maximum_a_posteriori_where_the_plain_update_does_not() {
    let prior = filter(1, Mode::Localization);
    let mut plain = filter(1, Mode::Localization);
    plain.update(&observation());
    let mut iterated = filter(20, Mode::Localization);
    iterated.update(&observation());
    let (g_plain, g_iterated) = (
        map_gradient(&plain, &prior),
        map_gradient(&iterated, &prior),
    );
    assert!(g_iterated < 1e-6, "IEKF gradient {g_iterated}");
    assert!(
        g_plain > 1e3 * g_iterated,
        "EKF {g_plain} vs IEKF {g_iterated}"
    );
    // And it lands nearer the truth.
    let err = |e: &Ekf| (e.state().pose() - Vector3::from(TRUE_POSE)).norm();
    assert!(err(&iterated) < err(&plain));
}

#[test]
fn iterated_slam_update_keeps_the_covariance_symmetric_and_positive() {
    let mut ekf = filter(5, Mode::PriorSlam);
    for _ in 0..20 {
        ekf.update(&observation());
    }
    assert_eq!(ekf.state().asymmetry(), 0.0);
    assert!(ekf.state().min_eigenvalue() > 0.0);
}
