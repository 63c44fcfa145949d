//! Prediction: only the robot rows and columns of P change, so it costs O(N).

use super::Ekf;
use crate::state::POSE_DIM;
use nalgebra::{Vector2, Vector3};

impl Ekf {
    /// Moves the pose over `dt_s` seconds under `control`.
    ///
    /// `P_rr ← F P_rr Fᵀ + Q`, `P_rm ← F P_rm` (and its transpose); landmark blocks are untouched.
    pub fn predict(&mut self, control: &Vector2<f64>, dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let pose = self.state.pose();
        let step = self.motion.step(&pose, control, dt_s);
        let q = self.motion.process_noise(&step, control, dt_s);
        let f = step.jac_pose;

        let n = self.state.dim();
        let cov = &mut self.state.cov;
        let p_rr = cov.fixed_view::<3, 3>(0, 0).into_owned();
        let new_rr = f * p_rr * f.transpose() + q;
        let new_rr = (new_rr + new_rr.transpose()) * 0.5;
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&new_rr);
        for j in POSE_DIM..n {
            let column = Vector3::new(cov[(0, j)], cov[(1, j)], cov[(2, j)]);
            let moved = f * column;
            for r in 0..POSE_DIM {
                cov[(r, j)] = moved[r];
                cov[(j, r)] = moved[r];
            }
        }
        self.heading_rate_radps = crate::angle::wrap_angle(step.pose[2] - pose[2]) / dt_s;
        self.state.mean.fixed_rows_mut::<3>(0).copy_from(&step.pose);
        self.counters.predictions += 1;
    }
}
