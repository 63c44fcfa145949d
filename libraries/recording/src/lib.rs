//! kalmap recordings: every kalmap topic in an MCAP file, written (`kalmap-logger`) and read
//! back (`kalmap eval --dataset mcap:`, `kalmap plot`, `kalmap replay`, the tests).
//!
//! * [`topics`]: the recorded topics (iceoryx2 service ↔ MCAP channel ↔ JSON schema).
//! * [`schema`]: JSON Schemas (draft-07) of the recorded messages.
//! * [`recorder`]: the MCAP writer with the flush policy and seq-gap bookkeeping.
//! * [`estimate_json`]: an estimate as recorded (its landmarks only when they changed).
//! * [`gaps`]: per-publisher `seq` gap counting.
//! * [`state_json`]: JSON form of the `[f64]` state slice.
//! * [`read`]: reading a recording back (complete or truncated by `kill -9`).
//! * [`viz`]: Foxglove visualization channels derived from estimates and ground truth.
//! * [`ellipse`]: 95 % ellipses of 2×2 covariances (scene and `kalmap plot`).

pub mod ellipse;
pub mod estimate_json;
pub mod gaps;
pub mod read;
pub mod recorder;
pub mod schema;
pub mod state_json;
pub mod topics;
pub mod viz;

pub use read::{
    ReadError, Recorded, Recording, RecordingInfo, read_messages, read_recording, visit_bytes,
    visit_recording, visit_topics,
};
pub use recorder::{FlushPolicy, RecordError, Recorder};
