//! Prediction: only the robot rows and columns of P change, so it costs O(N).

use super::Ekf;
use crate::state::POSE_DIM;
use nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3};

impl Ekf {
    /// Moves the pose over `dt_s` seconds under `control`.
    ///
    /// `P_rr ← F P_rr Fᵀ + Q`, `P_mr ← P_mr Fᵀ`; landmark blocks are untouched. `P_mr` is the
    /// stored part of the three robot columns, so this streams three contiguous columns.
    pub fn predict(&mut self, control: &Vector2<f64>, dt_s: f64) {
        self.predict_with(control, dt_s, |_, _| Matrix3::zeros());
    }

    /// [`Self::predict`] with process noise `extra(F, V)` added to the pose block, given the
    /// pose Jacobian F the covariance is propagated with and the control Jacobian V (the
    /// odometry scales' share, [`crate::odometry_scale`]); `extra` is called only when it
    /// predicts (`dt_s` positive).
    pub fn predict_with(
        &mut self,
        control: &Vector2<f64>,
        dt_s: f64,
        extra: impl FnOnce(&Matrix3<f64>, &Matrix3x2<f64>) -> Matrix3<f64>,
    ) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let pose = self.state.pose();
        let step = self.motion.step(&pose, control, dt_s);
        let f = if self.uses_first_estimates() {
            self.first_estimates
                .propagation_jacobian(&step.jac_pose, &pose)
        } else {
            step.jac_pose
        };
        let q = self.motion.process_noise(&step, control, dt_s) + extra(&f, &step.jac_control);

        if self.compressed.is_on() {
            self.compressed.predict(&f, &q);
            self.store_compressed_pose_block();
            self.finish_prediction(&pose, &step.pose, dt_s);
            return;
        }
        let cov = &mut self.state.cov;
        let p_rr = cov.block::<3, 3>(0, 0);
        let new_rr = f * p_rr * f.transpose() + q;
        for r in 0..POSE_DIM {
            for c in 0..=r {
                cov.set(r, c, 0.5 * (new_rr[(r, c)] + new_rr[(c, r)]));
            }
        }
        // Rows 3.. of columns 0, 1, 2: each row [p0 p1 p2] becomes F·[p0 p1 p2].
        let (c0, c1, c2) = cov.robot_columns_mut();
        for ((p0, p1), p2) in c0.iter_mut().zip(c1.iter_mut()).zip(c2.iter_mut()) {
            let moved = f * Vector3::new(*p0, *p1, *p2);
            (*p0, *p1, *p2) = (moved[0], moved[1], moved[2]);
        }
        self.finish_prediction(&pose, &step.pose, dt_s);
    }

    fn finish_prediction(&mut self, pose: &Vector3<f64>, predicted: &Vector3<f64>, dt_s: f64) {
        self.heading_rate_radps = crate::angle::wrap_angle(predicted[2] - pose[2]) / dt_s;
        self.state.mean.fixed_rows_mut::<3>(0).copy_from(predicted);
        self.first_estimates.predicted_pose = Some(*predicted);
        self.counters.predictions += 1;
    }
}
