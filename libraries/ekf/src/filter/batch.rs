//! The batch update: a scan's observations folded into one pass over P.
//!
//! All observations of landmarks already in the state are linearised at the same (prior) mean
//! and stacked: H is 2m × N, `R` block-diagonal, `W = P Hᵀ` (N × 2m), `S = H W + R`,
//! `S = L Lᵀ`, `U = W L⁻ᵀ`. Then `x += U L⁻¹ ν` and `P −= U Uᵀ`, a symmetric rank-2m downdate
//! done once over the stored triangle instead of m rank-2 passes.
//!
//! How it differs from m sequential updates (the default of [`Ekf::update_scan`]):
//! * **Same result where the maths agrees.** For a fixed linearisation (H and the predicted
//!   measurement evaluated at one mean) the two are the same linear-Gaussian update, equal up to
//!   rounding. A test checks this against a dense sequential filter linearised at the prior.
//! * **Relinearisation.** Sequential updates evaluate observation k's Jacobian and prediction
//!   at the mean left by observations 1..k−1; the batch uses the prior mean for all. The results
//!   differ at second order in the correction (small when the corrections are small compared
//!   with the curvature of the range-bearing model).
//! * **Gating.** Each observation is gated on its own 2×2 block of S at the prior; sequentially,
//!   later observations are gated against an already-updated (tighter) P and mean.
//! * **New landmarks** are initialised after the fold, from the updated pose, in scan order
//!   (sequentially they enter at their place in the scan, from a partly updated pose).
//!
//! Cost: W is O(mN) (strided reads of the landmarks' columns), the downdate O(mN²/2) flops in a
//! single blocked pass; compute-bound at m = 10 but far from m memory passes.

use super::downdate;
use super::update::cauchy_r_scale;
use super::{Ekf, Mode, Observation, UNKNOWN_ID, UpdateOutcome, innovation};
use crate::angle::wrap_angle;
use crate::state::POSE_DIM;
use nalgebra::{Matrix2, Matrix2x3, Vector2};

/// One linearised observation of a batch.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    /// Index of the observation in the scan.
    obs: usize,
    jac_pose: Matrix2x3<f64>,
    /// Landmark block and its state index (SLAM modes).
    jac_landmark: Option<(usize, Matrix2<f64>)>,
    nu: Vector2<f64>,
    r: Matrix2<f64>,
    nis: f64,
}

impl Row {
    /// `H_row · column` (the two measurement rows applied to a state-length column).
    fn apply(&self, column: &[f64]) -> Vector2<f64> {
        let h = &self.jac_pose;
        let mut out = h * nalgebra::Vector3::new(column[0], column[1], column[2]);
        if let Some((k, hl)) = self.jac_landmark {
            out += hl * Vector2::new(column[k], column[k + 1]);
        }
        out
    }
}

/// In-place Cholesky of the column-major `d × d` matrix `s` (lower factor; the upper part is
/// left as it was). False if `s` is not positive definite.
fn cholesky_in_place(s: &mut [f64], d: usize) -> bool {
    for j in 0..d {
        let mut diag = s[j * d + j];
        for k in 0..j {
            diag -= s[k * d + j] * s[k * d + j];
        }
        if !(diag > 0.0 && diag.is_finite()) {
            return false;
        }
        let l_jj = diag.sqrt();
        s[j * d + j] = l_jj;
        for i in (j + 1)..d {
            let mut v = s[j * d + i];
            for k in 0..j {
                v -= s[k * d + i] * s[k * d + j];
            }
            s[j * d + i] = v / l_jj;
        }
    }
    true
}

