//! kalmap's estimation core: an EKF for planar range-bearing localization, SLAM and
//! prior-SLAM, as a library with no IPC. The `kalmap-estimator` process (`services/estimator`)
//! wraps it.
//!
//! Conventions: SI units, angles in (−π, π], frames `map` → `base_link` (REP 103/105), pose
//! `(x, y, θ)`. nalgebra matrices are column-major; anything leaving the process is row-major.

pub mod angle;
pub mod association;
pub mod bench_world;
pub mod chi2;
pub mod covariance;
pub mod filter;
pub mod global_fix;
pub mod health;
pub mod map;
pub mod motion;
mod names;
pub mod nees;
pub mod observation;
pub mod odometry_scale;
pub mod pipeline;
pub mod recovery;
pub mod snapshot;
pub mod state;

pub use association::{
    AssociationConfig, AssociationMethod, AssociationReport, AssociationTally, Fate,
};
pub use filter::{
    Counters, CovarianceForm, Ekf, FilterConfig, Linearisation, Mode, Observation, ScanUpdate,
    UNKNOWN_ID, UpdateOutcome,
};
pub use health::{Health, HealthConfig, HealthMonitor, HealthStatus};
pub use map::{LandmarkMap, MapLandmark};
pub use odometry_scale::{OdometryScale, OdometryScaleConfig};
pub use pipeline::{Estimator, HealthTime, Input};
pub use recovery::RecoveryConfig;
pub use snapshot::{EstimatorSnapshot, SnapshotError};
