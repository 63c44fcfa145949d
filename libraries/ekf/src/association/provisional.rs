//! Provisional landmarks: a landmark created from an unassociated observation is tentative
//! until it has been matched `confirm_hits` times (its first sighting included) within its
//! first `window_scans` scans; a tentative landmark that fails is removed from the state.
//! Only confirmed landmarks appear in published maps.
//!
//! Defaults 3 of 5: with 10 % missed detections a real landmark still in view is confirmed
//! with probability 1 − (0.1⁴ + 4·0.9·0.1³) ≈ 99.6 %, while clutter (drawn afresh each scan)
//! would have to land in the same gate twice more within four scans.
//!
//! With a clutter density (and the sensor's view) known, the hit count gives way to a track
//! score, a sequential likelihood-ratio test of "a landmark" against "clutter" (see
//! [`TrackScore`]): a raw count treats a hit in a wide gate (a landmark close to the robot,
//! where bearing uncertainty is large, so clutter falls into its gate often) like one in a
//! narrow gate, and counts scans in which the landmark was not even in view as chances.

use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProvisionalConfig {
    pub enabled: bool,
    pub confirm_hits: u32,
    pub window_scans: u32,
    /// Used instead of `confirm_hits` of `window_scans` when the association knows the clutter
    /// density and the sensor's view.
    #[serde(default)]
    pub score: TrackScore,
}

impl Default for ProvisionalConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            confirm_hits: 3,
            window_scans: 5,
            score: TrackScore::default(),
        }
    }
}

/// Confirmation by track score (Wald's sequential probability ratio test). A tentative
/// landmark starts at 0; each later scan in which it is in the sensor's view adds
/// `ln(P_D N(ν; 0, S) / λ)` if it is matched (ν, S: that match's innovation and its
/// covariance, λ: clutter per unit of measurement space) and `ln(1 − P_D)` if not. Scans in
/// which it is out of view are not chances and change nothing.
///
/// Thresholds from Wald's bounds, `ln((1 − β)/α)` and `ln(β/(1 − α))`: α = 10⁻⁶ is the
/// probability that a clutter track is confirmed (about 1 500 clutter detections start a
/// track in one `sim:loop` run with 2 per scan, so about one false confirmation in 700 runs),
/// β = 10⁻³ the probability that a real landmark is dropped. On the simulator a real hit in a
/// narrow gate scores about +6 and a miss −2.3, so a landmark seen three times in a row is
/// confirmed, while three misses in a row drop it (at P_D = 0.9: 10⁻³).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackScore {
    pub confirm_llr: f64,
    pub delete_llr: f64,
    /// In-view chances after which a track that reached neither threshold is dropped.
    pub max_chances: u32,
    /// Scans after which a track still tentative is dropped, in view or not.
    pub max_scans: u32,
}