impl Ekf {
    /// Fuses a scan with known association in one pass over P (see the module docs for how this
    /// differs from sequential updates). Observations of landmarks not yet in the state are
    /// initialised afterwards. Returns one outcome per observation, in scan order, and counts
    /// them like [`Ekf::update`].
    pub fn update_batch(&mut self, observations: &[Observation]) -> Vec<UpdateOutcome> {
        self.settle();
        let mut outcomes = vec![UpdateOutcome::Degenerate; observations.len()];
        let mut deferred = Vec::new();
        let mut rows = std::mem::take(&mut self.scratch.rows);
        rows.clear();
        let pose = self.state.pose();
        let sensor = self.config.sensor;
        for (i, o) in observations.iter().enumerate() {
            let r = self.measurement_cov(o.z.range_m);
            let z = o.z.as_vector();
            if !(z.iter().all(|v| v.is_finite()) && z[0] > 0.0) {
                continue;
            }
            if o.landmark_id == UNKNOWN_ID {
                outcomes[i] = UpdateOutcome::UnknownLandmark;
                continue;
            }
            let (position, landmark_index, r_eff) = match self.mode {
                Mode::Localization => match self.fixed_map.get(o.landmark_id) {
                    None => {
                        outcomes[i] = UpdateOutcome::UnknownLandmark;
                        continue;
                    }
                    Some(landmark) => (landmark.position_m, None, Some(landmark.cov_m2)),
                },
                Mode::Slam | Mode::PriorSlam => match self.state.landmark_index(o.landmark_id) {
                    None => {
                        deferred.push(i);
                        continue;
                    }
                    Some(index) => (
                        self.state.mean.fixed_rows::<2>(index).into_owned(),
                        Some(index),
                        None,
                    ),
                },
            };
            let Some(pred) = sensor.predict(&pose, &position) else {
                continue;
            };
            // Slam modes (`landmark_index` set) linearise as configured.
            let jacobians = match landmark_index {
                Some(_) => self.first_estimates.observation_jacobians(
                    self.config.linearisation,
                    &sensor,
                    o.landmark_id,
                    &pose,
                    &position,
                    &pred,
                ),
                None => Some((pred.jac_pose, pred.jac_landmark)),
            };
            let Some((jac_pose, hl)) = jacobians else {
                continue;
            };
            rows.push(Row {
                obs: i,
                jac_pose,
                jac_landmark: landmark_index.map(|k| (k, hl)),
                nu: innovation(&z, &pred.z),
                r: r_eff.map_or(r, |c| r + hl * c * hl.transpose()),
                nis: f64::NAN,
            });
        }

        if rows.len() == 1 {
            // One observation: exactly the sequential update.
            let row = rows[0];
            outcomes[row.obs] =
                self.kalman_update(Some(row.jac_pose), row.jac_landmark, row.nu, row.r, true);
        } else if !rows.is_empty() && !self.fold(&mut rows, &mut outcomes) {
            // S not positive definite (numerically): fall back to one update at a time.
            for row in &rows {
                outcomes[row.obs] = self.update_uncounted(&observations[row.obs]);
            }
        }
        self.scratch.rows = rows;
        for (i, outcome) in outcomes.iter().enumerate() {
            if !deferred.contains(&i) {
                self.count_outcome(*outcome);
            }
        }
        for i in deferred {
            outcomes[i] = self.update(&observations[i]);
        }
        outcomes
    }

