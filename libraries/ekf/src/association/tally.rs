//! Association scored against the truth (simulator ids, MRCLAM barcodes), shared by
//! `kalmap eval` and the estimator process.
//!
//! Each landmark the filter holds is *owned* by the true landmark (or the clutter) whose
//! observation created it. An observation of true landmark `t`
//! * fused with a landmark owned by `t` is a true match;
//! * fused with any other landmark (or clutter fused with anything) is a false match;
//! * not fused with a landmark owned by `t` while one exists is a missed match;
//! * matched to a tentative landmark is a confirmation vote, not fused, and counted apart.
//!
//! At the end, confirmed landmarks owned by clutter are spurious, and extra confirmed
//! landmarks owned by the same true landmark are duplicates.

use super::Fate;
use crate::Ekf;
use std::collections::HashMap;

/// The `association` object of `kalmap eval --json` (and of the estimator's status).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AssociationReport {
    pub method: &'static str,
    pub precision: f64,
    pub recall: f64,
    pub spurious_landmarks: usize,
    pub duplicate_landmarks: usize,
    pub true_matches: u64,
    pub false_matches: u64,
    pub missed_matches: u64,
    pub landmarks_created: u64,
    pub ambiguous: u64,
    /// Observations matched to a tentative landmark (counted toward confirmation, not fused):
    /// of the landmark's own truth, and of something else (mostly clutter on clutter).
    pub confirmations: u64,
    pub false_confirmations: u64,
}

/// Running association counts; feed it every scan's fates with the scan's truth.
#[derive(Debug, Default, Clone)]
pub struct AssociationTally {
    owners: HashMap<u32, Option<u32>>,
    true_matches: u64,
    false_matches: u64,
    missed_matches: u64,
    created: u64,
    ambiguous: u64,
    confirmations: u64,
    false_confirmations: u64,
}

impl AssociationTally {
    /// The true landmark whose observation created `landmark_id` (`None`: clutter), recorded
    /// at creation; a landmark from a map or prior file (or known association) is its own truth.
    pub fn owner_of(&self, landmark_id: u32) -> Option<u32> {
        self.owners
            .get(&landmark_id)
            .copied()
            .unwrap_or(Some(landmark_id))
    }

    fn exists_for(&self, ekf: &Ekf, truth: u32, except: Option<u32>) -> bool {
        ekf.state()
            .landmark_ids()
            .iter()
            .any(|&l| Some(l) != except && self.owner_of(l) == Some(truth))
    }

    /// Scores one scan's fates (after the filter processed it) against the truth.
    pub fn observe(&mut self, fates: &[Fate], truth: &[Option<u32>], ekf: &Ekf) {
        for (fate, truth) in fates.iter().zip(truth) {
            match fate {
                Fate::Matched { landmark_id, .. } => {
                    if truth.is_some() && self.owner_of(*landmark_id) == *truth {
                        self.true_matches += 1;
                    } else {
                        self.false_matches += 1;
                    }
                }
                Fate::Confirming { landmark_id, .. } => {
                    // A vote for a tentative landmark: not fused, so neither a match nor a miss.
                    if truth.is_some() && self.owner_of(*landmark_id) == *truth {
                        self.confirmations += 1;
                    } else {
                        self.false_confirmations += 1;
                    }
                }
                Fate::NewLandmark { landmark_id } => {
                    self.owners.insert(*landmark_id, *truth);
                    self.created += 1;
                    if truth.is_some_and(|t| self.exists_for(ekf, t, Some(*landmark_id))) {
                        self.missed_matches += 1;
                    }
                }
                other => {
                    if matches!(other, Fate::Ambiguous) {
                        self.ambiguous += 1;
                    }
                    if truth.is_some_and(|t| self.exists_for(ekf, t, None)) {
                        self.missed_matches += 1;
                    }
                }
            }
        }
    }

    pub fn report(&self, ekf: &Ekf) -> AssociationReport {
        let mut per_truth: HashMap<u32, usize> = HashMap::new();
        let mut spurious = 0;
        for (id, _, _) in ekf.confirmed_landmarks() {
            match self.owner_of(id) {
                Some(t) => *per_truth.entry(t).or_default() += 1,
                None => spurious += 1,
            }
        }
        let ratio = |num: u64, den: u64| {
            if den == 0 {
                1.0
            } else {
                num as f64 / den as f64
            }
        };
        AssociationReport {
            method: ekf.association().method.as_str(),
            precision: ratio(self.true_matches, self.true_matches + self.false_matches),
            recall: ratio(self.true_matches, self.true_matches + self.missed_matches),
            spurious_landmarks: spurious,
            duplicate_landmarks: per_truth.values().map(|n| n.saturating_sub(1)).sum(),
            true_matches: self.true_matches,
            false_matches: self.false_matches,
            missed_matches: self.missed_matches,
            landmarks_created: self.created,
            ambiguous: self.ambiguous,
            confirmations: self.confirmations,
            false_confirmations: self.false_confirmations,
        }
    }
}
