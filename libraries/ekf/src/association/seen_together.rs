//! Which landmarks have been matched in the same scan: one-to-one association says those are
//! different landmarks, so they are never merged (see `merge`).

use std::collections::{HashMap, HashSet};

/// Pairs of landmark ids matched in one scan, symmetric.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SeenTogether {
    partners: HashMap<u32, HashSet<u32>>,
}

impl SeenTogether {
    /// Records every pair of `ids` (one scan's matches).
    pub fn record_scan(&mut self, ids: &[u32]) {
        for (k, &a) in ids.iter().enumerate() {
            for &b in &ids[k + 1..] {
                self.insert(a, b);
            }
        }
    }

    pub fn insert(&mut self, a: u32, b: u32) {
        if a == b {
            return;
        }
        self.partners.entry(a).or_default().insert(b);
        self.partners.entry(b).or_default().insert(a);
    }

    pub fn contains(&self, a: u32, b: u32) -> bool {
        self.partners.get(&a).is_some_and(|p| p.contains(&b))
    }

    /// Forgets `id`; returns the landmarks it was seen with.
    pub fn remove_landmark(&mut self, id: u32) -> Vec<u32> {
        let partners: Vec<u32> = self
            .partners
            .remove(&id)
            .map(|p| p.into_iter().collect())
            .unwrap_or_default();
        for p in &partners {
            if let Some(set) = self.partners.get_mut(p) {
                set.remove(&id);
                if set.is_empty() {
                    self.partners.remove(p);
                }
            }
        }
        partners
    }

    pub fn clear(&mut self) {
        self.partners.clear();
    }

    /// The pairs `(a, b)`, `a < b`, sorted (for snapshots).
    pub fn pairs(&self) -> Vec<(u32, u32)> {
        let mut pairs: Vec<(u32, u32)> = self
            .partners
            .iter()
            .flat_map(|(&a, set)| set.iter().filter(move |&&b| a < b).map(move |&b| (a, b)))
            .collect();
        pairs.sort_unstable();
        pairs
    }

    pub fn from_pairs(pairs: &[(u32, u32)]) -> Self {
        let mut s = Self::default();
        for &(a, b) in pairs {
            s.insert(a, b);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_of_a_scan_are_recorded_both_ways_and_handed_on() {
        let mut s = SeenTogether::default();
        s.record_scan(&[1, 2, 3]);
        assert!(s.contains(3, 1) && s.contains(1, 2) && !s.contains(1, 4));
        assert_eq!(s.pairs(), vec![(1, 2), (1, 3), (2, 3)]);
        let mut gone = s.remove_landmark(2);
        gone.sort_unstable();
        assert_eq!(gone, vec![1, 3]);
        assert_eq!(s.pairs(), vec![(1, 3)]);
        assert_eq!(SeenTogether::from_pairs(&s.pairs()), s);
    }
}
