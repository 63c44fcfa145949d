//! Control input of the robot.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::{ControlKind, ProtocolError};

/// A control command, held from `stamp_ns` until the next `Odometry` message.
///
/// `model` selects which fields are meaningful: [`ControlKind::Unicycle`] uses `v_mps` and
/// `omega_radps`; [`ControlKind::Ackermann`] uses `v_mps` and `steer_rad`. Unused fields are 0.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::Odometry")]
pub struct Odometry {
    pub stamp_ns: u64,
    pub seq: u64,
    /// Forward speed (m/s).
    pub v_mps: f64,
    /// Yaw rate (rad/s), unicycle model.
    pub omega_radps: f64,
    /// Steering angle (rad), Ackermann model.
    pub steer_rad: f64,
    /// [`ControlKind`] as u32.
    pub model: u32,
    #[serde(skip)]
    pub _pad: u32,
    /// Stamp of the last control a replay of a recorded dataset will send, so a watcher can
    /// show how far the replay has got; 0 when the run has no known end (a simulation).
    /// Recordings made before it existed read as 0.
    #[serde(default)]
    pub end_stamp_ns: u64,
}

const _: () = assert!(size_of::<Odometry>() == 56);

impl Odometry {
    /// The decoded kind of control.
    pub fn control_kind(&self) -> Result<ControlKind, ProtocolError> {
        ControlKind::try_from(self.model)
    }
}
