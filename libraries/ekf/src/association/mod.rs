//! Data association: which landmark (if any) caused each observation of a scan.
//!
//! * `known`: the observation's id (simulator ids, MRCLAM barcodes).
//! * `nn`: maximum likelihood per observation — the candidate minimising NIS + ln det S inside
//!   the match gate; a new landmark only when every candidate is beyond the (wider) new-landmark
//!   gate; in between the observation is ambiguous and dropped.
//! * `jcbb`: joint compatibility branch and bound over the whole scan, with mutual exclusion,
//!   individual-compatibility pre-filtering and a node budget.
//!
//! Candidates are pre-filtered by a cheap distance test in the map frame, so the cost per
//! observation is linear in the map with a small constant, and the O(1) innovation
//! covariances are computed only for the few landmarks near the observation. Bearings are
//! wrapped in every comparison. New landmarks start tentative (see [`provisional`]).

mod candidates;
mod confirmation;
pub mod expiry;
mod jcbb;
mod merge;
mod nn;
pub mod provisional;
mod seen_together;
mod tally;

pub use candidates::Candidate;
pub use expiry::SensorView;
pub use merge::MergeTest;
pub use provisional::{ProvisionalConfig, TrackScore};
pub use seen_together::SeenTogether;
pub use tally::{AssociationReport, AssociationTally};

use crate::chi2;

/// Which association method the filter uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum AssociationMethod {
    Known,
    NearestNeighbor,
    Jcbb,
}

crate::names::named_values!(AssociationMethod, UnknownAssociation, "association", {
    Known => "known",
    NearestNeighbor => "nn",
    Jcbb => "jcbb",
});

/// A range σ that grows with range: σ_r(r) = `sigma_m` + `sigma_per_m`·r.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeNoise {
    pub sigma_m: f64,
    pub sigma_per_m: f64,
}

impl RangeNoise {
    pub fn sigma_at(&self, range_m: f64) -> f64 {
        self.sigma_m + self.sigma_per_m * range_m.abs()
    }
}

/// Gates, search region and budget of the association.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AssociationConfig {
    pub method: AssociationMethod,
    /// χ²(2) probability of the match gate (individual compatibility).
    pub match_probability: f64,
    /// χ²(2) probability beyond which an observation may start a new landmark.
    pub new_landmark_probability: f64,
    /// χ²(2k) probability of JCBB's joint compatibility test.
    pub joint_probability: f64,
    /// Slack added to the uncertainty-based search radius, metres.
    pub search_margin_m: f64,
    /// JCBB stops refining after this many search nodes (keeps a scan's cost bounded).
    pub jcbb_max_nodes: usize,
    /// Expected false detections per unit of measurement space (per metre of range and radian
    /// of bearing); 0 turns the test off. With it, a match (nn) or a scan's joint hypothesis
    /// (jcbb) must also be `min_likelihood_ratio` times likelier than clutter. When the robot is
    /// very uncertain (a loop about to close) a lone detection cannot pass, so a false one
    /// cannot close the loop wrongly; two landmarks seen together, jointly consistent, can.
    pub clutter_density: f64,
    /// Probability that a landmark in view is detected (used with `clutter_density`).
    pub detection_probability: f64,
    /// How much likelier than clutter a match must be (with `clutter_density`).
    pub min_likelihood_ratio: f64,
    /// A landmark not matched for `reacquire_after_scans` scans is re-acquired (a loop closing,
    /// where a false match does most harm) only once `reacquire_votes` consecutive scans have
    /// voted for it (a pairing likelier than clutter), never on one scan's evidence.
    pub reacquire_after_scans: u64,
    /// Consecutive scans a re-acquisition must be seen in before it is matched.
    pub reacquire_votes: u32,
    /// A match is made only when its landmark is at least this probable among the free
    /// landmarks the sighting could be of (their likelihoods `N(ν; 0, S)` normalised, equal
    /// priors): a far sighting with a wide heading uncertainty fits several landmarks metres
    /// apart nearly equally well, and a wrong pick drags the pose and the map toward the wrong
    /// one, after which every later sighting agrees with the mistake. Below it the sighting is
    /// dropped as ambiguous. 0 turns the rule off.
    #[serde(default = "default_min_match_posterior")]
    pub min_match_posterior: f64,
    /// Iterations of the iterated update a re-acquisition is fused with (with a clutter
    /// density; see `nn::fuse_associated`).
    #[serde(default = "default_reacquire_update_iterations")]
    pub reacquire_update_iterations: u32,
    pub provisional: ProvisionalConfig,
    /// The range noise the filter assumes while this association runs (`None`: the filter's
    /// own). A filter told which landmark it sees can inflate R to ride out outlier bursts;
    /// one that must tell landmarks apart needs the sensor's real spread, or a sighting fits
    /// every landmark within the inflated σ.
    #[serde(default)]
    pub range_noise: Option<RangeNoise>,
    /// The sensor's view: with it, confirmed landmarks missed `expire_after_misses` scans in a
    /// row while surely in view are removed (see [`expiry`]); `None` turns that off.
    #[serde(default)]
    pub view: Option<SensorView>,
    #[serde(default = "default_expire_after_misses")]
    pub expire_after_misses: u32,
    /// χ²(2) probability of the test that merges two landmarks as one (see
    /// [`crate::Ekf::merge_landmarks`]); 0 turns merging off.
    #[serde(default)]
    pub merge_probability: f64,
}

