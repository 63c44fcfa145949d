//! Duplicate landmarks merged.
//!
//! A landmark started while the pose was off (a loop closing late, a gate missed after a fast
//! turn) duplicates one already mapped. Once the filter has recovered, the two estimates sit in
//! the same place with correlated errors: their difference `Δ = l_a − l_b` has covariance
//! `S = P_aa + P_bb − P_ab − P_ba`, and `Δᵀ S⁻¹ Δ` is χ²(2) if they are one landmark. Two
//! landmarks ever matched in the same scan are two (the association is one-to-one), so they are
//! never merged, however close.
//!
//! The merge conditions the whole state on `l_a − l_b = 0` (a perfect linear measurement,
//! `H = [… I … −I …]`, `R = 0`): `x ← x − W S⁻¹ Δ`, `P ← P − W S⁻¹ Wᵀ` with `W = P Hᵀ`. Both
//! landmarks then hold the same estimate exactly, and removing `b` marginalises a copy: the
//! evidence both collected stays in `a`, the pose and every other landmark.

use super::{AssociationConfig, FIRST_CREATED_ID, Fate};
use crate::filter::{Ekf, Observation};
use nalgebra::{Matrix2, Vector2};

/// A pair found to be one landmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MergeTest {
    /// `Δᵀ S⁻¹ Δ`.
    pub nis: f64,
    /// `Δ = l_keep − l_gone`, metres.
    pub offset_m: Vector2<f64>,
}

impl Ekf {
    /// The joint compatibility of landmarks `a` and `b` as one landmark (`None` if either is
    /// not in the state or `S` is singular).
    pub fn merge_test(&self, a: u32, b: u32) -> Option<MergeTest> {
        let (i, j) = (self.state.landmark_index(a)?, self.state.landmark_index(b)?);
        let mean = &self.state.mean;
        let offset_m = Vector2::new(mean[i] - mean[j], mean[i + 1] - mean[j + 1]);
        let p = |r: usize, c: usize| self.cov_entry(r, c);
        let s = Matrix2::from_fn(|r, c| {
            p(i + r, i + c) + p(j + r, j + c) - p(i + r, j + c) - p(j + r, i + c)
        });
        let nis = offset_m.dot(&(s.try_inverse()? * offset_m));
        nis.is_finite().then_some(MergeTest { nis, offset_m })
    }

    /// Conditions the state on landmarks `keep` and `gone` being one, then removes `gone`
    /// (O(N²)). False, and nothing changed, if either is missing or they cannot be one (a
    /// singular `S`).
    pub fn merge_landmarks(&mut self, keep: u32, gone: u32) -> bool {
        if keep == gone {
            return false;
        }
        self.settle();
        let (Some(a), Some(b)) = (
            self.state.landmark_index(keep),
            self.state.landmark_index(gone),
        ) else {
            return false;
        };
        let n = self.state.dim();
        let cov = &self.state.cov;
        // W = P Hᵀ: column k is P[:, a + k] − P[:, b + k].
        let w: Vec<[f64; 2]> = (0..n)
            .map(|r| {
                [
                    cov.get(r, a) - cov.get(r, b),
                    cov.get(r, a + 1) - cov.get(r, b + 1),
                ]
            })
            .collect();
        let s = Matrix2::new(
            w[a][0] - w[b][0],
            w[a][1] - w[b][1],
            w[a + 1][0] - w[b + 1][0],
            w[a + 1][1] - w[b + 1][1],
        );
        let Some(s_inv) = s.try_inverse() else {
            return false;
        };
        let mean = &mut self.state.mean;
        let delta = Vector2::new(mean[a] - mean[b], mean[a + 1] - mean[b + 1]);
        let g = s_inv * delta;
        for (r, wr) in w.iter().enumerate() {
            mean[r] -= wr[0] * g[0] + wr[1] * g[1];
        }
        mean[2] = crate::angle::wrap_angle(mean[2]);
        // P −= W S⁻¹ Wᵀ, lower triangle.
        let cov = &mut self.state.cov;
        for c in 0..n {
            let v = s_inv * Vector2::new(w[c][0], w[c][1]);
            let column = cov.lower_column_mut(c);
            for (x, wr) in column.iter_mut().zip(&w[c..]) {
                *x -= wr[0] * v[0] + wr[1] * v[1];
            }
        }
        self.hand_over(gone, keep);
        self.state.remove_landmark(gone);
        self.counters.landmarks_merged += 1;
        true
    }

