//! UTIAS MRCLAM (K. Y. K. Leung, Y. Halpern, T. D. Barfoot, H. H. T. Liu, IJRR 30(8), 2011).
//!
//! One dataset folder holds `Barcodes.dat`, `Landmark_Groundtruth.dat` and, per robot `N`
//! (1..5), `RobotN_Odometry.dat`, `RobotN_Measurement.dat` and (not in every set)
//! `RobotN_Groundtruth.dat`, each plain or gzipped. Subjects 1–5 are robots, 6–20 landmarks;
//! measurement files give the **barcode**, mapped to the subject through that dataset's
//! `Barcodes.dat`. Landmark ids in every output are subject ids.

mod barcodes;
mod errata;
mod files;
mod run;

pub use barcodes::Barcodes;
pub use errata::{Erratum, KNOWN_ERRATA, fingerprint};
pub use files::{
    MeasurementRow, OdometryLog, parse_ground_truth, parse_measurements, parse_odometry,
    read_ground_truth, read_measurements, read_odometry,
};
pub use run::{
    BadRangeDistortion, Calibration, FITTED_RANGE_DISTORTION, MrclamRun, ReadStats, RobotSighting,
    parse_range_distortion, read_robot,
};

/// Robot subject ids.
pub const ROBOTS: std::ops::RangeInclusive<u32> = 1..=5;
/// Landmark subject ids.
pub const LANDMARKS: std::ops::RangeInclusive<u32> = 6..=20;
