//! The estimator's output: pose, its covariance, bookkeeping, and the landmark map.

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use iceoryx2_bb_container::vector::StaticVec;
use serde::{Deserialize, Serialize};

use crate::{
    Association, AssociationStats, EstimatorMode, HealthReport, ProtocolError, RejectionCounts,
};

/// Capacity of [`Estimate::landmarks`]. A bigger map sets
/// [`estimate_flags::LANDMARKS_TRUNCATED`]; `landmarks_total` still counts all of them.
pub const MAX_LANDMARKS: usize = 2048;

/// Bits of [`Estimate::flags`].
pub mod estimate_flags {
    /// The filter has been initialised (pose prior set).
    pub const INITIALIZED: u32 = 1 << 0;
    /// No odometry arrived within the estimator's deadline.
    pub const ODOMETRY_STALE: u32 = 1 << 1;
    /// No scan arrived within the estimator's deadline.
    pub const SCAN_STALE: u32 = 1 << 2;
    /// More landmarks than [`super::MAX_LANDMARKS`]; the list holds the first ones.
    pub const LANDMARKS_TRUNCATED: u32 = 1 << 3;
    /// The covariance failed a sanity check (not symmetric / not positive definite).
    pub const COVARIANCE_SUSPECT: u32 = 1 << 4;
    /// A mode switch was applied in this step.
    pub const MODE_CHANGED: u32 = 1 << 5;
    /// The estimator joined a running group and was placed at the ground-truth pose.
    pub const JOINED_LATE: u32 = 1 << 6;
    /// The estimator resumed from its checkpoint (`--checkpoint`) after a restart.
    pub const RESUMED_FROM_CHECKPOINT: u32 = 1 << 7;
    /// A resumed estimator missed controls sent while it was down (they had left the inputs'
    /// history): it predicted across them with the control before the gap.
    pub const CONTROLS_MISSED: u32 = 1 << 8;
    /// The filter was lost and re-localized against its map in this step (its pose jumped to
    /// the fix, with a covariance that covers it).
    pub const RECOVERED: u32 = 1 << 9;
}

/// Marginal estimate of one landmark in `map`.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::LandmarkEstimate")]
pub struct LandmarkEstimate {
    pub landmark_id: u32,
    #[serde(skip)]
    pub _pad: u32,
    pub x_m: f64,
    pub y_m: f64,
    /// Row-major 2x2 marginal covariance over (x, y), m².
    pub cov_m2: [f64; 4],
}

const _: () = assert!(size_of::<LandmarkEstimate>() == 56);

/// One estimator output, published after every processed input.
///
/// About 112 KiB: never build it on the stack, loan it and fill it in place
/// ([`crate::loan_default`]).
#[derive(Debug, Clone, PartialEq, ZeroCopySend, PlacementDefault, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::Estimate")]
pub struct Estimate {
    pub stamp_ns: u64,
    pub seq: u64,
    /// [`EstimatorMode`] as u32.
    pub mode: u32,
    /// Bit set of [`estimate_flags`].
    pub flags: u32,
    /// Active [`Association`] as u32 (never `Keep`).
    pub association: u32,
    #[serde(skip)]
    pub _pad: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    /// Row-major 3x3 covariance over (x, y, θ); units m², m·rad, rad².
    pub pose_cov: [f64; 9],
    /// `seq` of the input message (odometry or scan) that produced this estimate.
    pub input_seq: u64,
    /// Cumulative counters since the estimator started.
    pub observations_used: u64,
    pub observations_rejected: u64,
    /// Input messages lost (seq gaps) or dropped by the estimator.
    pub inputs_dropped: u64,
    /// Filter steps (predict + update cycles) so far.
    pub steps: u64,
    /// Random per estimator process start, so a restart is visible to consumers.
    pub estimator_instance: u64,
    /// Number of landmarks in the filter (may exceed `landmarks.len()`).
    pub landmarks_total: u64,
    // --- Input validation and health ---
    /// Refused inputs, observations and mode requests, per reason, since the start.
    /// (Absent in recordings made before it existed: read as zeros.)
    #[serde(default)]
    pub rejected: RejectionCounts,
    /// Windowed NIS test over the innovations: ok, degraded or lost.
    #[serde(default)]
    pub health: HealthReport,
    // --- end of validation and health ---
    /// Association scored against the truth the scans carry.
    /// (Absent in recordings made before it existed: read as zeros.)
    #[serde(default)]
    pub association_stats: AssociationStats,
    pub landmarks: StaticVec<LandmarkEstimate, MAX_LANDMARKS>,
}

// 184 B of scalars + the validation/health block + the association block + 2048 * 56 B + 8 B
// vector length.
const VALIDATION_HEALTH_BYTES: usize = size_of::<RejectionCounts>() + size_of::<HealthReport>();
const _: () = assert!(
    size_of::<Estimate>()
        == 184 + VALIDATION_HEALTH_BYTES + size_of::<AssociationStats>() + MAX_LANDMARKS * 56 + 8
);
const _: () = assert!(size_of::<Estimate>() == 114_880 + 144 + 64 + 96);

impl Estimate {
    /// The decoded mode.
    pub fn mode(&self) -> Result<EstimatorMode, ProtocolError> {
        EstimatorMode::try_from(self.mode)
    }

    /// The decoded association.
    pub fn association(&self) -> Result<Association, ProtocolError> {
        Association::try_from(self.association)
    }

    /// Whether a flag bit of [`estimate_flags`] is set.
    pub fn has_flag(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }
}