    /// Drops what the filter keeps about landmark `gone` beside the state; `heir` takes over
    /// its history (last match, which landmarks it was seen with).
    fn hand_over(&mut self, gone: u32, heir: u32) {
        self.first_estimates.landmarks.remove(&gone);
        self.misses_in_view.remove(&gone);
        self.reacquire_votes.remove(&gone);
        if let Some(last) = self.last_matched_scan.remove(&gone) {
            let kept = self.last_matched_scan.entry(heir).or_insert(last);
            *kept = (*kept).max(last);
        }
        for partner in self.seen_together.remove_landmark(gone) {
            if partner != heir {
                self.seen_together.insert(heir, partner);
            }
        }
    }

    /// After a scan's association, with merging on: the scan's matches are recorded as seen
    /// together, and the confirmed landmarks near its sightings that are one with another (see
    /// the module docs) are merged, the older keeping its id; a landmark compatible with more
    /// than one other is left alone (the evidence does not say which).
    pub(crate) fn merge_duplicates(
        &mut self,
        observations: &[Observation],
        fates: &[Fate],
        config: &AssociationConfig,
    ) {
        if config.merge_probability <= 0.0 {
            return;
        }
        let matched: Vec<u32> = fates
            .iter()
            .filter_map(|f| match f {
                Fate::Matched { landmark_id, .. } => Some(*landmark_id),
                _ => None,
            })
            .collect();
        self.seen_together.record_scan(&matched);
        let gate = crate::chi2::quantile(config.merge_probability, 2.0);
        let near = self.landmarks_near(observations, config.search_margin_m);
        let mut pairs = Vec::new();
        for (k, &a) in near.iter().enumerate() {
            for &b in &near[k + 1..] {
                let given = a < FIRST_CREATED_ID && b < FIRST_CREATED_ID;
                if given || self.seen_together.contains(a, b) {
                    continue;
                }
                if self.merge_test(a, b).is_some_and(|t| t.nis < gate) {
                    pairs.push((a.min(b), a.max(b)));
                }
            }
        }
        let partners = |id: u32| pairs.iter().filter(|p| p.0 == id || p.1 == id).count();
        let unique: Vec<(u32, u32)> = pairs
            .iter()
            .copied()
            .filter(|&(a, b)| partners(a) == 1 && partners(b) == 1)
            .collect();
        for (keep, gone) in unique {
            self.merge_landmarks(keep, gone);
        }
    }

    /// Confirmed landmarks within three standard deviations (landmark and robot position) plus
    /// `margin_m` of where a sighting of the scan puts its landmark.
    fn landmarks_near(&self, observations: &[Observation], margin_m: f64) -> Vec<u32> {
        let pose = self.state.pose();
        let pose_cov = self.state.pose_cov();
        let points: Vec<Vector2<f64>> = observations
            .iter()
            .map(|o| self.config.sensor.initialise(&pose, &o.z).position)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect();
        let ids: Vec<u32> = self.state.landmark_ids().to_vec();
        ids.into_iter()
            .filter(|&id| !self.provisional.is_tentative(id))
            .filter(|&id| {
                self.landmark_now(id).is_some_and(|(position, cov)| {
                    let var = cov.trace() + pose_cov[(0, 0)] + pose_cov[(1, 1)];
                    let reach = 3.0 * var.max(0.0).sqrt() + margin_m;
                    points.iter().any(|q| (q - position).norm() <= reach)
                })
            })
            .collect()
    }
}
