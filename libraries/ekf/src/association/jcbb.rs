//! Joint compatibility branch and bound (Neira & Tardós 2001).
//!
//! Finds the hypothesis pairing the most observations of a scan with distinct landmarks such
//! that all pairings are jointly compatible (the stacked innovation passes a χ²(2k) test with
//! its full joint covariance); ties go to the smaller joint NIS. Each observation only tries
//! landmarks it is individually compatible with, and the search stops after
//! `jcbb_max_nodes` nodes, keeping the best hypothesis found so far.

use super::{AssociationConfig, Candidate, Fate};
use crate::chi2;
use crate::filter::{Ekf, Observation};
use nalgebra::{DMatrix, DVector, Matrix2};

struct Search<'a> {
    ekf: &'a Ekf,
    compatible: Vec<Vec<Candidate>>,
    joint_gates: Vec<f64>,
    current: Vec<Option<usize>>,
    best: Vec<Option<usize>>,
    best_pairs: usize,
    best_nis: f64,
    nodes: usize,
    max_nodes: usize,
}

impl Search<'_> {
    /// `H_a P H_bᵀ` for two different pairings.
    fn cross(&self, a: &Candidate, b: &Candidate) -> Matrix2<f64> {
        let p = &self.ekf.state.cov;
        let p_rr = p.block::<3, 3>(0, 0);
        let mut s = a.jac_pose * p_rr * b.jac_pose.transpose();
        if let Some(ib) = b.index {
            s += a.jac_pose * p.block::<3, 2>(0, ib) * b.jac_landmark.transpose();
        }
        if let Some(ia) = a.index {
            s += a.jac_landmark * p.block::<2, 3>(ia, 0) * b.jac_pose.transpose();
            if let Some(ib) = b.index {
                s += a.jac_landmark * p.block::<2, 2>(ia, ib) * b.jac_landmark.transpose();
            }
        }
        s
    }

    fn pairs(&self) -> Vec<&Candidate> {
        self.current
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.map(|k| &self.compatible[i][k]))
            .collect()
    }

    /// Joint NIS of the current hypothesis, `None` if its covariance is not positive definite.
    fn joint_nis(&self) -> Option<f64> {
        self.joint_statistics().map(|(nis, _)| nis)
    }

    /// Joint NIS and ln det S of the current hypothesis.
    fn joint_statistics(&self) -> Option<(f64, f64)> {
        let pairs = self.pairs();
        let k = pairs.len();
        if k == 0 {
            return Some((0.0, 0.0));
        }
        let mut s = DMatrix::zeros(2 * k, 2 * k);
        let mut nu = DVector::zeros(2 * k);
        for (a, ca) in pairs.iter().enumerate() {
            nu.fixed_rows_mut::<2>(2 * a).copy_from(&ca.nu);
            s.fixed_view_mut::<2, 2>(2 * a, 2 * a).copy_from(&ca.s);
            for (b, cb) in pairs.iter().enumerate().skip(a + 1) {
                let block = self.cross(ca, cb);
                s.fixed_view_mut::<2, 2>(2 * a, 2 * b).copy_from(&block);
                s.fixed_view_mut::<2, 2>(2 * b, 2 * a)
                    .copy_from(&block.transpose());
            }
        }
        let chol = s.cholesky()?;
        let log_det = 2.0
            * chol
                .l_dirty()
                .diagonal()
                .iter()
                .map(|d| d.ln())
                .sum::<f64>();
        Some((nu.dot(&chol.solve(&nu)), log_det))
    }

    fn taken(&self, landmark_id: u32) -> bool {
        self.pairs().iter().any(|c| c.landmark_id == landmark_id)
    }

    fn recurse(&mut self, i: usize, pairs: usize) {
        self.nodes += 1;
        if self.nodes > self.max_nodes {
            return;
        }
        let m = self.compatible.len();
        if i == m {
            if pairs > 0 && pairs >= self.best_pairs {
                let nis = self.joint_nis().unwrap_or(f64::INFINITY);
                if pairs > self.best_pairs || nis < self.best_nis {
                    self.best = self.current.clone();
                    self.best_pairs = pairs;
                    self.best_nis = nis;
                }
            }
            return;
        }
        for k in 0..self.compatible[i].len() {
            if self.taken(self.compatible[i][k].landmark_id) {
                continue;
            }
            self.current[i] = Some(k);
            let jointly = self
                .joint_nis()
                .is_some_and(|nis| nis < self.joint_gates[pairs + 1]);
            if jointly {
                self.recurse(i + 1, pairs + 1);
            }
            self.current[i] = None;
        }
        // Leave observation i unpaired, if that can still tie or beat the best.
        if pairs + (m - i - 1) >= self.best_pairs {
            self.recurse(i + 1, pairs);
        }
    }
}

