//! Pose NEES: the estimation error normalised by the filter's own pose covariance, the one
//! definition every scorer uses (`kalmap eval`, `kalmap plot --consistency`, the launcher's
//! summary).

use crate::angle::wrap_angle;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sigma_on_each_axis_is_three_and_the_heading_wraps() {
        let cov = Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 0.01));
        let truth = Vector3::new(1.0, 1.0, std::f64::consts::PI - 0.05);
        let pose = Vector3::new(3.0, 0.0, -std::f64::consts::PI + 0.05);
        let nees = pose_nees(&pose, &truth, &cov).expect("positive definite");
        assert!((nees - 3.0).abs() < 1e-9, "{nees}");
        assert_eq!(pose_nees(&pose, &truth, &Matrix3::zeros()), None);
    }
}