fn default_reacquire_update_iterations() -> u32 {
    10
}

fn default_min_match_posterior() -> f64 {
    0.9
}

fn default_expire_after_misses() -> u32 {
    expiry::DEFAULT_EXPIRE_AFTER_MISSES
}

impl Default for AssociationConfig {
    fn default() -> Self {
        Self {
            method: AssociationMethod::Known,
            match_probability: 0.99,
            new_landmark_probability: 0.999_999,
            joint_probability: 0.99,
            search_margin_m: 1.0,
            jcbb_max_nodes: 20_000,
            clutter_density: 0.0,
            detection_probability: 1.0,
            min_likelihood_ratio: 1.0,
            reacquire_after_scans: 25,
            reacquire_votes: 3,
            reacquire_update_iterations: default_reacquire_update_iterations(),
            min_match_posterior: default_min_match_posterior(),
            provisional: ProvisionalConfig::default(),
            range_noise: None,
            view: None,
            expire_after_misses: expiry::DEFAULT_EXPIRE_AFTER_MISSES,
            merge_probability: 0.0,
        }
    }
}

impl AssociationConfig {
    pub fn with_method(method: AssociationMethod) -> Self {
        Self {
            method,
            ..Self::default()
        }
    }

    pub fn match_gate(&self) -> f64 {
        chi2::quantile(self.match_probability, 2.0)
    }

    pub fn new_landmark_gate(&self) -> f64 {
        chi2::quantile(self.new_landmark_probability, 2.0)
    }

    /// Inside the individual χ² match gate.
    pub fn in_gate(&self, candidate: &Candidate, match_gate: f64) -> bool {
        !candidate.nis.is_nan() && candidate.nis < match_gate
    }

    /// The ML cost of a candidate, `NIS + ln det S` (−2 ln of its likelihood, up to a
    /// constant).
    pub fn cost(candidate: &Candidate) -> f64 {
        candidate.nis + candidate.log_det_s
    }

    /// Whether `best` is too little probable among `rivals` (the sighting's free candidates,
    /// `best` among them or not) to be matched (see `min_match_posterior`).
    pub fn contested<'a>(
        &self,
        best: &Candidate,
        rivals: impl IntoIterator<Item = &'a Candidate>,
    ) -> bool {
        if self.min_match_posterior <= 0.0 {
            return false;
        }
        // Σ over the others of L_other / L_best, with L = exp(−cost / 2).
        let others: f64 = rivals
            .into_iter()
            .filter(|c| c.landmark_id != best.landmark_id && c.nis.is_finite())
            .map(|c| (0.5 * (Self::cost(best) - Self::cost(c))).exp())
            .sum();
        1.0 / (1.0 + others) < self.min_match_posterior
    }

    /// Whether tentative landmarks are confirmed by track score (a clutter density and the
    /// sensor's view are known) rather than by hit count.
    pub fn scores_tracks(&self) -> bool {
        self.clutter_density > 0.0 && self.view.is_some()
    }

    /// The track-score contribution of matching a tentative landmark, `ln(P_D N(ν; 0, S)/λ)`:
    /// "a landmark, detected" against "clutter" (no landmark there to miss).
    pub fn hit_llr(&self, candidate: &Candidate) -> f64 {
        self.log_likelihood_ratio(1, candidate.log_det_s, candidate.nis)
            + self.miss_probability_ln()
    }

    /// With a clutter density set: whether `k` pairings with joint innovation statistics
    /// (`log_det_s`, `nis`) are at least `min_likelihood_ratio` times likelier to be the
    /// landmarks than clutter (see [`Self::log_likelihood_ratio`]); a re-acquisition never is
    /// (it needs votes). Without a density, always.
    pub fn likelier_than_clutter(
        &self,
        k: usize,
        log_det_s: f64,
        nis: f64,
        reacquire: bool,
    ) -> bool {
        if self.clutter_density <= 0.0 || k == 0 {
            return true;
        }
        !reacquire && self.log_likelihood_ratio(k, log_det_s, nis) > self.ratio_threshold()
    }

    /// With a clutter density set: whether one pairing is a vote for re-acquiring its
    /// landmark (`min_likelihood_ratio` times likelier than clutter).
    pub fn is_vote(&self, log_det_s: f64, nis: f64) -> bool {
        self.log_likelihood_ratio(1, log_det_s, nis) > self.ratio_threshold()
    }

    /// ln of the likelihood ratio a pairing must beat.
    pub fn ratio_threshold(&self) -> f64 {
        self.min_likelihood_ratio.ln()
    }

    /// ln(1 − P_D).
    fn miss_probability_ln(&self) -> f64 {
        (1.0 - self.detection_probability).max(1e-12).ln()
    }

    /// ln of `(P_D N(ν; 0, S))ᵏ / ((1 − P_D) density)ᵏ` (needs a clutter density): the
    /// landmarks detected, against the landmarks (predicted in view, or they would not be
    /// candidates) missed and the detections clutter.
    pub fn log_likelihood_ratio(&self, k: usize, log_det_s: f64, nis: f64) -> f64 {
        let k = k as f64;
        k * self.detection_probability.max(1e-12).ln()
            - k * (2.0 * std::f64::consts::PI).ln()
            - 0.5 * log_det_s
            - 0.5 * nis
            - k * self.clutter_density.ln()
            - k * self.miss_probability_ln()
    }
}

