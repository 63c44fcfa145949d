//! The estimator's running association statistics against the truth its scans carry
//! (`Sighting::truth_id`): the same figures as `kalmap eval --json`'s `association`.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use serde::{Deserialize, Serialize};

/// Cumulative since the estimator (re)started. All zero, with `scored_observations` 0, when
/// the scans carry no truth (a real sensor); precision and recall are then 1 by convention.
#[derive(
    Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault, Serialize, Deserialize,
)]
#[repr(C)]
#[type_name("kalmap::AssociationStats")]
pub struct AssociationStats {
    /// Observations scored (those whose scan carried truth for every observation).
    pub scored_observations: u64,
    /// true / (true + false matches).
    pub precision: f64,
    /// true / (true + missed matches).
    pub recall: f64,
    /// Confirmed landmarks now in the map created by clutter.
    pub spurious_landmarks: u64,
    /// Confirmed landmarks now in the map beyond the first per true landmark.
    pub duplicate_landmarks: u64,
    pub true_matches: u64,
    pub false_matches: u64,
    pub missed_matches: u64,
    pub landmarks_created: u64,
    /// Observations between the gates, dropped.
    pub ambiguous: u64,
    /// Observations matched to a tentative landmark of their own truth / of another.
    pub confirmations: u64,
    pub false_confirmations: u64,
}

const _: () = assert!(size_of::<AssociationStats>() == 96);
