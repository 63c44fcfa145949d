//! Range-bearing observations of point landmarks.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use iceoryx2_bb_container::vector::StaticVec;
use serde::{Deserialize, Serialize};

/// `landmark_id` of an observation whose identity the sensor does not report.
pub const UNKNOWN_LANDMARK: u32 = u32::MAX;

/// Capacity of [`Scan::observations`]; a sensor must drop (and count) anything beyond.
pub const MAX_OBSERVATIONS: usize = 64;

/// One observation in the sensor (= `base_link`) frame.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::RangeBearing")]
pub struct RangeBearing {
    /// True landmark id, or [`UNKNOWN_LANDMARK`].
    pub landmark_id: u32,
    #[serde(skip)]
    pub _pad: u32,
    /// Distance to the landmark (m).
    pub range_m: f64,
    /// Angle to the landmark, counter-clockwise from +x (rad).
    pub bearing_rad: f64,
}

const _: () = assert!(size_of::<RangeBearing>() == 24);

impl RangeBearing {
    /// Whether the sensor reported an identity.
    pub fn has_id(&self) -> bool {
        self.landmark_id != UNKNOWN_LANDMARK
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
    pub observations: StaticVec<RangeBearing, MAX_OBSERVATIONS>,
}

// 16 B header + 64 * 24 B + 8 B vector length.
const _: () = assert!(size_of::<Scan>() == 1560);
