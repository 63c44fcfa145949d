//! Candidate landmarks for an observation: a cheap distance pre-filter in the map frame, then
//! the innovation, its covariance and the NIS for the few that remain.

use crate::filter::{Ekf, Mode, innovation};
use crate::observation::RangeBearing;
use crate::state::POSE_DIM;
use nalgebra::{Matrix2, Matrix2x3, Vector2};

/// One landmark an observation could be of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub landmark_id: u32,
    /// State index of the landmark (SLAM modes), `None` for a fixed-map landmark.
    pub index: Option<usize>,
    pub jac_pose: Matrix2x3<f64>,
    pub jac_landmark: Matrix2<f64>,
    /// Bearing-wrapped innovation.
    pub nu: Vector2<f64>,
    /// Innovation covariance (for a fixed-map landmark it includes the map's covariance).
    pub s: Matrix2<f64>,
    pub nis: f64,
    pub log_det_s: f64,
}

impl Ekf {
    /// Landmarks close enough to where `z` puts its landmark, with their innovation statistics.
    /// `skip` excludes landmarks already taken in this scan.
    pub fn association_candidates(&self, z: &RangeBearing, skip: &[u32]) -> Vec<Candidate> {
        let state = &self.state;
        let pose = state.pose();
        let sensor = self.config.sensor;
        let r = self.measurement_cov(z.range_m);
        let guess = sensor.initialise(&pose, z).position;
        // P through any downdates held back in this scan.
        let entry = |r: usize, c: usize| self.cov_entry(r, c);
        let p_rr = nalgebra::Matrix3::from_fn(entry);
        // Conservative radius: 3σ of robot position, of heading times range, of the measurement.
        let robot_sigma =
            (entry(0, 0) + entry(1, 1)).max(0.0).sqrt() + z.range_m * entry(2, 2).max(0.0).sqrt();
        let meas_sigma = self.range_sigma_at(z.range_m) + z.range_m * self.config.bearing_sigma_rad;
        let base_radius = self.association.search_margin_m + 3.0 * (robot_sigma + meas_sigma);
        let z_vec = z.as_vector();
        let mut out = Vec::new();
        let mut consider =
            |id: u32, position: Vector2<f64>, cov: Matrix2<f64>, index: Option<usize>| {
                if skip.contains(&id) {
                    return;
                }
                let radius = base_radius + 3.0 * cov.trace().max(0.0).sqrt();
                if (position - guess).norm_squared() > radius * radius {
                    return;
                }
                let Some(pred) = sensor.predict(&pose, &position) else {
                    return;
                };
                let (hr, hl) = (pred.jac_pose, pred.jac_landmark);
                let mut s = hr * p_rr * hr.transpose() + r;
                match index {
                    Some(i) => {
                        let p_rl = self.cov_pose_landmark_block(i);
                        let p_ll = self.cov_diagonal_block(i);
                        let cross = hr * p_rl * hl.transpose();
                        s += cross + cross.transpose() + hl * p_ll * hl.transpose();
                    }
                    None => s += hl * cov * hl.transpose(),
                }
                let s = (s + s.transpose()) * 0.5;
                let det = s.determinant();
                let Some(s_inv) = s.try_inverse() else { return };
                if det.is_nan() || det <= 0.0 {
                    return;
                }
                let nu = innovation(&z_vec, &pred.z);
                let nis = nu.dot(&(s_inv * nu));
                out.push(Candidate {
                    landmark_id: id,
                    index,
                    jac_pose: hr,
                    jac_landmark: hl,
                    nu,
                    s,
                    nis,
                    log_det_s: det.ln(),
                });
            };
        match self.mode {
            Mode::Localization => {
                for l in self.fixed_map.iter() {
                    consider(l.id, l.position_m, l.cov_m2, None);
                }
            }
            Mode::Slam | Mode::PriorSlam => {
                let ids = state.landmark_ids();
                let index = |slot: usize| POSE_DIM + 2 * slot;
                // No landmark's radius exceeds the one of the largest marginal, so beyond it the
                // test in `consider` rejects too: skip the covariance there (the margin covers
                // the rounding between the two ways the marginal is read). A NaN trace turns
                // the shortcut off.
                let largest_trace = self.largest_landmark_trace();
                let reach = (base_radius + 3.0 * largest_trace.sqrt()) * (1.0 + 1e-6);
                let reach_squared = reach * reach;
                for (slot, &id) in ids.iter().enumerate() {
                    let i = index(slot);
                    let position = Vector2::new(state.mean[i], state.mean[i + 1]);
                    if (position - guess).norm_squared() > reach_squared {
                        continue;
                    }
                    let cov = self.cov_diagonal_block(i);
                    consider(id, position, cov, Some(i));
                }
            }
        }
        out
    }
}
