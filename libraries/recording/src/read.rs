//! Reading recordings back (for tests, replay and evaluation).
//!
//! ```no_run
//! let rec = kalmap_recording::read_recording("runs/x.mcap")?;
//! for m in rec.messages.iter().filter(|m| m.topic == "/kalmap/estimate") {
//!     println!("{} {}", m.log_time, m.value["x_m"]);
//! }
//! # Ok::<(), kalmap_recording::ReadError>(())
//! ```
//!
//! Estimates come back whole: the logger leaves out a map equal to the previous estimate's
//! ([`crate::estimate_json`]) and the reader puts it back, one shared copy per map
//! ([`Recorded::landmarks`]; [`Recorded::decode`] and [`Recorded::into_value`] see it in
//! place). [`visit_recording`] hands the messages over one at a time.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use mcap::read::Options;
use serde::de::DeserializeOwned;
use serde::de::value::MapDeserializer;
use thiserror::Error;

use crate::topics::ESTIMATE_CHANNEL;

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
    /// The message; an estimate's without its `landmarks` (they are in [`Self::landmarks`]).
    pub value: serde_json::Value,
    /// An estimate's landmarks (the JSON array), restored where the logger left out a map
    /// equal to the previous estimate's: consecutive estimates with the same map share one
    /// copy. `None` on other topics (and for an estimate without a map before it in the file).
    pub landmarks: Option<Arc<serde_json::Value>>,
}

impl Recorded {
    /// Decode into a protocol type (e.g. `kalmap_protocol::Odometry`), bit-exact; an estimate
    /// gets its landmarks back.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        match (&self.value, &self.landmarks) {
            (serde_json::Value::Object(fields), Some(landmarks)) => {
                let fields = fields
                    .iter()
                    .map(|(k, v)| (k.as_str(), v))
                    .chain(std::iter::once((LANDMARKS, &**landmarks)));
                T::deserialize(MapDeserializer::<_, serde_json::Error>::new(fields))
            }
            _ => T::deserialize(&self.value),
        }
    }

    /// The message as the publisher sent it (an estimate with its landmarks in place).
    pub fn into_value(self) -> serde_json::Value {
        let mut value = self.value;
        if let (serde_json::Value::Object(fields), Some(landmarks)) = (&mut value, self.landmarks) {
            let landmarks = Arc::try_unwrap(landmarks).unwrap_or_else(|shared| (*shared).clone());
            fields.insert(LANDMARKS.to_owned(), landmarks);
        }
        value
    }
}

const LANDMARKS: &str = "landmarks";

/// Puts back the landmarks the logger left out of estimates (see
/// [`crate::estimate_json`]): an estimate without `landmarks` has the previous estimate's.
#[derive(Debug, Default)]
struct LandmarkRestorer {
    last: Option<Arc<serde_json::Value>>,
}

impl LandmarkRestorer {
    /// Takes an estimate's landmarks out of `value`, or gives the previous estimate's.
    fn restore(
        &mut self,
        topic: &str,
        value: &mut serde_json::Value,
    ) -> Option<Arc<serde_json::Value>> {
        if topic != ESTIMATE_CHANNEL {
            return None;
        }
        let serde_json::Value::Object(fields) = value else {
            return None;
        };
        if let Some(landmarks) = fields.remove(LANDMARKS) {
            self.last = Some(Arc::new(landmarks));
        }
        self.last.clone()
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

/// What a recording holds besides its messages (see [`visit_recording`]).
#[derive(Debug, Clone, Default)]
pub struct RecordingInfo {
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub complete: bool,
    pub truncated: Option<String>,
    /// From the summary's statistics (a finished file).
    pub message_count: Option<u64>,
}

/// The number of messages of a finished recording (its summary's statistics).
pub fn message_count(bytes: &[u8]) -> Option<u64> {
    let summary = mcap::Summary::read(bytes).ok().flatten()?;
    summary.stats.map(|s| s.message_count)
}

/// The bytes of a recording.
pub fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    Ok(std::fs::read(path)?)
}

/// Read every message of a recording, in file order, estimates with their landmarks in place
/// (a copy each: for long recordings, [`visit_recording`]). Fails on a truncated file; use
/// [`read_recording`] to salvage one.
pub fn read_messages(
    path: impl AsRef<Path>,
) -> Result<Vec<(String, u64, serde_json::Value)>, ReadError> {
    let bytes = read_file(path.as_ref())?;
    let mut restorer = LandmarkRestorer::default();
    let mut out = Vec::new();
    for (index, m) in mcap::MessageStream::new(&bytes)?.enumerate() {
        let m = recorded(&m?, index, &mut restorer)?;
        out.push((m.topic.clone(), m.log_time, m.into_value()));
    }
    Ok(out)
}

/// Read a recording, tolerating a missing end (a logger killed with `kill -9`): messages
/// up to the last flushed chunk are returned and `truncated` says why reading stopped.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, ReadError> {
    let mut messages = Vec::new();
    let info = visit_recording(path, |m| {
        messages.push(m);
        Ok::<(), ReadError>(())
    })?;
    Ok(Recording {
        messages,
        metadata: info.metadata,
        complete: info.complete,
        truncated: info.truncated,
    })
}

