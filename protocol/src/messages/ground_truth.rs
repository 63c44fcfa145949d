//! True robot pose from the simulator (for evaluation only, never fed to the filter).

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// True pose of `base_link` in `map`.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::GroundTruth")]
pub struct GroundTruth {
    pub stamp_ns: u64,
    pub seq: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

const _: () = assert!(size_of::<GroundTruth>() == 40);
