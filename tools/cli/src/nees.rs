//! Pose NEES: the estimation error normalised by the filter's own pose covariance, the one
//! definition `kalmap eval` (simulation and datasets) and `kalmap plot --consistency` score.

use kalmap_ekf::angle::wrap_angle;
use nalgebra::{Matrix3, Vector3};

/// `eᵀ P⁻¹ e` of `pose` (x_m, y_m, θ_rad) against `truth`, with the heading error wrapped
/// (3 degrees of freedom), or `None` when `pose_cov` is not positive definite.
pub fn pose_nees(
    pose: &Vector3<f64>,
    truth: &Vector3<f64>,
    pose_cov: &Matrix3<f64>,
) -> Option<f64> {
    let e = Vector3::new(
        pose[0] - truth[0],
        pose[1] - truth[1],
        wrap_angle(pose[2] - truth[2]),
    );
    Some(e.dot(&pose_cov.cholesky()?.solve(&e)))
}
