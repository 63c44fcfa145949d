//! Maximum-likelihood (nearest neighbour) association, one observation after the other.

use super::{AssociationConfig, Fate};
use crate::filter::{Ekf, Mode, Observation};

impl Ekf {
    /// Associates and fuses a scan observation by observation; a landmark takes at most one
    /// observation per scan.
    pub(crate) fn associate_nn(
        &mut self,
        observations: &[Observation],
        config: &AssociationConfig,
    ) -> Vec<Fate> {
        let (match_gate, new_gate) = (config.match_gate(), config.new_landmark_gate());
        let mut taken: Vec<u32> = Vec::new();
        let mut fates = Vec::with_capacity(observations.len());
        // One pass over P for the scan's updates (the estimate is unchanged, see
        // `filter::pending`).
        self.hold_downdates = true;
        for o in observations {
            let candidates = self.association_candidates(&o.z, &taken);
            for c in &candidates {
                // (Without a clutter density every gated candidate votes, and votes change
                // nothing.)
                let vote = config.clutter_density <= 0.0 || config.is_vote(c.log_det_s, c.nis);
                if vote && config.in_gate(c, match_gate) && self.is_reacquisition(c.landmark_id) {
                    self.reacquire_votes_this_scan.push(c.landmark_id);
                }
            }
            let best = candidates
                .iter()
                .filter(|c| {
                    config.in_gate(c, match_gate)
                        && config.likelier_than_clutter(
                            1,
                            c.log_det_s,
                            c.nis,
                            self.is_reacquisition(c.landmark_id),
                        )
                })
                .min_by(|a, b| AssociationConfig::cost(a).total_cmp(&AssociationConfig::cost(b)));
            // Other free landmarks together nearly as likely as the best: no decision here.
            let contested = best.is_some_and(|b| config.contested(b, &candidates));
            let fate = match best {
                Some(_) if contested => Fate::Ambiguous,
                Some(c) => {
                    taken.push(c.landmark_id);
                    if self.provisional.is_tentative(c.landmark_id) {
                        if config.scores_tracks() {
                            self.provisional
                                .record_hit(c.landmark_id, config.hit_llr(c));
                        }
                        Fate::Confirming {
                            landmark_id: c.landmark_id,
                            nis: c.nis,
                        }
                    } else {
                        self.fuse_associated(c.landmark_id, o)
                    }
                }
                None if candidates.iter().all(|c| c.nis > new_gate) => self.start_landmark(o),
                None => Fate::Ambiguous,
            };
            fates.push(fate);
        }
        self.hold_downdates = false;
        self.flush_downdates();
        fates
    }

    /// Fuses an observation with the landmark it was associated with.
    /// With a clutter model, a re-acquisition (a landmark long unseen: a loop closing) is
    /// fused with the iterated update: the prior is then far off, and one linearisation there
    /// leaves the robot and the landmark inconsistent with P, so the landmark's next detections
    /// fall outside the gate.
    pub(crate) fn fuse_associated(&mut self, landmark_id: u32, o: &Observation) -> Fate {
        let observation = Observation {
            landmark_id,
            z: o.z,
        };
        let config = self.association;
        let outcome = if config.clutter_density > 0.0 && self.is_long_unseen(landmark_id) {
            let iterations = config
                .reacquire_update_iterations
                .max(self.config.update_iterations);
            self.update_iterated(&observation, iterations)
        } else {
            self.update(&observation)
        };
        super::fate_of(outcome, landmark_id)
    }

    /// A new landmark from an unassociated observation (SLAM modes); localization drops it.
    pub(crate) fn start_landmark(&mut self, o: &Observation) -> Fate {
        if self.mode == Mode::Localization {
            self.counters.observations_unknown += 1;
            return Fate::Unmatched;
        }
        let id = self.next_landmark_id;
        self.next_landmark_id += 1;
        let outcome = self.update(&Observation {
            landmark_id: id,
            z: o.z,
        });
        let fate = super::fate_of(outcome, id);
        if matches!(fate, Fate::NewLandmark { .. }) && self.association.provisional.enabled {
            self.provisional.add(id);
        }
        fate
    }
}