impl Ekf {
    pub(crate) fn associate_jcbb(
        &mut self,
        observations: &[Observation],
        config: &AssociationConfig,
    ) -> Vec<Fate> {
        // The search reads P directly.
        self.settle();
        let (match_gate, new_gate) = (config.match_gate(), config.new_landmark_gate());
        let all: Vec<Vec<Candidate>> = observations
            .iter()
            .map(|o| self.association_candidates(&o.z, &[]))
            .collect();
        let compatible: Vec<Vec<Candidate>> = all
            .iter()
            .map(|cands| {
                let mut c: Vec<Candidate> = cands
                    .iter()
                    .copied()
                    .filter(|c| config.in_gate(c, match_gate))
                    .collect();
                c.sort_by(|a, b| a.nis.total_cmp(&b.nis));
                c
            })
            .collect();
        let compatible = self.withhold_ambiguous_reacquisitions(compatible, config);
        let m = observations.len();
        let joint_gates = (0..=m)
            .map(|k| {
                if k == 0 {
                    0.0
                } else {
                    chi2::quantile(config.joint_probability, 2.0 * k as f64)
                }
            })
            .collect();
        let mut search = Search {
            ekf: self,
            compatible,
            joint_gates,
            current: vec![None; m],
            best: vec![None; m],
            best_pairs: 0,
            best_nis: f64::INFINITY,
            nodes: 0,
            max_nodes: config.jcbb_max_nodes,
        };
        search.recurse(0, 0);
        // With a clutter density, every pairing must earn its place: adding it to the rest of
        // the hypothesis must make the whole `min_likelihood_ratio` times likelier than calling
        // that observation clutter. A false detection riding along with good pairings (a loop
        // "closed" by one stray point) fails this; two landmarks that agree pass.
        let mut votes = Vec::new();
        if config.clutter_density > 0.0 {
            search.current = search.best.clone();

            let ratio = |search: &Search| {
                let k = search.current.iter().flatten().count();
                search
                    .joint_statistics()
                    .map_or(f64::NEG_INFINITY, |(nis, log_det)| {
                        config.log_likelihood_ratio(k, log_det, nis)
                    })
            };
            loop {
                let full = ratio(&search);
                // The pairing with the least margin over the threshold goes first; a
                // re-acquisition always (it is matched only once votes have accumulated).
                let mut weakest: Option<(usize, f64, f64)> = None;
                for i in 0..m {
                    let Some(k) = search.current[i] else { continue };
                    search.current[i] = None;
                    let gain = full - ratio(&search);
                    search.current[i] = Some(k);
                    let reacquire = search
                        .ekf
                        .is_reacquisition(search.compatible[i][k].landmark_id);
                    let margin = if reacquire {
                        f64::NEG_INFINITY
                    } else {
                        gain - config.ratio_threshold()
                    };
                    if weakest.is_none_or(|(_, g, _)| margin < g) {
                        weakest = Some((i, margin, gain));
                    }
                }
                match weakest {
                    Some((i, margin, gain)) if margin <= 0.0 => {
                        if let Some(k) = search.current[i] {
                            let id = search.compatible[i][k].landmark_id;
                            if search.ekf.is_reacquisition(id) && gain > config.ratio_threshold() {
                                votes.push(id);
                            }
                        }
                        search.current[i] = None
                    }
                    _ => break,
                }
            }
            search.best = search.current.clone();
        }
        let mut assignment: Vec<Option<Candidate>> = search
            .best
            .iter()
            .enumerate()
            .map(|(i, c)| c.map(|k| search.compatible[i][k]))
            .collect();
        // A pairing whose free rivals are together nearly as likely is no decision: dropped
        // (the joint test cannot tell them apart when the scan holds one or two sightings).
        let taken: Vec<u32> = assignment.iter().flatten().map(|c| c.landmark_id).collect();
        let contested: Vec<bool> = assignment
            .iter()
            .enumerate()
            .map(|(i, pairing)| {
                pairing.is_some_and(|best| {
                    let free = all[i].iter().filter(|c| !taken.contains(&c.landmark_id));
                    config.contested(&best, free)
                })
            })
            .collect();
        for (pairing, contested) in assignment.iter_mut().zip(&contested) {
            if *contested {
                *pairing = None;
            }
        }
        self.reacquire_votes_this_scan.extend(votes);

        let mut fates = vec![Fate::Ambiguous; m];
        for (i, o) in observations.iter().enumerate() {
            if let Some(c) = assignment[i] {
                let (id, nis) = (c.landmark_id, c.nis);
                fates[i] = if self.provisional.is_tentative(id) {
                    if config.scores_tracks() {
                        self.provisional.record_hit(id, config.hit_llr(&c));
                    }
                    Fate::Confirming {
                        landmark_id: id,
                        nis,
                    }
                } else {
                    self.fuse_associated(id, o)
                };
            }
        }
        // Unpaired observations far from every landmark start new ones (after the updates, so
        // they are placed from the corrected pose).
        let mut starts: Vec<usize> = (0..m)
            .filter(|&i| assignment[i].is_none() && all[i].iter().all(|c| c.nis > new_gate))
            .collect();
        if config.clutter_density > 0.0 {
            starts = self.without_confusable_starts(observations, starts, new_gate);
        }
        for i in starts {
            fates[i] = self.start_landmark(&observations[i]);
        }
        fates
    }
}

