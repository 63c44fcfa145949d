//! Observation updates and landmark initialisation.
//!
//! H has at most two non-zero blocks (robot 2×3, one landmark 2×2), so `W = P Hᵀ` costs O(N),
//! and the covariance update `P ← P − W S⁻¹ Wᵀ` is a symmetric rank-2 downdate costing O(N²):
//! one pass over the stored lower triangle, each element read and written once (P is symmetric
//! by construction). With the optimal gain this equals the Joseph form
//! `(I − KH) P (I − KH)ᵀ + K R Kᵀ` in exact arithmetic. Under `nn` association the downdates
//! of a scan are held back and applied in one pass at its end (see [`super::pending`]).

use super::first_estimates::NullSpacePoint;
use super::iterated::Target;
use super::{Ekf, Mode, Observation, ScanUpdate};
use crate::angle::wrap_angle;
use crate::association::{AssociationMethod, Fate};
use crate::state::POSE_DIM;
use nalgebra::{Matrix2, Matrix2x3, Vector2};

/// What happened to one observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// Fused; `nis` is the normalised innovation squared.
    Used { nis: f64 },
    /// A new landmark entered the state at this index.
    Initialised { index: usize },
    /// Outside the χ² gate; not fused.
    Rejected { nis: f64 },
    /// Localization: the id is not in the map.
    UnknownLandmark,
    /// Non-finite values, zero range, or a singular innovation covariance.
    Degenerate,
}

/// S⁻¹ and the NIS of innovation `nu` with covariance `s` (its off-diagonal averaged), or why
/// the update stops: a singular S, or a NIS beyond `gate_nis` (`None`: not gated).
pub(crate) fn gate(
    s: &Matrix2<f64>,
    nu: &Vector2<f64>,
    gate_nis: Option<f64>,
) -> Result<(Matrix2<f64>, f64), UpdateOutcome> {
    let s01 = 0.5 * (s[(0, 1)] + s[(1, 0)]);
    let det = s[(0, 0)] * s[(1, 1)] - s01 * s01;
    if !(det > 0.0 && det.is_finite()) {
        return Err(UpdateOutcome::Degenerate);
    }
    let s_inv = Matrix2::new(s[(1, 1)] / det, -s01 / det, -s01 / det, s[(0, 0)] / det);
    let nis = nu.dot(&(s_inv * nu));
    if gate_nis.is_some_and(|g| nis.is_nan() || nis > g) {
        return Err(UpdateOutcome::Rejected { nis });
    }
    Ok((s_inv, nis))
}

/// How much the Cauchy loss scales R for an observation of NIS `nis`: its weight is
/// 1 / (1 + nis / `half_weight_nis`), so R / weight is fused (0: no loss, 1).
///
/// The weight is taken at the prior linearisation's NIS (one reweighting step of IRLS): gross
/// outliers still fall outside the gate, and what lies between the typical and the gate — the
/// bursts of a few degrees while a robot spins — pulls the estimate less than a Gaussian would.
pub(crate) fn cauchy_r_scale(nis: f64, half_weight_nis: f64) -> f64 {
    if half_weight_nis > 0.0 {
        1.0 + nis / half_weight_nis
    } else {
        1.0
    }
}

/// [`gate`], then, with a Cauchy loss (`cauchy`: its half-weight NIS), S⁻¹ with R scaled by
/// [`cauchy_r_scale`] (`s` holds `r` once); the NIS reported is the unweighted one.
pub(crate) fn robust_gate(
    s: &Matrix2<f64>,
    r: &Matrix2<f64>,
    nu: &Vector2<f64>,
    gate_nis: Option<f64>,
    cauchy: Option<f64>,
) -> Result<(Matrix2<f64>, f64), UpdateOutcome> {
    let (s_inv, nis) = gate(s, nu, gate_nis)?;
    match cauchy {
        Some(c) if c > 0.0 => {
            let weighted = s + r * (cauchy_r_scale(nis, c) - 1.0);
            Ok((gate(&weighted, nu, None)?.0, nis))
        }
        _ => Ok((s_inv, nis)),
    }
}

