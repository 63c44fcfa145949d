//! Motion models: how the robot pose moves under a control, with Jacobians.
//!
//! Every model integrates a pose `(x, y, θ)` over `dt_s` with a two-component control held
//! constant, and returns the Jacobians with respect to the pose and the control, so the filter
//! can propagate the covariance as `F P Fᵀ + V M Vᵀ + Q_add`.

mod ackermann;
mod velocity;

pub use ackermann::{AckermannModel, AckermannNoise};
pub use velocity::{VelocityModel, VelocityNoise};

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

/// The result of integrating one motion step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionStep {
    /// The new pose, heading wrapped to (−π, π].
    pub pose: Vector3<f64>,
    /// ∂pose' / ∂pose (F).
    pub jac_pose: Matrix3<f64>,
    /// ∂pose' / ∂control (V).
    pub jac_control: Matrix3x2<f64>,
}

/// A planar motion model with a two-component control.
pub trait MotionModel: Send + Sync + std::fmt::Debug {
    /// Integrates `pose` over `dt_s` seconds with `control` held constant.
    fn step(&self, pose: &Vector3<f64>, control: &Vector2<f64>, dt_s: f64) -> MotionStep;

    /// Covariance of the control over a step of `dt_s` (M in `V M Vᵀ`).
    fn control_covariance(&self, control: &Vector2<f64>, dt_s: f64) -> Matrix2<f64>;

    /// Additive state-space noise over a step of `dt_s` (zero unless configured).
    fn additive_noise(&self, dt_s: f64) -> Matrix3<f64>;

    /// The full process noise `V M Vᵀ + Q_add` for a step already integrated.
    fn process_noise(&self, step: &MotionStep, control: &Vector2<f64>, dt_s: f64) -> Matrix3<f64> {
        let m = self.control_covariance(control, dt_s);
        step.jac_control * m * step.jac_control.transpose() + self.additive_noise(dt_s)
    }
}