/// [`read_recording`] one message at a time: `visit` gets every message in file order and
/// keeps what it needs, so a long recording need not be held in memory as JSON.
pub fn visit_recording<E: From<ReadError>>(
    path: impl AsRef<Path>,
    visit: impl FnMut(Recorded) -> Result<(), E>,
) -> Result<RecordingInfo, E> {
    visit_bytes(&read_file(path.as_ref())?, visit)
}

/// [`visit_recording`] over the messages on `topics` only: the others are skipped without
/// decoding their JSON (a recording's viz channels are most of its bytes).
pub fn visit_topics<E: From<ReadError>>(
    path: impl AsRef<Path>,
    topics: &[&str],
    visit: impl FnMut(Recorded) -> Result<(), E>,
) -> Result<RecordingInfo, E> {
    visit_bytes_with(
        &read_file(path.as_ref())?,
        |topic| topics.contains(&topic),
        visit,
    )
}

/// [`visit_recording`] on a file already read.
pub fn visit_bytes<E: From<ReadError>>(
    bytes: &[u8],
    visit: impl FnMut(Recorded) -> Result<(), E>,
) -> Result<RecordingInfo, E> {
    visit_bytes_with(bytes, |_| true, visit)
}

/// [`visit_bytes`] over the messages whose topic `wanted` accepts.
fn visit_bytes_with<E: From<ReadError>>(
    bytes: &[u8],
    wanted: impl Fn(&str) -> bool,
    mut visit: impl FnMut(Recorded) -> Result<(), E>,
) -> Result<RecordingInfo, E> {
    let mut info = RecordingInfo::default();
    let summary = mcap::Summary::read(bytes).ok().flatten();
    if let Some(summary) = &summary {
        info.complete = true;
        info.message_count = summary.stats.as_ref().map(|s| s.message_count);
        for idx in &summary.metadata_indexes {
            let m = mcap::read::metadata(bytes, idx).map_err(ReadError::from)?;
            info.metadata.insert(m.name, m.metadata);
        }
    }
    let stream = mcap::MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(ReadError::from)?;
    let mut restorer = LandmarkRestorer::default();
    for (index, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                info.truncated = Some(e.to_string());
                break;
            }
        };
        if wanted(&m.channel.topic) {
            visit(recorded(&m, index, &mut restorer)?)?;
        }
    }
    Ok(info)
}

fn recorded(
    m: &mcap::Message,
    index: usize,
    restorer: &mut LandmarkRestorer,
) -> Result<Recorded, ReadError> {
    let mut value = serde_json::from_slice(&m.data).map_err(|source| ReadError::Json {
        topic: m.channel.topic.clone(),
        index,
        source,
    })?;
    let landmarks = restorer.restore(&m.channel.topic, &mut value);
    Ok(Recorded {
        topic: m.channel.topic.clone(),
        log_time: m.log_time,
        publish_time: m.publish_time,
        value,
        landmarks,
    })
}