/// What became of one observation of a scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    /// Fused with this landmark.
    Matched { landmark_id: u32, nis: f64 },
    /// Started this (tentative, unless known association) landmark.
    NewLandmark { landmark_id: u32 },
    /// Matched a tentative landmark: counts toward its confirmation, but is not fused, so a
    /// tentative landmark that turns out to be clutter leaves no trace in the estimate.
    Confirming { landmark_id: u32, nis: f64 },
    /// Between the gates: could be a known landmark, or not; dropped.
    Ambiguous,
    /// Known association: outside the χ² gate.
    Rejected { nis: f64 },
    /// Localization: no map landmark matches (or the id is not in the map).
    Unmatched,
    /// Non-finite values, zero range or a singular innovation covariance.
    Degenerate,
}

impl Fate {
    pub fn landmark_id(&self) -> Option<u32> {
        match self {
            Fate::Matched { landmark_id, .. }
            | Fate::NewLandmark { landmark_id }
            | Fate::Confirming { landmark_id, .. } => Some(*landmark_id),
            _ => None,
        }
    }
}

/// Ids the filter gives the landmarks it creates itself (nn / jcbb), above any id a dataset or
/// prior file uses.
pub const FIRST_CREATED_ID: u32 = 1_000_000;

/// The fate of an observation fused with known association (or after association).
pub(crate) fn fate_of(outcome: crate::filter::UpdateOutcome, landmark_id: u32) -> Fate {
    use crate::filter::UpdateOutcome;
    match outcome {
        UpdateOutcome::Used { nis } => Fate::Matched { landmark_id, nis },
        UpdateOutcome::Initialised { .. } => Fate::NewLandmark { landmark_id },
        UpdateOutcome::Rejected { nis } => Fate::Rejected { nis },
        UpdateOutcome::UnknownLandmark => Fate::Unmatched,
        UpdateOutcome::Degenerate => Fate::Degenerate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix2x3, Vector2};

    fn candidate(landmark_id: u32, nis: f64, log_det_s: f64) -> Candidate {
        Candidate {
            landmark_id,
            index: None,
            jac_pose: Matrix2x3::zeros(),
            jac_landmark: Matrix2::identity(),
            nu: Vector2::zeros(),
            s: Matrix2::identity(),
            nis,
            log_det_s,
        }
    }

    #[test]
    fn a_match_needs_its_posterior_among_the_free_rivals() {
        let config = AssociationConfig::default();
        assert_eq!(config.min_match_posterior, 0.9);
        let best = candidate(1, 0.5, -5.0);
        // Alone: posterior 1.
        assert!(!config.contested(&best, [&best]));
        // A rival 3 cost units away: likelihood ratio e^1.5, posterior 0.818 < 0.9.
        let close = candidate(2, 3.5, -5.0);
        assert!(config.contested(&best, [&best, &close]));
        // 5 units: posterior 0.924, no contest; but two such rivals together are (0.859).
        let far = candidate(3, 5.5, -5.0);
        let far_too = candidate(4, 5.5, -5.0);
        assert!(!config.contested(&best, [&best, &far]));
        assert!(config.contested(&best, [&best, &far, &far_too]));
        // A NaN candidate is no rival; the rule off decides nothing.
        assert!(!config.contested(&best, [&candidate(5, f64::NAN, 0.0)]));
        let off = AssociationConfig {
            min_match_posterior: 0.0,
            ..config
        };
        assert!(!off.contested(&best, [&close]));
    }

    #[test]
    fn range_noise_grows_with_range() {
        let noise = RangeNoise {
            sigma_m: 0.005,
            sigma_per_m: 0.017,
        };
        assert!((noise.sigma_at(0.0) - 0.005).abs() < 1e-15);
        assert!((noise.sigma_at(7.0) - 0.124).abs() < 1e-12);
    }
}