/// The innovation with its bearing wrapped to (−π, π].
pub(crate) fn innovation(measured: &Vector2<f64>, predicted: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(
        measured[0] - predicted[0],
        wrap_angle(measured[1] - predicted[1]),
    )
}

impl Ekf {
    /// Processes one observation with known association.
    pub fn update(&mut self, observation: &Observation) -> UpdateOutcome {
        let outcome = self.update_uncounted(observation);
        self.count_outcome(outcome);
        outcome
    }

    pub(crate) fn count_outcome(&mut self, outcome: UpdateOutcome) {
        match outcome {
            UpdateOutcome::Used { nis } => {
                self.counters.observations_used += 1;
                self.counters.nis_sum += nis;
            }
            UpdateOutcome::Rejected { .. } => self.counters.observations_rejected += 1,
            UpdateOutcome::Degenerate => self.counters.observations_degenerate += 1,
            UpdateOutcome::Initialised { .. } => self.counters.landmarks_initialised += 1,
            UpdateOutcome::UnknownLandmark => self.counters.observations_unknown += 1,
        }
    }

    /// [`Ekf::update`] with `iterations` of the iterated update (1: the plain EKF) in place of
    /// the configured number.
    pub(crate) fn update_iterated(
        &mut self,
        observation: &Observation,
        iterations: u32,
    ) -> UpdateOutcome {
        let outcome = self.update_uncounted_with(observation, iterations);
        self.count_outcome(outcome);
        outcome
    }

    /// [`Ekf::update`] without touching the counters.
    pub(crate) fn update_uncounted(&mut self, observation: &Observation) -> UpdateOutcome {
        self.update_uncounted_with(observation, self.config.update_iterations)
    }

    fn update_uncounted_with(
        &mut self,
        observation: &Observation,
        iterations: u32,
    ) -> UpdateOutcome {
        let z = observation.z.as_vector();
        if !(z.iter().all(|v| v.is_finite()) && z[0] > 0.0) {
            return UpdateOutcome::Degenerate;
        }
        let pose = self.state.pose();
        let r = self.measurement_cov(observation.z.range_m);
        let id = observation.landmark_id;
        match self.mode {
            Mode::Localization => match self.fixed_map.get(id).copied() {
                None => UpdateOutcome::UnknownLandmark,
                Some(landmark) if iterations > 1 => self.iterated_update(
                    &z,
                    Target::Fixed(landmark.position_m, landmark.cov_m2),
                    &r,
                    iterations,
                    None,
                ),
                Some(landmark) => match self.config.sensor.predict(&pose, &landmark.position_m) {
                    Some(pred) => {
                        let hl = pred.jac_landmark;
                        let r_eff = r + hl * landmark.cov_m2 * hl.transpose();
                        self.kalman_update(
                            Some(pred.jac_pose),
                            None,
                            innovation(&z, &pred.z),
                            r_eff,
                            true,
                        )
                    }
                    None => UpdateOutcome::Degenerate,
                },
            },
            Mode::Slam | Mode::PriorSlam => match self.state.landmark_index(id) {
                Some(index) if iterations > 1 => {
                    let landmark = self.state.mean.fixed_rows::<2>(index).into_owned();
                    let null_space = self.first_estimates.null_space_point(
                        self.config.linearisation,
                        id,
                        &pose,
                        &landmark,
                    );
                    self.iterated_update(&z, Target::State(index), &r, iterations, null_space)
                }
                Some(index) => {
                    let landmark = self.state.mean.fixed_rows::<2>(index).into_owned();
                    let Some(pred) = self.config.sensor.predict(&pose, &landmark) else {
                        return UpdateOutcome::Degenerate;
                    };
                    let Some((jac_pose, jac_landmark)) =
                        self.first_estimates.observation_jacobians(
                            self.config.linearisation,
                            &self.config.sensor,
                            id,
                            &pose,
                            &landmark,
                            &pred,
                        )
                    else {
                        return UpdateOutcome::Degenerate;
                    };
                    self.kalman_update(
                        Some(jac_pose),
                        Some((index, jac_landmark)),
                        innovation(&z, &pred.z),
                        r,
                        true,
                    )
                }
                None => self.initialise_landmark(observation),
            },
        }
    }

