//! The estimator's running association statistics: every scan's fates scored against the
//! truth ids its observations carry (`Sighting::truth_id`), with the tally `kalmap eval`
//! uses, so a group and `kalmap eval` over the same seed report the same figures.

use kalmap_ekf::{AssociationTally, Ekf, Fate};
use kalmap_protocol::AssociationStats;
use std::collections::HashMap;

#[derive(Debug, Default)]
pub struct Scoring {
    /// Truth of the observations of each queued scan that passed validation, by (stamp, seq);
    /// only scans whose every observation carries truth are scored.
    pending: HashMap<(u64, u64), Vec<Option<u32>>>,
    tally: AssociationTally,
    scored_observations: u64,
}

impl Scoring {
    /// Remembers the truth of a queued scan (`None`: some observation has none).
    pub fn queued(&mut self, stamp_ns: u64, seq: u64, truth: Option<Vec<Option<u32>>>) {
        if let Some(truth) = truth.filter(|t| !t.is_empty()) {
            self.pending.insert((stamp_ns, seq), truth);
        }
    }

    /// Scores a processed scan against the truth it was queued with.
    pub fn processed(&mut self, stamp_ns: u64, seq: u64, fates: &[Fate], ekf: &Ekf) {
        if let Some(truth) = self.pending.remove(&(stamp_ns, seq))
            && truth.len() == fates.len()
        {
            self.tally.observe(fates, &truth, ekf);
            self.scored_observations += truth.len() as u64;
        }
    }

    /// A fresh filter (joined late at `stamp_ns`): nothing it holds was scored, start over.
    pub fn restart(&mut self, stamp_ns: u64) {
        self.pending.retain(|(stamp, _), _| *stamp >= stamp_ns);
        self.tally = AssociationTally::default();
        self.scored_observations = 0;
    }

    /// The figures in their wire form.
    pub fn stats(&self, ekf: &Ekf) -> AssociationStats {
        let r = self.tally.report(ekf);
        AssociationStats {
            scored_observations: self.scored_observations,
            precision: r.precision,
            recall: r.recall,
            spurious_landmarks: r.spurious_landmarks as u64,
            duplicate_landmarks: r.duplicate_landmarks as u64,
            true_matches: r.true_matches,
            false_matches: r.false_matches,
            missed_matches: r.missed_matches,
            landmarks_created: r.landmarks_created,
            ambiguous: r.ambiguous,
            confirmations: r.confirmations,
            false_confirmations: r.false_confirmations,
        }
    }
}
