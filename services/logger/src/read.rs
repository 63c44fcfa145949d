//! Reading recordings back (for tests, replay and evaluation).
//!
//! ```no_run
//! let rec = kalmap_logger::read_recording("runs/x.mcap")?;
//! for m in rec.messages.iter().filter(|m| m.topic == "/kalmap/estimate") {
//!     println!("{} {}", m.log_time, m.value["x_m"]);
//! }
//! # Ok::<(), kalmap_logger::ReadError>(())
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use mcap::read::Options;
use serde::de::DeserializeOwned;
use thiserror::Error;

/// Why a recording could not be read. The caller names the file (every `kalmap` command adds
/// "reading FILE"); each variant's cause is its `source`, not repeated in its message.
#[derive(Debug, Error)]
pub enum ReadError {
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    #[error("message {index} on {topic} is not JSON")]
    Json {
        topic: String,
        index: usize,
        source: serde_json::Error,
    },
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// MCAP channel topic, e.g. `/kalmap/estimate`.
    pub topic: String,
    /// ns; equals the message's `stamp_ns`.
    pub log_time: u64,
    pub publish_time: u64,
    pub value: serde_json::Value,
}

impl Recorded {
    /// Decode into a protocol type (e.g. `kalmap_protocol::Odometry`), bit-exact.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        T::deserialize(&self.value)
    }
}

/// A recording, complete or not.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// In file order (per topic that is publish order).
    pub messages: Vec<Recorded>,
    /// Metadata records by name (e.g. `kalmap.seq_gaps`, `kalmap.run`); only from the
    /// summary, so empty for a truncated file.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Whether the file has a summary (cleanly finished).
    pub complete: bool,
    /// Why reading stopped early (truncated file), if it did.
    pub truncated: Option<String>,
}

/// Read every message of a recording, in file order. Fails on a truncated file; use
/// [`read_recording`] to salvage one.
pub fn read_messages(
    path: impl AsRef<Path>,
) -> Result<Vec<(String, u64, serde_json::Value)>, ReadError> {
    let bytes = read_file(path.as_ref())?;
    let mut out = Vec::new();
    for (index, m) in mcap::MessageStream::new(&bytes)?.enumerate() {
        let m = m?;
        let value = serde_json::from_slice(&m.data).map_err(|source| ReadError::Json {
            topic: m.channel.topic.clone(),
            index,
            source,
        })?;
        out.push((m.channel.topic.clone(), m.log_time, value));
    }
    Ok(out)
}

/// Read a recording, tolerating a missing end (a logger killed with `kill -9`): messages
/// up to the last flushed chunk are returned and `truncated` says why reading stopped.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, ReadError> {
    let bytes = read_file(path.as_ref())?;
    let mut rec = Recording::default();
    let summary = mcap::Summary::read(&bytes).ok().flatten();
    if let Some(summary) = &summary {
        rec.complete = true;
        for idx in &summary.metadata_indexes {
            let m = mcap::read::metadata(&bytes, idx)?;
            rec.metadata.insert(m.name, m.metadata);
        }
    }
    let stream = mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())?;
    for (index, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                rec.truncated = Some(e.to_string());
                break;
            }
        };
        let value = serde_json::from_slice(&m.data).map_err(|source| ReadError::Json {
            topic: m.channel.topic.clone(),
            index,
            source,
        })?;
        rec.messages.push(Recorded {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            value,
        });
    }
    Ok(rec)
}

fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    Ok(std::fs::read(path)?)
}