    /// The stacked update of `rows` (at least two). Gated rows get their outcome; false (and P
    /// untouched) if the joint S is not positive definite.
    fn fold(&mut self, rows: &mut Vec<Row>, outcomes: &mut [UpdateOutcome]) -> bool {
        let n = self.state.dim();
        let p = &self.state.cov;
        let w = &mut self.scratch.w;
        w.clear();
        w.resize(2 * rows.len() * n, 0.0);
        for (k, row) in rows.iter().enumerate() {
            let (w0, w1) = w[2 * k * n..(2 * k + 2) * n].split_at_mut(n);
            for c in 0..POSE_DIM {
                let h = &row.jac_pose;
                p.add_scaled_column(c, h[(0, c)], h[(1, c)], w0, w1);
            }
            if let Some((index, h)) = row.jac_landmark {
                p.add_scaled_column_pair(index, &h, w0, w1);
            }
        }

        // Gate each observation on its own block of S; keep the survivors' columns of W.
        let mut kept = 0;
        for k in 0..rows.len() {
            let row = rows[k];
            let col = |c: usize| &w[c * n..(c + 1) * n];
            let s_kk =
                Matrix2::from_columns(&[row.apply(col(2 * k)), row.apply(col(2 * k + 1))]) + row.r;
            let s_kk = (s_kk + s_kk.transpose()) * 0.5;
            let nis = match s_kk.try_inverse() {
                Some(inv) if s_kk.determinant() > 0.0 => row.nu.dot(&(inv * row.nu)),
                _ => {
                    outcomes[row.obs] = UpdateOutcome::Degenerate;
                    continue;
                }
            };
            if nis.is_nan() || nis > self.gate_nis {
                outcomes[row.obs] = UpdateOutcome::Rejected { nis };
                continue;
            }
            let r = row.r * cauchy_r_scale(nis, self.config.cauchy_half_weight_nis);
            rows[kept] = Row { nis, r, ..row };
            if kept != k {
                w.copy_within(2 * k * n..(2 * k + 2) * n, 2 * kept * n);
            }
            kept += 1;
        }
        rows.truncate(kept);
        let m = rows.len();
        if m == 0 {
            return true;
        }
        let d = 2 * m;

        // S = H W + R (d × d, column-major), symmetrised, then factored in place.
        let s = &mut self.scratch.s;
        s.clear();
        s.resize(d * d, 0.0);
        for b in 0..d {
            let column = &w[b * n..(b + 1) * n];
            for (a, row) in rows.iter().enumerate() {
                let v = row.apply(column);
                s[b * d + 2 * a] = v[0];
                s[b * d + 2 * a + 1] = v[1];
            }
        }
        for (a, row) in rows.iter().enumerate() {
            for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                s[(2 * a + j) * d + 2 * a + i] += row.r[(i, j)];
            }
        }
        for j in 0..d {
            for i in (j + 1)..d {
                let v = 0.5 * (s[j * d + i] + s[i * d + j]);
                s[j * d + i] = v;
                s[i * d + j] = v;
            }
        }
        if !cholesky_in_place(s, d) {
            return false;
        }

        // U = W L⁻ᵀ in place (column a of U from column a of W and the earlier columns of U),
        // and t = L⁻¹ ν.
        for a in 0..d {
            let (done, rest) = w.split_at_mut(a * n);
            let column = &mut rest[..n];
            for b in 0..a {
                let l_ab = s[b * d + a];
                for (x, &u) in column.iter_mut().zip(&done[b * n..(b + 1) * n]) {
                    *x -= l_ab * u;
                }
            }
            let inv = 1.0 / s[a * d + a];
            column.iter_mut().for_each(|x| *x *= inv);
        }
        let t = &mut self.scratch.t;
        t.clear();
        for row in rows.iter() {
            t.extend_from_slice(row.nu.as_slice());
        }
        for a in 0..d {
            let mut v = t[a];
            for b in 0..a {
                v -= s[b * d + a] * t[b];
            }
            t[a] = v / s[a * d + a];
        }

        // x += U t.
        let mean = self.state.mean.as_mut_slice();
        for (a, &ta) in t.iter().enumerate() {
            for (x, &u) in mean.iter_mut().zip(&w[a * n..(a + 1) * n]) {
                *x += u * ta;
            }
        }
        mean[2] = wrap_angle(mean[2]);

        // P −= U Uᵀ, one pass over the triangle.
        let cov = &mut self.state.cov;
        if d <= 4 {
            for pair in w[..d * n].chunks_exact(2 * n) {
                let (a, b) = pair.split_at(n);
                downdate::rank2(cov, a, b, a, b);
            }
        } else {
            downdate::symmetric_rank_k(cov, w, d);
        }
        for row in rows.iter() {
            outcomes[row.obs] = UpdateOutcome::Used { nis: row.nis };
        }
        true
    }
}