    /// The iterated update of one observation (see [`super::iterated`]), gated on the prior
    /// linearisation's NIS, which is also what it reports.
    fn iterated_update(
        &mut self,
        z: &Vector2<f64>,
        target: Target,
        r: &Matrix2<f64>,
        iterations: u32,
        null_space: Option<NullSpacePoint>,
    ) -> UpdateOutcome {
        if let (Target::State(k), true) = (target, self.compressed.is_on()) {
            // Into A first, so the iterations read the rows the update will use.
            self.compressed.active_slot(&self.state.cov, k);
        }
        let Some(lin) = self.iterate_observation(z, target, r, iterations, null_space) else {
            return UpdateOutcome::Degenerate;
        };
        if lin.prior_nis.is_nan() || lin.prior_nis > self.gate_nis {
            return UpdateOutcome::Rejected { nis: lin.prior_nis };
        }
        let landmark = match target {
            Target::State(index) => Some((index, lin.jac_landmark)),
            Target::Fixed(..) => None,
        };
        match self.kalman_update(Some(lin.jac_pose), landmark, lin.nu, lin.r, false) {
            UpdateOutcome::Used { .. } => UpdateOutcome::Used { nis: lin.prior_nis },
            other => other,
        }
    }

    /// Associates and fuses a scan with the configured association (with `known`, one
    /// observation at a time or folded into one batch, see [`ScanUpdate`]); with provisional
    /// landmarks on, ends the scan for the tentative ones (removing those that failed).
    ///
    /// Under the track score an empty scan changes nothing: downstream of the sensor process
    /// an empty scan cannot be told from a clock tick, so the estimator process never sees
    /// one, and `kalmap eval` must not count it as a chance either (their association figures
    /// are compared exactly).
    pub fn update_scan(&mut self, observations: &[Observation]) -> Vec<Fate> {
        let config = self.association;
        if observations.is_empty() && config.scores_tracks() {
            return Vec::new();
        }
        self.reacquire_votes_this_scan.clear();
        self.reacquire_held_this_scan.clear();
        // Batch updates and jcbb read P directly (they settle it); the others can run compressed.
        let batch =
            config.method == AssociationMethod::Known && self.scan_update == ScanUpdate::Batch;
        if !batch && config.method != AssociationMethod::Jcbb {
            self.begin_compressed_scan();
        }
        let fates: Vec<Fate> = match config.method {
            AssociationMethod::Known if self.scan_update == ScanUpdate::Batch => self
                .update_batch(observations)
                .into_iter()
                .zip(observations)
                .map(|(outcome, o)| crate::association::fate_of(outcome, o.landmark_id))
                .collect(),
            AssociationMethod::Known => observations
                .iter()
                .map(|o| {
                    if o.landmark_id == super::UNKNOWN_ID {
                        self.counters.observations_unknown += 1;
                        return Fate::Unmatched;
                    }
                    crate::association::fate_of(self.update(o), o.landmark_id)
                })
                .collect(),
            AssociationMethod::NearestNeighbor => self.associate_nn(observations, &config),
            AssociationMethod::Jcbb => self.associate_jcbb(observations, &config),
        };
        self.flush_downdates();
        self.scans_seen += 1;
        // Votes count only in consecutive scans.
        let voted = std::mem::take(&mut self.reacquire_votes_this_scan);
        let held = std::mem::take(&mut self.reacquire_held_this_scan);
        self.reacquire_votes
            .retain(|id, _| voted.contains(id) || held.contains(id));
        for id in voted {
            *self.reacquire_votes.entry(id).or_default() += 1;
        }
        for f in &fates {
            if let Some(id) = f.landmark_id() {
                self.last_matched_scan.insert(id, self.scans_seen);
            }
        }
        self.counters.observations_ambiguous += fates
            .iter()
            .filter(|f| matches!(f, Fate::Ambiguous))
            .count() as u64;
        if config.method != AssociationMethod::Known
            && config.provisional.enabled
            && self.mode != Mode::Localization
        {
            self.end_tentative_scan(&fates, &config);
            self.expire_unseen(&fates, &config);
            self.merge_duplicates(observations, &fates, &config);
        }
        fates
    }

