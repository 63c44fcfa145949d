//! The estimator's health: a windowed NIS χ² test over the last innovations (the "lost" flag).

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use serde::{Deserialize, Serialize};

use crate::ProtocolError;

/// Verdict of the health test ([`HealthReport::state`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Health {
    /// The innovations agree with the filter's covariance.
    Ok = 0,
    /// Windowed NIS above the degraded threshold: the filter is over-confident or the
    /// inputs disagree with the model.
    Degraded = 1,
    /// Windowed NIS above the lost threshold, or observations keep coming and none has been
    /// accepted for the configured time: the estimate should not be trusted.
    Lost = 2,
}

impl Health {
    pub const ALL: &'static [Health] = &[Health::Ok, Health::Degraded, Health::Lost];

    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    pub const fn as_str(self) -> &'static str {
        match self {
            Health::Ok => "ok",
            Health::Degraded => "degraded",
            Health::Lost => "lost",
        }
    }
}

impl TryFrom<u32> for Health {
    type Error = ProtocolError;
    fn try_from(value: u32) -> Result<Self, Self::Error> {
        Health::ALL
            .iter()
            .copied()
            .find(|h| h.as_u32() == value)
            .ok_or(ProtocolError::InvalidWireValue {
                what: "health",
                value,
            })
    }
}

impl core::fmt::Display for Health {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The health test's verdict with its statistic and thresholds.
#[derive(
    Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault, Serialize, Deserialize,
)]
#[repr(C)]
#[type_name("kalmap::HealthReport")]
pub struct HealthReport {
    /// [`Health`] as u32.
    pub state: u32,
    /// Innovations in the window (each 2 dof).
    pub window_observations: u32,
    /// Sum of the NIS of the innovations in the window (χ²(`dof`) when healthy).
    pub nis_sum: f64,
    /// Degrees of freedom of `nis_sum`.
    pub dof: u32,
    /// Times the pose covariance was inflated to re-acquire after everything was gated out
    /// (`HealthConfig::lost_pose_inflation`), since this estimator instance started; saturates.
    /// Recordings made before it existed read as 0.
    #[serde(default)]
    pub pose_inflations: u32,
    /// Times the filter re-localized against its map after it was lost, since this estimator
    /// instance started; saturates. Recordings made before it existed read as 0.
    #[serde(default)]
    pub recoveries: u32,
    /// Keeps the f64s aligned without hidden padding.
    #[serde(skip)]
    pub reserved: u32,
    /// `nis_sum` above this is `degraded`.
    pub degraded_above: f64,
    /// `nis_sum` above this is `lost`.
    pub lost_above: f64,
    /// Sim time since an observation was last fused, s (0 before the first).
    pub since_accepted_s: f64,
    /// `lost` when observations keep coming and none is fused for this long, s.
    pub lost_after_s: f64,
}

const _: () = assert!(size_of::<HealthReport>() == 64);

impl HealthReport {
    pub fn health(&self) -> Result<Health, ProtocolError> {
        Health::try_from(self.state)
    }
}
