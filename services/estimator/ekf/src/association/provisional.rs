//! Provisional landmarks: a landmark created from an unassociated observation is tentative
//! until it has been matched `confirm_hits` times (its first sighting included) within its
//! first `window_scans` scans; a tentative landmark that fails is removed from the state.
//! Only confirmed landmarks appear in published maps.
//!
//! Defaults 3 of 5: with 10 % missed detections a real landmark still in view is confirmed
//! with probability 1 − (0.1⁴ + 4·0.9·0.1³) ≈ 99.6 %, while clutter (drawn afresh each scan)
//! would have to land in the same gate twice more within four scans.

use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProvisionalConfig {
    pub enabled: bool,
    pub confirm_hits: u32,
    pub window_scans: u32,
}

impl Default for ProvisionalConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            confirm_hits: 3,
            window_scans: 5,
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
            },
        );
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
}
