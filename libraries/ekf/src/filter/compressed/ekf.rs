//! The filter's side of a compressed interval: the update, landmark initialisation and
//! removal while one is on.

use super::ActiveH;
use crate::state::POSE_DIM;
use nalgebra::{Matrix2, Matrix2x3};

impl crate::filter::Ekf {
    /// Removes landmark `id` from the state (O(N²) unless it was started in the current
    /// compressed interval, which needs no global update).
    pub(crate) fn remove_landmark(&mut self, id: u32) -> bool {
        let Some(i) = self.state.landmark_index(id) else {
            return false;
        };
        if !(self.compressed.is_on() && self.compressed.remove_new_landmark(i)) {
            self.settle();
        }
        self.state.remove_landmark(id)
    }

    /// [`crate::filter::Ekf::kalman_update`] while compressed: the same gate and outcome, on A.
    pub(crate) fn kalman_update_compressed(
        &mut self,
        jac_pose: Option<Matrix2x3<f64>>,
        jac_landmark: Option<(usize, Matrix2<f64>)>,
        nu: nalgebra::Vector2<f64>,
        r: Matrix2<f64>,
        gated: bool,
    ) -> crate::filter::UpdateOutcome {
        use crate::filter::UpdateOutcome;
        let landmark =
            jac_landmark.map(|(k, h)| (self.compressed.active_slot(&self.state.cov, k), h));
        let h = ActiveH {
            pose: jac_pose,
            landmark,
        };
        let s = self.compressed.innovation_cov(&h, &r);
        let robust = gated.then_some(self.config.cauchy_half_weight_nis);
        let gate_nis = gated.then_some(self.gate_nis);
        let (s_inv, nis) = match crate::filter::update::robust_gate(&s, &r, &nu, gate_nis, robust) {
            Ok(gated) => gated,
            Err(outcome) => return outcome,
        };
        let mean = self.state.mean.as_mut_slice();
        self.compressed.update(&h, &s_inv, &[nu[0], nu[1]], mean);
        mean[2] = crate::angle::wrap_angle(mean[2]);
        self.store_compressed_pose_block();
        UpdateOutcome::Used { nis }
    }

    /// Keeps the stored pose block current (what [`crate::filter::Ekf::state`]'s `pose_cov` reads).
    pub(crate) fn store_compressed_pose_block(&mut self) {
        let p_rr = self.compressed.pose_block();
        for r in 0..POSE_DIM {
            for c in 0..=r {
                self.state.cov.set(r, c, p_rr[(r, c)]);
            }
        }
    }

    /// Undelayed initialisation while compressed: the landmark joins A.
    pub(crate) fn initialise_landmark_compressed(
        &mut self,
        observation: &crate::filter::Observation,
    ) -> crate::filter::UpdateOutcome {
        let pose = self.state.pose();
        let init = self.config.sensor.initialise(&pose, &observation.z);
        if !init.position.iter().all(|v| v.is_finite()) {
            return crate::filter::UpdateOutcome::Degenerate;
        }
        let (gr, gz) = (init.jac_pose, init.jac_measurement);
        let p_rr = self.compressed.pose_block();
        let cov_ll = gr * p_rr * gr.transpose()
            + gz * self.measurement_cov(observation.z.range_m) * gz.transpose();
        // The stored rows stay zero until the global update writes them.
        let index = self.state.push_landmark_with(
            observation.landmark_id,
            init.position,
            cov_ll,
            &Matrix2x3::zeros(),
            None,
        );
        self.compressed.add_landmark(index, &gr, &cov_ll);
        self.first_estimates
            .landmarks
            .insert(observation.landmark_id, init.position);
        crate::filter::UpdateOutcome::Initialised { index }
    }
}
