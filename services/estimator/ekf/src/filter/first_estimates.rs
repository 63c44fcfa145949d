//! First-estimates Jacobians (FEJ, Huang, Mourikis & Roumeliotis 2008): in SLAM the EKF's
//! Jacobians, evaluated at ever-changing estimates, give the filter information about the
//! global heading and position that no measurement contains, so the whole map ends up
//! rotated and over-confident. Linearising at the first estimate of each state instead keeps
//! the unobservable directions unobservable:
//!
//! * the propagation Jacobian's heading column uses the displacement between the
//!   *predicted* poses of consecutive steps (not predicted − updated);
//! * an observation's Jacobian is evaluated at the predicted pose and at the landmark's
//!   position when it entered the state.
//!
//! The innovation is still computed at the current estimate. Only used in slam and
//! prior-slam (in localization the pose is observable and the map is fixed).

use nalgebra::{Matrix3, Vector2, Vector3};
use std::collections::HashMap;

/// The linearisation points FEJ keeps.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct FirstEstimates {
    /// The pose the last prediction produced, before any update (x̂ₖ|ₖ₋₁).
    pub(crate) predicted_pose: Option<Vector3<f64>>,
    /// Each landmark's position when it entered the state.
    pub(crate) landmarks: HashMap<u32, Vector2<f64>>,
}

impl FirstEstimates {
    /// The FEJ propagation Jacobian from the model's `jac_pose`, evaluated at `pose` (the
    /// updated pose x̂ₖ|ₖ). Valid for models whose displacement is a body-frame displacement
    /// rotated by θ, so that ∂(x', y')/∂θ = (−Δy, Δx) (every model here; a test checks it):
    /// replacing Δ by x̂ₖ₊₁|ₖ − x̂ₖ|ₖ₋₁ shifts that column by the update's correction.
    pub(crate) fn propagation_jacobian(
        &self,
        jac_pose: &Matrix3<f64>,
        pose: &Vector3<f64>,
    ) -> Matrix3<f64> {
        let mut f = *jac_pose;
        if let Some(predicted) = self.predicted_pose {
            f[(0, 2)] -= pose[1] - predicted[1];
            f[(1, 2)] += pose[0] - predicted[0];
        }
        f
    }

    /// The pose to linearise an observation at: the predicted pose, or `pose` before any
    /// prediction.
    pub(crate) fn observation_pose(&self, pose: &Vector3<f64>) -> Vector3<f64> {
        self.predicted_pose.unwrap_or(*pose)
    }

    /// The landmark position to linearise at (recorded on first use if missing).
    pub(crate) fn landmark(&mut self, id: u32, current: &Vector2<f64>) -> Vector2<f64> {
        *self.landmarks.entry(id).or_insert(*current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{AckermannModel, AckermannNoise, MotionModel, VelocityModel};
    use nalgebra::Vector2;

    /// The correction is valid only if a model's heading column is (−Δy, Δx).
    #[test]
    fn every_model_has_the_rotated_displacement_heading_column() {
        let pose = Vector3::new(1.0, -2.0, 0.7);
        let models: [Box<dyn MotionModel>; 2] = [
            Box::new(VelocityModel::default()),
            Box::new(AckermannModel::victoria_park(AckermannNoise::default())),
        ];
        for model in &models {
            for control in [
                Vector2::new(1.5, 0.0),
                Vector2::new(2.0, 0.3),
                Vector2::new(0.0, 0.0),
            ] {
                let step = model.step(&pose, &control, 0.1);
                let (dx, dy) = (step.pose[0] - pose[0], step.pose[1] - pose[1]);
                assert!((step.jac_pose[(0, 2)] + dy).abs() < 1e-12, "{model:?}");
                assert!((step.jac_pose[(1, 2)] - dx).abs() < 1e-12, "{model:?}");
            }
        }
    }

    /// FEJ's point: the propagation maps the unobservable rotation direction at the predicted
    /// pose, (−y, x, 1), onto the same direction at the next predicted pose, whatever the
    /// update moved in between, so no measurement can appear to observe the global heading.
    #[test]
    fn the_propagation_keeps_the_rotation_direction_of_the_predicted_poses() {
        let model = VelocityModel::default();
        let predicted = Vector3::new(2.0, 1.0, 0.3);
        let fej = FirstEstimates {
            predicted_pose: Some(predicted),
            ..Default::default()
        };
        // An update moved the pose away from the prediction.
        let updated = Vector3::new(2.2, 0.9, 0.25);
        let step = model.step(&updated, &Vector2::new(1.0, 0.2), 0.5);
        let f = fej.propagation_jacobian(&step.jac_pose, &updated);
        let rotation = |p: &Vector3<f64>| Vector3::new(-p[1], p[0], 1.0);
        let mapped = f * rotation(&predicted);
        assert!(
            (mapped - rotation(&step.pose)).norm() < 1e-12,
            "{mapped} vs {}",
            step.pose
        );
        // Without FEJ the same holds only at the updated pose.
        let plain = step.jac_pose * rotation(&predicted);
        assert!((plain - rotation(&step.pose)).norm() > 0.05);
    }
}
