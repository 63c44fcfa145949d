//! Request-response payloads of `kalmap/mode`.

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_container::string::StaticString;
use serde::{Deserialize, Serialize};

use crate::{Association, EstimatorMode, ProtocolError};

/// Capacity (bytes) of file paths in [`ModeRequest`].
pub const PATH_CAPACITY: usize = 255;
/// Capacity (bytes) of [`ModeReply::reason`].
pub const REASON_CAPACITY: usize = 255;

/// Ask the estimator to switch mode (applied at the next cycle boundary).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::ModeRequest")]
pub struct ModeRequest {
    /// Chosen by the client, echoed in [`ModeReply::request_seq`].
    pub seq: u64,
    /// Requested [`EstimatorMode`] as u32.
    pub mode: u32,
    /// Requested [`Association`] as u32 (`0` = keep current).
    pub association: u32,
    /// Prior map file for `prior-slam`; empty = none.
    pub prior_path: StaticString<PATH_CAPACITY>,
    /// Known map file for `localization`; empty = keep the current map.
    pub map_path: StaticString<PATH_CAPACITY>,
}

const _: () = assert!(size_of::<ModeRequest>() == 16 + 2 * 264);

impl ModeRequest {
    /// A request without file paths.
    pub fn new(seq: u64, mode: EstimatorMode, association: Association) -> Self {
        Self {
            seq,
            mode: mode.as_u32(),
            association: association.as_u32(),
            ..Self::default()
        }
    }

    /// Set `prior_path`; fails if longer than [`PATH_CAPACITY`] bytes or not ASCII
    /// (iceoryx2 `StaticString` holds ASCII only).
    pub fn with_prior_path(mut self, path: &str) -> Result<Self, ProtocolError> {
        self.prior_path = to_static(path, "prior_path")?;
        Ok(self)
    }

    /// Set `map_path`; same limits as [`Self::with_prior_path`].
    pub fn with_map_path(mut self, path: &str) -> Result<Self, ProtocolError> {
        self.map_path = to_static(path, "map_path")?;
        Ok(self)
    }

    pub fn mode(&self) -> Result<EstimatorMode, ProtocolError> {
        EstimatorMode::try_from(self.mode)
    }

    pub fn association(&self) -> Result<Association, ProtocolError> {
        Association::try_from(self.association)
    }
}

/// The estimator's answer to a [`ModeRequest`].
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::ModeReply")]
pub struct ModeReply {
    pub request_seq: u64,
    /// [`EstimatorMode`] before the request, as u32.
    pub previous_mode: u32,
    /// [`EstimatorMode`] after the request (= previous when rejected), as u32.
    pub new_mode: u32,
    /// Active [`Association`] after the request, as u32.
    pub association: u32,
    /// 1 = applied, 0 = rejected (see `reason`).
    pub accepted: u8,
    #[serde(skip)]
    pub _pad: [u8; 3],
    /// `Estimate::seq` of the first estimate produced in the new mode.
    pub first_estimate_seq: u64,
    /// Human-readable explanation (why rejected, or what was loaded).
    pub reason: StaticString<REASON_CAPACITY>,
}

const _: () = assert!(size_of::<ModeReply>() == 32 + 264);

impl ModeReply {
    pub fn is_accepted(&self) -> bool {
        self.accepted != 0
    }

    /// Set `reason`: non-ASCII characters (and NUL) become `?` (iceoryx2 strings are
    /// ASCII-only), truncated at [`REASON_CAPACITY`] bytes.
    pub fn set_reason(&mut self, reason: &str) {
        let ascii: Vec<u8> = reason
            .chars()
            .map(|c| {
                if c.is_ascii() && c != '\0' {
                    c as u8
                } else {
                    b'?'
                }
            })
            .take(REASON_CAPACITY)
            .collect();
        // Cannot fail: ASCII without NUL, within capacity.
        self.reason = StaticString::from_bytes(&ascii).unwrap_or_default();
    }
}

/// Text of a `StaticString`, lossy for invalid UTF-8 (it came from another process).
pub fn static_str<const N: usize>(s: &StaticString<N>) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(s.as_bytes_const())
}

fn to_static(s: &str, field: &'static str) -> Result<StaticString<PATH_CAPACITY>, ProtocolError> {
    if !s.is_ascii() || s.contains('\0') {
        return Err(ProtocolError::NotAscii { field });
    }
    StaticString::from_bytes(s.as_bytes()).map_err(|_| ProtocolError::TooLong {
        field,
        len: s.len(),
        max: PATH_CAPACITY,
    })
}