impl Ekf {
    /// With a clutter density: a long-unseen landmark that more than one observation of the
    /// scan fits is left out of this scan. Re-acquiring a landmark closes a loop, when the
    /// robot's uncertainty makes the gates wide and clutter falls into them often; matching
    /// the wrong one of two candidates then pulls the whole map off. Clutter is drawn afresh
    /// every scan, so a later scan usually offers the landmark's own detection alone.
    fn withhold_ambiguous_reacquisitions(
        &mut self,
        mut compatible: Vec<Vec<Candidate>>,
        config: &AssociationConfig,
    ) -> Vec<Vec<Candidate>> {
        if config.clutter_density <= 0.0 {
            return compatible;
        }
        let mut fits: std::collections::BTreeMap<u32, usize> = Default::default();
        for c in compatible.iter().flatten() {
            if self.is_long_unseen(c.landmark_id) {
                *fits.entry(c.landmark_id).or_default() += 1;
            }
        }
        let held: Vec<u32> = fits
            .into_iter()
            .filter_map(|(id, n)| (n > 1).then_some(id))
            .collect();
        if !held.is_empty() {
            for list in &mut compatible {
                list.retain(|c| !held.contains(&c.landmark_id));
            }
            self.reacquire_held_this_scan.extend(held);
        }
        compatible
    }

    /// Drops the new-landmark detections that another one of the same scan could be the same
    /// landmark as (Mahalanobis² of their map positions inside `gate`). A landmark gives one
    /// detection per scan, so of two such at least one is clutter, and starting both leaves
    /// the next scans to pick between them, now and then the wrong one; with neither started,
    /// the landmark's next detection starts it alone.
    fn without_confusable_starts(
        &self,
        observations: &[Observation],
        starts: Vec<usize>,
        gate: f64,
    ) -> Vec<usize> {
        let pose = self.state.pose();
        let placed: Vec<_> = starts
            .iter()
            .map(|&i| {
                let r = self.measurement_cov(observations[i].z.range_m);
                let init = self.config.sensor.initialise(&pose, &observations[i].z);
                let cov = init.jac_measurement * r * init.jac_measurement.transpose();
                (init.position, cov)
            })
            .collect();
        let confusable = |a: usize, b: usize| {
            let (pa, ca) = &placed[a];
            let (pb, cb) = &placed[b];
            let d = pa - pb;
            (ca + cb)
                .try_inverse()
                .is_some_and(|inv| d.dot(&(inv * d)) < gate)
        };
        (0..starts.len())
            .filter(|&a| !(0..starts.len()).any(|b| b != a && confusable(a, b)))
            .map(|a| starts[a])
            .collect()
    }
}
