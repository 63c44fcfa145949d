//! How far a recording consumer (a logger) has got, so a producer running at `--rate max` can
//! wait for it instead of overflowing its buffers.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("kalmap::Progress")]
pub struct Progress {
    /// Stamp of the newest estimate the consumer has recorded.
    pub stamp_ns: u64,
    pub seq: u64,
    /// Random per consumer process, so several loggers are told apart.
    pub consumer_id: u64,
    /// Messages the consumer has recorded so far (flushed to disk or not), every channel.
    pub messages_written: u64,
}

const _: () = assert!(size_of::<Progress>() == 32);
