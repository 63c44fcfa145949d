//! Range-bearing observations of point landmarks.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use iceoryx2_bb_container::vector::StaticVec;
use serde::{Deserialize, Serialize};

/// `landmark_id` of an observation whose identity the sensor does not report; `truth_id` of
/// one whose cause the source does not know (a real sensor without ground truth).
pub const UNKNOWN_LANDMARK: u32 = u32::MAX;

/// `truth_id` of a false detection (simulated clutter): caused by no landmark.
pub const FALSE_DETECTION: u32 = u32::MAX - 1;

/// Capacity of [`Scan::observations`]; a sensor must drop (and count) anything beyond.
pub const MAX_OBSERVATIONS: usize = 64;

/// One sighting of a landmark (or clutter) in the sensor (= `base_link`) frame: range,
/// bearing, the id the sensor reports and, for scoring, the true cause.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[serde(rename = "RangeBearing")]
#[type_name("kalmap::RangeBearing")]
pub struct Sighting {
    /// The id the sensor reports, or [`UNKNOWN_LANDMARK`] (ids hidden, clutter).
    pub landmark_id: u32,
    /// For scoring only, never for estimation: the landmark that really caused the
    /// observation (simulator ids, MRCLAM barcodes, also when `landmark_id` is hidden),
    /// [`FALSE_DETECTION`] for clutter, [`UNKNOWN_LANDMARK`] when the source has no truth.
    /// (Absent in recordings made before it existed: read as unknown.)
    #[serde(default = "unknown_landmark")]
    pub truth_id: u32,
    /// Distance to the landmark (m).
    pub range_m: f64,
    /// Angle to the landmark, counter-clockwise from +x (rad).
    pub bearing_rad: f64,
}

const _: () = assert!(size_of::<Sighting>() == 24);

fn unknown_landmark() -> u32 {
    UNKNOWN_LANDMARK
}

impl Default for Sighting {
    /// Landmark 0 seen at zero range, cause unknown.
    fn default() -> Self {
        Self {
            landmark_id: 0,
            truth_id: UNKNOWN_LANDMARK,
            range_m: 0.0,
            bearing_rad: 0.0,
        }
    }
}

impl Sighting {
    /// Whether the sensor reported an identity.
    pub fn has_id(&self) -> bool {
        self.landmark_id != UNKNOWN_LANDMARK
    }

    /// What caused the observation, when the source knows: `Some(Some(id))` a landmark,
    /// `Some(None)` a false detection, `None` unknown.
    pub fn truth(&self) -> Option<Option<u32>> {
        match self.truth_id {
            UNKNOWN_LANDMARK => None,
            FALSE_DETECTION => Some(None),
            id => Some(Some(id)),
        }
    }

    /// The `truth_id` that encodes `truth` (`None`: a false detection).
    pub fn truth_code(truth: Option<u32>) -> u32 {
        truth.unwrap_or(FALSE_DETECTION)
    }
}

/// All observations taken at one instant.
#[derive(
    Debug, Default, Clone, PartialEq, ZeroCopySend, PlacementDefault, Serialize, Deserialize,
)]
#[repr(C)]
#[type_name("kalmap::Scan")]
pub struct Scan {
    pub stamp_ns: u64,
    pub seq: u64,
    pub observations: StaticVec<Sighting, MAX_OBSERVATIONS>,
}

// 16 B header + 64 * 24 B + 8 B vector length.
const _: () = assert!(size_of::<Scan>() == 1560);
