//! The Ackermann (car-like) model of the ACFR Victoria Park vehicle, in the laser frame.
//!
//! State: the laser's position and the vehicle heading φ; control: the speed measured by the
//! encoder on the rear-left wheel `v_e` and the steering angle α (> 0 turns left). The encoder
//! sits `encoder_offset_m` (H) left of the rear-axle centre, so the centre's speed is
//! `v_c = v_e / (1 − tan α · H / L)`; the laser sits `laser_ahead_m` (a) ahead of the rear
//! axle and `laser_left_m` (b) to the left. With `ω = v_c tan α / L`:
//!
//! ```text
//! ẋ = v_c cos φ − ω (a sin φ + b cos φ)
//! ẏ = v_c sin φ + ω (a cos φ − b sin φ)
//! φ̇ = ω
//! ```
//!
//! integrated with one Euler step per control (25 ms on Victoria Park), as in Guivant & Nebot.

use super::{MotionModel, MotionStep};
use crate::angle::wrap_angle;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

/// Control noise densities: the variance over a step of `dt` is `density / dt`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AckermannNoise {
    /// Encoder speed, (m/s)²·s.
    pub speed_density: f64,
    /// Steering angle, rad²·s.
    pub steering_density: f64,
    /// Additive noise density on (x, y, φ): m²/s, m²/s, rad²/s.
    pub additive: [f64; 3],
}

impl Default for AckermannNoise {
    fn default() -> Self {
        Self {
            speed_density: 0.005,
            steering_density: 6.25e-4,
            additive: [0.0; 3],
        }
    }
}

/// Vehicle geometry and noise.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AckermannModel {
    /// L: wheelbase, m.
    pub wheelbase_m: f64,
    /// H: encoder wheel left of the rear-axle centre, m.
    pub encoder_offset_m: f64,
    /// a: laser ahead of the rear axle, m.
    pub laser_ahead_m: f64,
    /// b: laser left of the vehicle axis, m.
    pub laser_left_m: f64,
    pub noise: AckermannNoise,
}

impl AckermannModel {
    /// The Victoria Park ute: L = 2.83 m, H = 0.76 m, a = 3.78 m, b = 0.50 m.
    pub fn victoria_park(noise: AckermannNoise) -> Self {
        Self {
            wheelbase_m: 2.83,
            encoder_offset_m: 0.76,
            laser_ahead_m: 3.78,
            laser_left_m: 0.50,
            noise,
        }
    }

    /// `(v_c, ω)` and their derivatives with respect to `(v_e, α)`.
    fn rates(&self, control: &Vector2<f64>) -> (f64, f64, Vector2<f64>, Vector2<f64>) {
        let (ve, alpha) = (control[0], control[1]);
        let l = self.wheelbase_m;
        let t = alpha.tan();
        let sec2 = 1.0 + t * t;
        let d = 1.0 - t * self.encoder_offset_m / l;
        let vc = ve / d;
        let dvc = Vector2::new(1.0 / d, ve * self.encoder_offset_m / l * sec2 / (d * d));
        let w = vc * t / l;
        let dw = Vector2::new(dvc[0] * t / l, (dvc[1] * t + vc * sec2) / l);
        (vc, w, dvc, dw)
    }
}

impl MotionModel for AckermannModel {
    fn step(&self, pose: &Vector3<f64>, control: &Vector2<f64>, dt_s: f64) -> MotionStep {
        let (vc, w, dvc, dw) = self.rates(control);
        let (s, c) = pose[2].sin_cos();
        let (a, b) = (self.laser_ahead_m, self.laser_left_m);
        let lever_x = a * s + b * c; // ω multiplies −lever_x in ẋ
        let lever_y = a * c - b * s; // and +lever_y in ẏ
        let xdot = vc * c - w * lever_x;
        let ydot = vc * s + w * lever_y;
        let new_pose = Vector3::new(
            pose[0] + dt_s * xdot,
            pose[1] + dt_s * ydot,
            wrap_angle(pose[2] + dt_s * w),
        );
        // ∂lever_x/∂φ = lever_y, ∂lever_y/∂φ = −lever_x.
        let jac_pose = Matrix3::new(
            1.0,
            0.0,
            dt_s * (-vc * s - w * lever_y),
            0.0,
            1.0,
            dt_s * (vc * c - w * lever_x),
            0.0,
            0.0,
            1.0,
        );
        let col = |k: usize| {
            Vector3::new(
                dt_s * (dvc[k] * c - dw[k] * lever_x),
                dt_s * (dvc[k] * s + dw[k] * lever_y),
                dt_s * dw[k],
            )
        };
        let jac_control = Matrix3x2::from_columns(&[col(0), col(1)]);
        MotionStep {
            pose: new_pose,
            jac_pose,
            jac_control,
        }
    }

    fn control_covariance(&self, _control: &Vector2<f64>, dt_s: f64) -> Matrix2<f64> {
        if dt_s <= 0.0 {
            return Matrix2::zeros();
        }
        Matrix2::new(
            self.noise.speed_density / dt_s,
            0.0,
            0.0,
            self.noise.steering_density / dt_s,
        )
    }

    fn additive_noise(&self, dt_s: f64) -> Matrix3<f64> {
        let q = self.noise.additive;
        Matrix3::from_diagonal(&Vector3::new(q[0], q[1], q[2])) * dt_s.max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_ahead_moves_the_laser_along_the_heading() {
        let m = AckermannModel::victoria_park(AckermannNoise::default());
        let s = m.step(&Vector3::new(1.0, 2.0, 0.5), &Vector2::new(4.0, 0.0), 0.025);
        let expected = Vector3::new(1.0 + 0.1 * 0.5f64.cos(), 2.0 + 0.1 * 0.5f64.sin(), 0.5);
        assert!((s.pose - expected).norm() < 1e-12);
    }

    #[test]
    fn steering_left_turns_counter_clockwise_and_the_encoder_offset_speeds_the_centre_up() {
        let m = AckermannModel::victoria_park(AckermannNoise::default());
        let (vc, w, _, _) = m.rates(&Vector2::new(3.0, 0.2));
        assert!(w > 0.0);
        assert!(
            vc > 3.0,
            "the left rear wheel is on the inside of a left turn"
        );
    }
}
