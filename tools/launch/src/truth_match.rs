//! Pairs estimates with the ground truth of the same stamp, as the group sends them live.
//!
//! The robot stamps a ground-truth sample with the stamp of the input it precedes and the
//! estimator stamps its estimate with the input's stamp, so a pair shares one stamp exactly
//! (as `kalmap eval` and `kalmap plot` match a recording). Live, an estimate can be read
//! before the truth of its stamp: it waits until truth at or past its stamp has been read.
//! Both buffers are bounded; what falls out of them is counted as unmatched, never kept.

use std::collections::{BTreeMap, VecDeque};

use nalgebra::Vector3;

/// Truth samples kept for matching (a few seconds of inputs at the fastest replay).
const TRUTH_KEPT: usize = 4096;
/// Estimates waiting for their truth (a run without truth never matches them).
const PENDING_KEPT: usize = 1024;

/// The pose of one estimate, what scoring it needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    pub stamp_ns: u64,
    /// x_m, y_m, θ_rad.
    pub pose: Vector3<f64>,
    /// Row-major 3x3 over (x, y, θ).
    pub pose_cov: [f64; 9],
}

#[derive(Debug, Default)]
pub struct TruthMatcher {
    truth: BTreeMap<u64, Vector3<f64>>,
    /// The newest truth stamp read so far.
    newest_truth_ns: Option<u64>,
    pending: VecDeque<PoseEstimate>,
    /// Estimates that found no truth of their stamp.
    pub unmatched: u64,
}

impl TruthMatcher {
    /// A ground-truth sample (`x_m, y_m, θ_rad`); non-finite poses are ignored.
    pub fn truth(&mut self, stamp_ns: u64, pose: Vector3<f64>) {
        if !pose.iter().all(|v| v.is_finite()) {
            return;
        }
        self.truth.insert(stamp_ns, pose);
        while self.truth.len() > TRUTH_KEPT {
            self.truth.pop_first();
        }
        self.newest_truth_ns = Some(self.newest_truth_ns.map_or(stamp_ns, |n| n.max(stamp_ns)));
    }

    /// An estimate; it waits for [`Self::matched`].
    pub fn estimate(&mut self, e: PoseEstimate) {
        self.pending.push_back(e);
        while self.pending.len() > PENDING_KEPT {
            self.pending.pop_front();
            self.unmatched += 1;
        }
    }

    /// The pairs `(estimate, truth)` found since the last call, in arrival order. Estimates
    /// older than the newest truth without truth of their own stamp are given up.
    pub fn matched(&mut self) -> Vec<(PoseEstimate, Vector3<f64>)> {
        let mut out = Vec::new();
        let Some(newest) = self.newest_truth_ns else {
            return out;
        };
        let mut waiting = VecDeque::new();
        while let Some(e) = self.pending.pop_front() {
            match self.truth.get(&e.stamp_ns) {
                Some(t) => out.push((e, *t)),
                None if e.stamp_ns > newest => waiting.push_back(e),
                None => self.unmatched += 1,
            }
        }
        self.pending = waiting;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(stamp_ns: u64, x: f64) -> PoseEstimate {
        PoseEstimate {
            stamp_ns,
            pose: Vector3::new(x, 0.0, 0.0),
            pose_cov: [0.0; 9],
        }
    }

    #[test]
    fn an_estimate_waits_for_the_truth_of_its_stamp() {
        let mut m = TruthMatcher::default();
        m.truth(10, Vector3::new(1.0, 0.0, 0.0));
        m.estimate(est(20, 2.5));
        assert!(m.matched().is_empty(), "truth at 20 not read yet");
        m.truth(20, Vector3::new(2.0, 0.0, 0.0));
        let pairs = m.matched();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0].0.stamp_ns, 20);
        assert_eq!(pairs[0].1[0], 2.0);
        assert_eq!(m.unmatched, 0);
    }

    #[test]
    fn an_estimate_between_truth_stamps_is_unmatched_and_without_truth_nothing_grows() {
        let mut m = TruthMatcher::default();
        m.truth(10, Vector3::new(1.0, 0.0, 0.0));
        m.truth(30, Vector3::new(1.0, 0.0, 0.0));
        m.estimate(est(20, 0.0));
        assert!(m.matched().is_empty());
        assert_eq!(m.unmatched, 1);

        let mut none = TruthMatcher::default();
        for s in 0..(PENDING_KEPT as u64 + 10) {
            none.estimate(est(s, 0.0));
        }
        assert!(none.matched().is_empty());
        assert_eq!(
            none.unmatched, 10,
            "the oldest fall out, the buffer stays bounded"
        );
    }
}
