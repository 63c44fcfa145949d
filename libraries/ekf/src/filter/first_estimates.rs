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
//!
//! First estimates can be poor (a landmark initialised while the heading was 10° off keeps
//! that linearisation point forever). The observability-constrained variant (OC-EKF, Huang,
//! Mourikis & Roumeliotis, IJRR 2010) keeps FEJ's propagation but takes each observation's
//! Jacobian at the current estimate and projects out the part that would observe the
//! unobservable directions: `H* = H (I − N (NᵀN)⁻¹ Nᵀ)`, with N the global translation and
//! rotation at the predicted pose and the landmark's first estimate, so that `H* N = 0` and
//! the propagation carries N forward exactly. With iterated updates every iterate's Jacobian
//! is projected the same way (N stays at the predicted pose and the first estimate), so the
//! Gauss–Newton steps cannot observe the unobservable directions either.

use crate::observation::PredictedObservation;
use nalgebra::{Matrix2, Matrix2x3, Matrix3, SMatrix, Vector2, Vector3};
use std::collections::HashMap;

/// Where the filter's Jacobians are evaluated in slam and prior-slam.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Linearisation {
    /// At the current estimate: the plain EKF.
    #[default]
    Current,
    /// First-estimates Jacobians (FEJ).
    FirstEstimates,
    /// FEJ propagation; observation Jacobians at the current estimate, projected (OC-EKF).
    ObservabilityConstrained,
}

crate::names::named_values!(Linearisation, UnknownLinearisation, "linearisation", {
    Current => "current",
    FirstEstimates => "first-estimates",
    ObservabilityConstrained => "observability-constrained",
});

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

    /// Where the OC-EKF projects an iterated update's Jacobians (the predicted pose and the
    /// landmark's first estimate), or `None` for the other linearisations, whose iterations
    /// take the Jacobians at the iterates.
    pub(crate) fn null_space_point(
        &mut self,
        linearisation: Linearisation,
        id: u32,
        pose: &Vector3<f64>,
        landmark: &Vector2<f64>,
    ) -> Option<NullSpacePoint> {
        (linearisation == Linearisation::ObservabilityConstrained).then(|| NullSpacePoint {
            pose: self.observation_pose(pose),
            landmark: self.landmark(id, landmark),
        })
    }

    /// H's robot and landmark blocks (slam modes) for an observation of landmark `id` whose
    /// prediction at the current estimate (`pose`, `landmark`) is `current`; `None` if the
    /// linearisation point is degenerate (the landmark on the sensor).
    pub(crate) fn observation_jacobians(
        &mut self,
        linearisation: Linearisation,
        sensor: &crate::observation::RangeBearingModel,
        id: u32,
        pose: &Vector3<f64>,
        landmark: &Vector2<f64>,
        current: &PredictedObservation,
    ) -> Option<(Matrix2x3<f64>, Matrix2<f64>)> {
        if linearisation == Linearisation::Current {
            return Some((current.jac_pose, current.jac_landmark));
        }
        let lin_pose = self.observation_pose(pose);
        let lin_landmark = self.landmark(id, landmark);
        if linearisation == Linearisation::FirstEstimates {
            sensor
                .predict(&lin_pose, &lin_landmark)
                .map(|lin| (lin.jac_pose, lin.jac_landmark))
        } else {
            Some(constrained(current, &lin_pose, &lin_landmark))
        }
    }
}

/// The state at which the unobservable directions N are taken (see [`project`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NullSpacePoint {
    pub pose: Vector3<f64>,
    pub landmark: Vector2<f64>,
}

/// `H (I − N (NᵀN)⁻¹ Nᵀ)` over (robot x, y, θ, landmark x, y), N = translation in x, in y, and
/// rotation about the origin at (`pose`, `landmark`).
fn constrained(
    current: &PredictedObservation,
    pose: &Vector3<f64>,
    landmark: &Vector2<f64>,
) -> (Matrix2x3<f64>, Matrix2<f64>) {
    let mut h = SMatrix::<f64, 2, 5>::zeros();
    h.fixed_view_mut::<2, 3>(0, 0).copy_from(&current.jac_pose);
    h.fixed_view_mut::<2, 2>(0, 3)
        .copy_from(&current.jac_landmark);
    let projected = project(
        &h,
        &NullSpacePoint {
            pose: *pose,
            landmark: *landmark,
        },
    );
    (
        projected.fixed_view::<2, 3>(0, 0).into_owned(),
        projected.fixed_view::<2, 2>(0, 3).into_owned(),
    )
}