    /// Undelayed initialisation from the inverse observation model, with the full
    /// cross-covariance: `P_ll = G_r P_rr G_rᵀ + G_z R G_zᵀ`, `P_l· = G_r P_r·`.
    ///
    /// With downdates held back they stay held: the new rows come from the robot's rows read
    /// through them, no held term covers the new rows, and the scan still makes one pass over P.
    fn initialise_landmark(&mut self, observation: &Observation) -> UpdateOutcome {
        if self.compressed.is_on() {
            return self.initialise_landmark_compressed(observation);
        }
        if !self.hold_downdates {
            self.flush_downdates();
        }
        let pose = self.state.pose();
        let init = self.config.sensor.initialise(&pose, &observation.z);
        if !init.position.iter().all(|v| v.is_finite()) {
            return UpdateOutcome::Degenerate;
        }
        let gr = init.jac_pose;
        let gz = init.jac_measurement;
        let p_rr = nalgebra::Matrix3::from_fn(|r, c| self.cov_entry(r, c));
        let cov_ll = gr * p_rr * gr.transpose()
            + gz * self.measurement_cov(observation.z.range_m) * gz.transpose();
        let robot = if self.pending.is_empty() {
            None
        } else {
            let robot = &mut self.scratch.robot_columns;
            self.pending.columns(&self.state.cov, 0, robot);
            Some(&*robot)
        };
        let index = self.state.push_landmark_with(
            observation.landmark_id,
            init.position,
            cov_ll,
            &gr,
            robot,
        );
        self.pending.grow(&self.state.cov);
        self.first_estimates
            .landmarks
            .insert(observation.landmark_id, init.position);
        UpdateOutcome::Initialised { index }
    }

    /// Fuses a direct observation of landmark position (a prior): H = [0 … I₂ … 0].
    pub(crate) fn fuse_position_prior(
        &mut self,
        index: usize,
        position: &Vector2<f64>,
        cov: &Matrix2<f64>,
    ) -> UpdateOutcome {
        let current = self.state.mean.fixed_rows::<2>(index).into_owned();
        self.kalman_update(
            None,
            Some((index, Matrix2::identity())),
            position - current,
            *cov,
            false,
        )
    }

