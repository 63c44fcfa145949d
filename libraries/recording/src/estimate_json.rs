//! How an estimate is recorded: its landmarks only when they differ from the previous recorded
//! estimate's.
//!
//! A prediction does not change the landmark marginals, so most estimates (one per control,
//! against one per scan) repeat the map of the estimate before them; with hundreds of
//! landmarks the map is nearly all of the message. So `/kalmap/estimate` carries `landmarks`
//! only when they differ, bit for bit, from those of the estimate before it in the file (and in
//! the first estimate of a file); an estimate without `landmarks` has that estimate's
//! landmarks. [`crate::read`] restores them, so the recording stays lossless.

use kalmap_protocol::{
    AssociationStats, Estimate, HealthReport, LandmarkEstimate, RejectionCounts,
};
use serde::Serialize;

/// The JSON of a recorded estimate: every field of [`Estimate`], `landmarks` only if given.
#[derive(Debug, Serialize)]
pub struct EstimateJson<'a> {
    stamp_ns: u64,
    seq: u64,
    mode: u32,
    flags: u32,
    association: u32,
    x_m: f64,
    y_m: f64,
    theta_rad: f64,
    pose_cov: &'a [f64; 9],
    input_seq: u64,
    observations_used: u64,
    observations_rejected: u64,
    inputs_dropped: u64,
    steps: u64,
    estimator_instance: u64,
    landmarks_total: u64,
    rejected: &'a RejectionCounts,
    health: &'a HealthReport,
    association_stats: &'a AssociationStats,
    #[serde(skip_serializing_if = "Option::is_none")]
    landmarks: Option<&'a [LandmarkEstimate]>,
}

impl<'a> EstimateJson<'a> {
    /// `e` with its landmarks, or without them.
    pub fn new(e: &'a Estimate, with_landmarks: bool) -> Self {
        Self {
            stamp_ns: e.stamp_ns,
            seq: e.seq,
            mode: e.mode,
            flags: e.flags,
            association: e.association,
            x_m: e.x_m,
            y_m: e.y_m,
            theta_rad: e.theta_rad,
            pose_cov: &e.pose_cov,
            input_seq: e.input_seq,
            observations_used: e.observations_used,
            observations_rejected: e.observations_rejected,
            inputs_dropped: e.inputs_dropped,
            steps: e.steps,
            estimator_instance: e.estimator_instance,
            landmarks_total: e.landmarks_total,
            rejected: &e.rejected,
            health: &e.health,
            association_stats: &e.association_stats,
            landmarks: with_landmarks.then_some(&e.landmarks[..]),
        }
    }
}

/// The landmarks of the last recorded estimate, to tell whether the next one's differ.
#[derive(Debug, Default)]
pub struct LandmarkChanges {
    previous: Option<Vec<LandmarkEstimate>>,
    written: u64,
    repeated: u64,
}

fn same_bits(a: &LandmarkEstimate, b: &LandmarkEstimate) -> bool {
    a.landmark_id == b.landmark_id
        && a.x_m.to_bits() == b.x_m.to_bits()
        && a.y_m.to_bits() == b.y_m.to_bits()
        && a.cov_m2.map(f64::to_bits) == b.cov_m2.map(f64::to_bits)
}

impl LandmarkChanges {
    /// Whether `landmarks` must be written (they differ bit for bit from the previous
    /// estimate's, or there is none); remembers them as the previous ones.
    pub fn changed(&mut self, landmarks: &[LandmarkEstimate]) -> bool {
        let repeats = self.previous.as_deref().is_some_and(|p| {
            p.len() == landmarks.len() && p.iter().zip(landmarks).all(|(a, b)| same_bits(a, b))
        });
        if repeats {
            self.repeated += 1;
        } else {
            self.written += 1;
            let previous = self.previous.get_or_insert_with(Vec::new);
            previous.clear();
            previous.extend_from_slice(landmarks);
        }
        !repeats
    }

    /// (estimates recorded with their landmarks, estimates that repeated the previous map).
    pub fn counts(&self) -> (u64, u64) {
        (self.written, self.repeated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kalmap_protocol::Vector;

    fn estimate(landmarks: &[(u32, f64)]) -> Box<Estimate> {
        let mut e: Box<Estimate> = serde_json::from_value(serde_json::json!({
            "stamp_ns": 5, "seq": 2, "mode": 1, "flags": 3, "association": 2,
            "x_m": 1.5, "y_m": -2.25, "theta_rad": 0.1, "pose_cov": [1.0, 0.1, 0.0, 0.1, 2.0, 0.0, 0.0, 0.0, 3.0],
            "input_seq": 7, "observations_used": 11, "observations_rejected": 1,
            "inputs_dropped": 0, "steps": 9, "estimator_instance": 42, "landmarks_total": 2,
            "landmarks": [],
        }))
        .expect("estimate from json");
        for &(id, x) in landmarks {
            let l = LandmarkEstimate {
                landmark_id: id,
                x_m: x,
                y_m: -x,
                cov_m2: [0.5, 0.01, 0.01, 0.25],
                ..Default::default()
            };
            assert!(e.landmarks.push(l).is_ok());
        }
        e
    }

    /// With its landmarks the record is the message's own JSON (so no field is forgotten);
    /// without, the same minus `landmarks`.
    #[test]
    fn the_record_is_the_estimate_with_or_without_its_landmarks() {
        let e = estimate(&[(3, 1.0), (8, 2.0)]);
        let full = serde_json::to_value(&*e).expect("json");
        let with = serde_json::to_value(EstimateJson::new(&e, true)).expect("json");
        assert_eq!(with, full);
        let mut without_landmarks = full.clone();
        without_landmarks
            .as_object_mut()
            .expect("an object")
            .remove("landmarks");
        let without = serde_json::to_value(EstimateJson::new(&e, false)).expect("json");
        assert_eq!(without, without_landmarks);
    }

    #[test]
    fn only_a_map_that_differs_bit_for_bit_is_written() {
        let mut changes = LandmarkChanges::default();
        let a = estimate(&[(3, 1.0), (8, 2.0)]);
        assert!(changes.changed(&a.landmarks), "the first estimate");
        assert!(!changes.changed(&a.landmarks), "the same map");
        let moved = estimate(&[(3, 1.0), (8, 2.000_000_000_000_000_4)]);
        assert!(
            changes.changed(&moved.landmarks),
            "one coordinate one ulp off"
        );
        let zero = estimate(&[(3, 1.0), (8, 0.0)]);
        let negative_zero = estimate(&[(3, 1.0), (8, -0.0)]);
        assert!(changes.changed(&zero.landmarks));
        assert!(changes.changed(&negative_zero.landmarks), "-0 is not 0");
        let nan = estimate(&[(3, f64::NAN)]);
        assert!(changes.changed(&nan.landmarks));
        assert!(!changes.changed(&nan.landmarks), "the same NaN bits repeat");
        let renamed = estimate(&[(4, f64::NAN)]);
        assert!(changes.changed(&renamed.landmarks), "another id");
        assert!(changes.changed(&[]), "landmarks gone");
        assert!(!changes.changed(&[]));
        assert_eq!(changes.counts(), (7, 3));
    }
}