impl Default for TrackScore {
    fn default() -> Self {
        let (alpha, beta): (f64, f64) = (1e-6, 1e-3);
        Self {
            confirm_llr: ((1.0 - beta) / alpha).ln(),
            delete_llr: (beta / (1.0 - alpha)).ln(),
            max_chances: 10,
            max_scans: 50,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
struct Tentative {
    hits: u32,
    /// Scans since the one that created it.
    scans: u32,
    matched_this_scan: bool,
    created_this_scan: bool,
    /// Track score: the log-likelihood ratio so far, the in-view chances since creation, and
    /// this scan's match's contribution (see [`TrackScore`]).
    score: f64,
    chances: u32,
    hit_llr: Option<f64>,
}

/// The tentative landmarks.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provisional {
    tentative: BTreeMap<u32, Tentative>,
}

impl Provisional {
    pub fn add(&mut self, id: u32) {
        self.tentative.insert(
            id,
            Tentative {
                hits: 1,
                scans: 0,
                matched_this_scan: true,
                created_this_scan: true,
                score: 0.0,
                chances: 0,
                hit_llr: None,
            },
        );
    }

    /// Records the log-likelihood ratio of this scan's match of tentative `id` (track score).
    pub fn record_hit(&mut self, id: u32, llr: f64) {
        if let Some(t) = self.tentative.get_mut(&id)
            && !t.created_this_scan
        {
            t.hit_llr = Some(t.hit_llr.map_or(llr, |l| l.max(llr)));
        }
    }

    pub fn matched(&mut self, id: u32) {
        if let Some(t) = self.tentative.get_mut(&id) {
            if !t.matched_this_scan {
                t.hits += 1;
            }
            t.matched_this_scan = true;
        }
    }

    pub fn is_tentative(&self, id: u32) -> bool {
        self.tentative.contains_key(&id)
    }

    pub fn len(&self) -> usize {
        self.tentative.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tentative.is_empty()
    }

    /// Ends a scan: confirms landmarks with enough hits, returns those that failed (to be
    /// removed from the state).
    pub fn end_scan(&mut self, config: &ProvisionalConfig) -> Vec<u32> {
        let mut failed = Vec::new();
        self.tentative.retain(|id, t| {
            if t.created_this_scan {
                t.created_this_scan = false;
            } else {
                t.scans += 1;
            }
            t.matched_this_scan = false;
            if t.hits >= config.confirm_hits {
                return false; // confirmed
            }
            if t.scans >= config.window_scans {
                failed.push(*id);
                return false;
            }
            true
        });
        failed
    }

    /// Ends a scan by track score: `in_view` says whether a tentative landmark was in the
    /// sensor's view, `miss_llr` is `ln(1 − P_D)`. Confirms tracks above the upper threshold,
    /// returns those that fell below the lower one or ran out of chances (to be removed).
    pub fn end_scan_scored(
        &mut self,
        config: &TrackScore,
        miss_llr: f64,
        mut in_view: impl FnMut(u32) -> bool,
    ) -> Vec<u32> {
        let mut failed = Vec::new();
        self.tentative.retain(|id, t| {
            let hit = t.hit_llr.take();
            let created = std::mem::take(&mut t.created_this_scan);
            t.matched_this_scan = false;
            if created {
                return true;
            }
            t.scans += 1;
            if let Some(llr) = hit {
                t.score += llr;
                t.chances += 1;
            } else if in_view(*id) {
                t.score += miss_llr;
                t.chances += 1;
            }
            if t.score >= config.confirm_llr {
                return false; // confirmed
            }
            if t.score <= config.delete_llr
                || t.chances >= config.max_chances
                || t.scans >= config.max_scans
            {
                failed.push(*id);
                return false;
            }
            true
        });
        failed
    }

    /// The tentative landmarks' ids.
    pub fn ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.tentative.keys().copied()
    }

    pub fn clear(&mut self) {
        self.tentative.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confirms_after_enough_hits_and_drops_the_rest() {
        let config = ProvisionalConfig::default();
        let mut p = Provisional::default();
        p.add(1);
        p.add(2);
        assert!(p.end_scan(&config).is_empty()); // creation scan
        for _ in 0..2 {
            p.matched(1);
            assert!(p.end_scan(&config).is_empty());
        }
        assert!(!p.is_tentative(1), "three hits confirm");
        let mut failed = Vec::new();
        for _ in 0..5 {
            failed.extend(p.end_scan(&config));
        }
        assert_eq!(failed, vec![2], "never seen again: removed");
    }

    #[test]
    fn track_score_confirms_good_hits_and_drops_misses_in_view_only() {
        let config = TrackScore::default();
        let miss = (0.1f64).ln();
        let mut p = Provisional::default();
        for id in 1..=3 {
            p.add(id);
        }
        assert!(p.end_scan_scored(&config, miss, |_| true).is_empty()); // creation scan
        // 1: three narrow-gate hits (+6 each) confirm it after a miss.
        // 2: missed three times in view: dropped. 3: out of view: kept, unchanged.
        let mut failed = Vec::new();
        for scan in 0..4 {
            if scan > 0 {
                p.record_hit(1, 6.0);
            }
            failed.extend(p.end_scan_scored(&config, miss, |id| id != 3));
        }
        assert!(!p.is_tentative(1), "confirmed: 3 × 6 − 2.3 > ln(10⁶)");
        assert_eq!(failed, vec![2], "three misses in view: ln(10⁻³) reached");
        assert!(p.is_tentative(3), "out of view: no chance used");
        // Wide-gate hits (clutter near the robot) do not add up to a confirmation.
        p.add(4);
        p.end_scan_scored(&config, miss, |_| true);
        for _ in 0..3 {
            p.record_hit(4, 2.5);
            p.end_scan_scored(&config, miss, |_| true);
        }
        assert!(p.is_tentative(4), "3 × 2.5 < ln(10⁶)");
    }
}
