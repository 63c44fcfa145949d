//! The end of a scan for the tentative landmarks: confirmation (by hit count or by track
//! score, see [`super::provisional`]) and removal of those that failed.

use super::{AssociationConfig, Fate};
use crate::filter::Ekf;
use std::collections::HashSet;

impl Ekf {
    /// Confirms or removes tentative landmarks after a scan's association (`fates`).
    pub(crate) fn end_tentative_scan(&mut self, fates: &[Fate], config: &AssociationConfig) {
        for f in fates.iter() {
            if let Fate::Matched { landmark_id, .. } | Fate::Confirming { landmark_id, .. } = f {
                self.provisional.matched(*landmark_id);
            }
        }
        let failed = match config.view {
            Some(view) if config.scores_tracks() => {
                let miss_llr = (1.0 - config.detection_probability).max(1e-12).ln();
                let in_view: HashSet<u32> = self
                    .provisional
                    .ids()
                    .filter(|&id| self.in_view(id, &view))
                    .collect();
                self.provisional
                    .end_scan_scored(&config.provisional.score, miss_llr, |id| {
                        in_view.contains(&id)
                    })
            }
            _ => self.provisional.end_scan(&config.provisional),
        };
        for id in failed {
            self.first_estimates.landmarks.remove(&id);
            if self.remove_landmark(id) {
                self.counters.landmarks_removed += 1;
            }
        }
    }
}
