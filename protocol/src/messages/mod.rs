//! Zero-copy message types, one module per concept.
//!
//! Conventions (shared by every type):
//! * `#[repr(C)]`, explicit `_pad` fields, and a compile-time size assertion per type, so a
//!   layout change is a deliberate protocol change. `_pad` fields are always zero and are
//!   not serialized.
//! * `#[type_name("kalmap::X")]` pins the iceoryx2 type identity independent of crate paths.
//! * SI units in field names (`_m`, `_rad`, `_mps`, `_radps`, `_ns`, `_m2`).
//! * Time is `stamp_ns: u64` on the simulation clock; `seq: u64` counts messages per
//!   publisher from 0 so receivers can detect gaps.
//! * Angles in radians, normalised to (-π, π]; body frame x forward, y left; bearings are
//!   counter-clockwise from +x.
//! * Matrices are flat row-major arrays. "Unknown" covariance is all zeros.
//! * Types containing a `StaticVec` cannot be `Copy` (the vector has a `Drop`), they are
//!   `Clone`. Big types (`Estimate`) must be built in place via [`crate::loan_default`].

pub mod association_stats;
pub mod estimate;
pub mod ground_truth;
pub mod health;
pub mod mode_service;
pub mod odometry;
pub mod progress;
pub mod rejection;
pub mod scan;
pub mod state;
pub mod supervision;

pub use association_stats::AssociationStats;
pub use estimate::{Estimate, LandmarkEstimate, MAX_LANDMARKS, estimate_flags};
pub use ground_truth::GroundTruth;
pub use health::{Health, HealthReport};
pub use mode_service::{ModeReply, ModeRequest, PATH_CAPACITY, REASON_CAPACITY, static_str};
pub use odometry::Odometry;
pub use progress::Progress;
pub use rejection::{Rejection, RejectionCounts};
pub use scan::{FALSE_DETECTION, MAX_OBSERVATIONS, Scan, Sighting, UNKNOWN_LANDMARK};
pub use state::{StateHeader, state_dim, state_len, state_n_landmarks};
pub use supervision::{MAX_SUPERVISED, SupervisedProcess, Supervision, process_state};

/// Re-exported so users need no direct dependency on the container crate.
pub use iceoryx2_bb_container::string::StaticString;
pub use iceoryx2_bb_container::vector::{StaticVec, Vector};
