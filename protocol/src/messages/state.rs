//! Full filter state on a dynamic `[f64]` slice service (`kalmap/state`).
//!
//! Payload layout for `n` landmarks, `d = 3 + 2n`:
//!
//! ```text
//! [0, n)              landmark ids as f64 (exact for ids < 2^53), in state order
//! [n, n + d)          mean: x_m, y_m, theta_rad, then (x_m, y_m) per landmark
//! [n + d, n + d + d²) covariance, row-major d x d over the mean's order
//! ```
//! Total length: [`state_len`]`(n) = n + d + d²`.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// User header in front of every state slice.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::StateHeader")]
pub struct StateHeader {
    pub stamp_ns: u64,
    pub seq: u64,
    /// [`crate::EstimatorMode`] as u32.
    pub mode: u32,
    /// Number of landmarks `n` described by the payload.
    pub n_landmarks: u32,
    /// `seq` of the input that produced this state.
    pub input_seq: u64,
    /// Same value as [`crate::Estimate::estimator_instance`].
    pub estimator_instance: u64,
    /// Active [`crate::Association`] as u32.
    pub association: u32,
    #[serde(skip)]
    pub _pad: u32,
}

const _: () = assert!(size_of::<StateHeader>() == 48);

/// State dimension `d = 3 + 2n`.
pub const fn state_dim(n_landmarks: usize) -> usize {
    3 + 2 * n_landmarks
}

/// Slice length (in f64 elements) for `n` landmarks: `n + d + d²`.
pub const fn state_len(n_landmarks: usize) -> usize {
    let d = state_dim(n_landmarks);
    n_landmarks + d + d * d
}

/// Inverse of [`state_len`]: the landmark count for a slice length, if it is valid.
pub fn state_n_landmarks(len: usize) -> Option<usize> {
    // len grows strictly with n, so a short search from the square-root estimate is exact.
    let guess = ((len as f64).sqrt() as usize).saturating_sub(3) / 2;
    (guess.saturating_sub(2)..=guess + 2).find(|&n| state_len(n) == len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths() {
        assert_eq!(state_len(0), 3 + 9);
        assert_eq!(state_len(1), 1 + 5 + 25);
        for n in 0..3000 {
            assert_eq!(state_n_landmarks(state_len(n)), Some(n));
        }
        assert_eq!(state_n_landmarks(13), None);
    }
}