    /// The sparse EKF update. `jac_pose` is H's robot block, `jac_landmark` its landmark block at
    /// the given state index. Does not touch the counters.
    ///
    /// Its O(N) loops are compiled for AVX-512 too, and that copy runs where the CPU has it:
    /// the same operations in the same order (Rust never fuses a multiply and an add), so the
    /// same bits, in 8 lanes instead of 2.
    pub(crate) fn kalman_update(
        &mut self,
        jac_pose: Option<Matrix2x3<f64>>,
        jac_landmark: Option<(usize, Matrix2<f64>)>,
        nu: Vector2<f64>,
        r: Matrix2<f64>,
        gated: bool,
    ) -> UpdateOutcome {
        if self.compressed.is_on() {
            return self.kalman_update_compressed(jac_pose, jac_landmark, nu, r, gated);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { self.kalman_update_avx512(jac_pose, jac_landmark, nu, r, gated) };
        }
        self.kalman_update_body(jac_pose, jac_landmark, nu, r, gated)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn kalman_update_avx512(
        &mut self,
        jac_pose: Option<Matrix2x3<f64>>,
        jac_landmark: Option<(usize, Matrix2<f64>)>,
        nu: Vector2<f64>,
        r: Matrix2<f64>,
        gated: bool,
    ) -> UpdateOutcome {
        self.kalman_update_body(jac_pose, jac_landmark, nu, r, gated)
    }

    #[inline(always)]
    fn kalman_update_body(
        &mut self,
        jac_pose: Option<Matrix2x3<f64>>,
        jac_landmark: Option<(usize, Matrix2<f64>)>,
        nu: Vector2<f64>,
        r: Matrix2<f64>,
        gated: bool,
    ) -> UpdateOutcome {
        let n = self.state.dim();
        let (w0, w1) = (&mut self.scratch.w0, &mut self.scratch.w1);
        for w in [&mut *w0, &mut *w1] {
            w.clear();
            w.resize(n, 0.0);
        }
        let p = &self.state.cov;

        // W = P Hᵀ, one column of P per non-zero column of H.
        if self.pending.is_empty() {
            if let Some(h) = jac_pose {
                for c in 0..POSE_DIM {
                    p.add_scaled_column(c, h[(0, c)], h[(1, c)], w0, w1);
                }
            }
            if let Some((k, h)) = jac_landmark {
                p.add_scaled_column_pair(k, &h, w0, w1);
            }
        } else {
            // The same products of the columns as the held-back downdates leave them.
            if let Some(h) = jac_pose {
                let robot = &mut self.scratch.robot_columns;
                self.pending.columns(p, 0, robot);
                for (c, column) in robot.iter().enumerate() {
                    let (h0, h1) = (h[(0, c)], h[(1, c)]);
                    for ((&p, a), b) in column.iter().zip(w0.iter_mut()).zip(w1.iter_mut()) {
                        *a += p * h0;
                        *b += p * h1;
                    }
                }
            }
            if let Some((k, h)) = jac_landmark {
                let pair = &mut self.scratch.landmark_columns;
                self.pending.columns(p, k, pair);
                let (h00, h01, h10, h11) = (h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
                let [col0, col1] = &*pair;
                let rows = col0
                    .iter()
                    .zip(col1.iter())
                    .zip(w0.iter_mut())
                    .zip(w1.iter_mut());
                for (((&p0, &p1), a), b) in rows {
                    *a += p0 * h00 + p1 * h01;
                    *b += p0 * h10 + p1 * h11;
                }
            }
        }

        // S = H W + R.
        let w = [&w0[..], &w1[..]];
        let mut s = r;
        for a in 0..2 {
            for b in 0..2 {
                let mut acc = 0.0;
                if let Some(h) = jac_pose {
                    for c in 0..POSE_DIM {
                        acc += h[(a, c)] * w[b][c];
                    }
                }
                if let Some((k, h)) = jac_landmark {
                    for c in 0..2 {
                        acc += h[(a, c)] * w[b][k + c];
                    }
                }
                s[(a, b)] += acc;
            }
        }
        let robust = gated.then_some(self.config.cauchy_half_weight_nis);
        let (s_inv, nis) = match robust_gate(&s, &r, &nu, gated.then_some(self.gate_nis), robust) {
            Ok(gated) => gated,
            Err(outcome) => return outcome,
        };

        // K = W S⁻¹; x += K ν. V = W S⁻¹ (the gain, reused for the downdate).
        let (i00, i01, i11) = (s_inv[(0, 0)], s_inv[(0, 1)], s_inv[(1, 1)]);
        let (v0, v1) = (&mut self.scratch.v0, &mut self.scratch.v1);
        for v in [&mut *v0, &mut *v1] {
            v.clear();
            v.resize(n, 0.0);
        }
        let mean = self.state.mean.as_mut_slice();
        let rows = mean.iter_mut().zip(w0.iter()).zip(w1.iter());
        for (((x, &a), &b), (k0, k1)) in rows.zip(v0.iter_mut().zip(v1.iter_mut())) {
            *k0 = a * i00 + b * i01;
            *k1 = a * i01 + b * i11;
            *x += *k0 * nu[0] + *k1 * nu[1];
        }
        mean[2] = wrap_angle(mean[2]);

        // P −= W Kᵀ over the lower triangle, one pass (or held back with the scan's others).
        if self.hold_downdates {
            self.pending.push(&self.state.cov, w0, w1, v0, v1);
        } else {
            debug_assert!(self.pending.is_empty(), "held-back downdates not applied");
            super::downdate::rank2(&mut self.state.cov, w0, w1, v0, v1);
        }
        UpdateOutcome::Used { nis }
    }
}
