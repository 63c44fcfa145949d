//! The velocity (unicycle) model with exact arc integration.
//!
//! With `φ = ω dt` and `s = v dt` the exact displacement along the arc is
//! `Δx = s (cos θ a(φ) − sin θ b(φ))`, `Δy = s (sin θ a(φ) + cos θ b(φ))`, `Δθ = φ`, where
//! `a(φ) = sin φ / φ` and `b(φ) = (1 − cos φ) / φ`. Written this way the straight-line limit is
//! analytic: near φ = 0 both functions (and their derivatives) are evaluated from their Taylor
//! series instead of dividing by a tiny ω.

use super::{MotionModel, MotionStep};
use crate::angle::wrap_angle;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

/// Below this |φ| the series are used; their truncation error is far below f64 resolution here.
const SERIES_LIMIT: f64 = 1e-2;

/// Control noise as spectral densities: the variance of a control held over `dt` is
/// `density / dt`, so the pose noise grows with elapsed time, not with the number of steps
/// (odometry stamps are irregular on real robots).
///
/// `var_v = v_const + v_per_v2 v² + v_per_w2 ω²` in (m/s)²·s, likewise for ω in (rad/s)²·s.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VelocityNoise {
    pub v_const: f64,
    pub v_per_v2: f64,
    pub v_per_w2: f64,
    pub w_const: f64,
    pub w_per_v2: f64,
    pub w_per_w2: f64,
    /// Additive noise density on (x, y, θ), in m²/s, m²/s, rad²/s.
    pub additive: [f64; 3],
}

impl Default for VelocityNoise {
    fn default() -> Self {
        Self {
            v_const: 1e-4,
            v_per_v2: 0.01,
            v_per_w2: 0.0,
            w_const: 1e-4,
            w_per_v2: 0.0,
            w_per_w2: 0.01,
            additive: [0.0; 3],
        }
    }
}

/// Unicycle model: control `(v_mps, omega_radps)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityModel {
    pub noise: VelocityNoise,
}

impl VelocityModel {
    pub fn new(noise: VelocityNoise) -> Self {
        Self { noise }
    }
}

/// `(a, b, a', b')` for `a = sin φ / φ`, `b = (1 − cos φ) / φ`.
fn arc_functions(phi: f64) -> (f64, f64, f64, f64) {
    if phi.abs() < SERIES_LIMIT {
        let p2 = phi * phi;
        let a = 1.0 - p2 / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0));
        let b = phi / 2.0 * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0 * (1.0 - p2 / 56.0)));
        let da = -phi / 3.0 * (1.0 - p2 / 10.0 * (1.0 - p2 / 28.0));
        let db = 0.5 - p2 / 8.0 * (1.0 - p2 / 18.0 * (1.0 - p2 / 40.0));
        (a, b, da, db)
    } else {
        let (s, c) = phi.sin_cos();
        // 1 − cos φ = 2 sin²(φ/2) avoids the cancellation near φ = 0.
        let half = (0.5 * phi).sin();
        let one_minus_cos = 2.0 * half * half;
        let a = s / phi;
        let b = one_minus_cos / phi;
        let da = (phi * c - s) / (phi * phi);
        let db = (phi * s - one_minus_cos) / (phi * phi);
        (a, b, da, db)
    }
}

impl MotionModel for VelocityModel {
    fn step(&self, pose: &Vector3<f64>, control: &Vector2<f64>, dt_s: f64) -> MotionStep {
        let (v, w) = (control[0], control[1]);
        let theta = pose[2];
        let (sin_t, cos_t) = theta.sin_cos();
        let phi = w * dt_s;
        let dist = v * dt_s;
        let (a, b, da, db) = arc_functions(phi);

        let ux = cos_t * a - sin_t * b; // unit-ish direction of the chord, times chord/dist
        let uy = sin_t * a + cos_t * b;
        let dx = dist * ux;
        let dy = dist * uy;

        let new_pose = Vector3::new(pose[0] + dx, pose[1] + dy, wrap_angle(theta + phi));

        let jac_pose = Matrix3::new(
            1.0, 0.0, -dy, //
            0.0, 1.0, dx, //
            0.0, 0.0, 1.0,
        );
        let dux_dphi = cos_t * da - sin_t * db;
        let duy_dphi = sin_t * da + cos_t * db;
        let jac_control = Matrix3x2::new(
            dt_s * ux,
            dist * dt_s * dux_dphi,
            dt_s * uy,
            dist * dt_s * duy_dphi,
            0.0,
            dt_s,
        );
        MotionStep {
            pose: new_pose,
            jac_pose,
            jac_control,
        }
    }

    fn control_covariance(&self, control: &Vector2<f64>, dt_s: f64) -> Matrix2<f64> {
        if dt_s <= 0.0 {
            return Matrix2::zeros();
        }
        let n = &self.noise;
        let (v2, w2) = (control[0] * control[0], control[1] * control[1]);
        let var_v = n.v_const + n.v_per_v2 * v2 + n.v_per_w2 * w2;
        let var_w = n.w_const + n.w_per_v2 * v2 + n.w_per_w2 * w2;
        Matrix2::new(var_v / dt_s, 0.0, 0.0, var_w / dt_s)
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
    fn straight_line_and_quarter_circle() {
        let m = VelocityModel::default();
        let s = m.step(&Vector3::new(1.0, 2.0, 0.0), &Vector2::new(2.0, 0.0), 0.5);
        assert!((s.pose - Vector3::new(2.0, 2.0, 0.0)).norm() < 1e-15);
        // Quarter circle of radius 1 from the origin heading +x ends at (1, 1) heading +y.
        let q = m.step(
            &Vector3::zeros(),
            &Vector2::new(std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2),
            1.0,
        );
        assert!((q.pose - Vector3::new(1.0, 1.0, std::f64::consts::FRAC_PI_2)).norm() < 1e-12);
    }

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        let below = arc_functions(SERIES_LIMIT * (1.0 - 1e-12));
        let above = arc_functions(SERIES_LIMIT * (1.0 + 1e-12));
        for (x, y) in [
            (below.0, above.0),
            (below.1, above.1),
            (below.2, above.2),
            (below.3, above.3),
        ] {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }
}