/// `h (I − N (NᵀN)⁻¹ Nᵀ)` for h over (robot x, y, θ, landmark x, y), N at `at`: the
/// part of h that would observe the global translation or rotation removed.
pub(crate) fn project(h: &SMatrix<f64, 2, 5>, at: &NullSpacePoint) -> SMatrix<f64, 2, 5> {
    let (pose, landmark) = (at.pose, at.landmark);
    #[rustfmt::skip]
    let n = SMatrix::<f64, 5, 3>::from_row_slice(&[
        1.0, 0.0, -pose[1],
        0.0, 1.0, pose[0],
        0.0, 0.0, 1.0,
        1.0, 0.0, -landmark[1],
        0.0, 1.0, landmark[0],
    ]);
    // NᵀN is positive definite: its translation block is 2I and the rotation column has a 1
    // where the translations have 0.
    let Some(inverse) = (n.transpose() * n).try_inverse() else {
        return *h;
    };
    h - h * n * inverse * n.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{AckermannModel, AckermannNoise, MotionModel, VelocityModel};
    use nalgebra::Vector2;

    #[test]
    fn names_round_trip() {
        for l in [
            Linearisation::Current,
            Linearisation::FirstEstimates,
            Linearisation::ObservabilityConstrained,
        ] {
            assert_eq!(l.as_str().parse::<Linearisation>(), Ok(l));
        }
        assert!("fej".parse::<Linearisation>().is_err());
    }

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

    fn n_matrix(pose: &Vector3<f64>, landmark: &Vector2<f64>) -> SMatrix<f64, 5, 3> {
        SMatrix::<f64, 5, 3>::from_row_slice(&[
            1.0,
            0.0,
            -pose[1],
            0.0,
            1.0,
            pose[0],
            0.0,
            0.0,
            1.0,
            1.0,
            0.0,
            -landmark[1],
            0.0,
            1.0,
            landmark[0],
        ])
    }

    fn stacked(jacobians: &(Matrix2x3<f64>, Matrix2<f64>)) -> SMatrix<f64, 2, 5> {
        let mut h = SMatrix::<f64, 2, 5>::zeros();
        h.fixed_view_mut::<2, 3>(0, 0).copy_from(&jacobians.0);
        h.fixed_view_mut::<2, 2>(0, 3).copy_from(&jacobians.1);
        h
    }

    /// The projected Jacobian observes neither global translation nor rotation at the
    /// constraint's points, and leaves a Jacobian that already does not unchanged.
    #[test]
    fn the_constrained_jacobian_does_not_observe_the_unobservable_directions() {
        let sensor = crate::observation::RangeBearingModel::new([0.2, 0.05]);
        let (pose, landmark) = (Vector3::new(1.0, 2.0, 0.4), Vector2::new(5.0, 3.5));
        let current = sensor.predict(&pose, &landmark).expect("in front");
        // Constraint points off the current estimate (an old prediction, a poor first estimate).
        let (lin_pose, lin_landmark) = (Vector3::new(1.3, 1.8, 0.5), Vector2::new(4.6, 3.9));
        let h = stacked(&constrained(&current, &lin_pose, &lin_landmark));
        assert!((h * n_matrix(&lin_pose, &lin_landmark)).norm() < 1e-12);
        let plain = stacked(&(current.jac_pose, current.jac_landmark));
        assert!((plain * n_matrix(&lin_pose, &lin_landmark)).norm() > 1e-3);
        let same = stacked(&constrained(&current, &pose, &landmark));
        assert!(
            (same - plain).norm() < 1e-12,
            "already unobservable: unchanged"
        );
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
