//! JSON form of a `kalmap/state` sample (header + documented slice layout).

use kalmap_protocol::{StateHeader, state_dim, state_len};
use serde::Serialize;

/// Serialized form of one state sample (see `kalmap_protocol::messages::state`).
#[derive(Debug, Serialize)]
pub struct StateJson<'a> {
    pub stamp_ns: u64,
    pub seq: u64,
    pub mode: u32,
    pub n_landmarks: u32,
    pub input_seq: u64,
    pub estimator_instance: u64,
    pub association: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landmark_ids: Option<Vec<u64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub covariance: Option<&'a [f64]>,
    /// The whole slice, only when its length does not match `n_landmarks`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw: Option<&'a [f64]>,
}

impl<'a> StateJson<'a> {
    /// Split `payload` by the layout; a malformed slice is kept verbatim in `raw`.
    pub fn new(h: &StateHeader, payload: &'a [f64]) -> Self {
        let n = h.n_landmarks as usize;
        let mut s = Self {
            stamp_ns: h.stamp_ns,
            seq: h.seq,
            mode: h.mode,
            n_landmarks: h.n_landmarks,
            input_seq: h.input_seq,
            estimator_instance: h.estimator_instance,
            association: h.association,
            landmark_ids: None,
            mean: None,
            covariance: None,
            raw: None,
        };
        if payload.len() == state_len(n) {
            let d = state_dim(n);
            let (ids, rest) = payload.split_at(n);
            let (mean, cov) = rest.split_at(d);
            // Ids travel as f64 (exact below 2^53); negative/NaN would be a publisher bug.
            s.landmark_ids = Some(ids.iter().map(|v| *v as u64).collect());
            s.mean = Some(mean);
            s.covariance = Some(cov);
        } else {
            s.raw = Some(payload);
        }
        s
    }
}
