//! The MCAP side of the logger: channels, JSON messages, flush policy, final metadata.
//!
//! Flush policy: messages go into zstd-compressed chunks; a chunk is closed and written to
//! the OS (`Writer::flush`) after [`FlushPolicy::every_messages`] messages,
//! [`FlushPolicy::every`] of wall time, or [`FlushPolicy::chunk_bytes`] of uncompressed
//! data, whichever comes first. A `kill -9` therefore loses at most the open chunk (fewer
//! than `every_messages` messages), and [`crate::read`] recovers everything before it. A clean stop
//! writes a `kalmap.seq_gaps` metadata record, the summary and the indexes.
//!
//! Besides the raw topics the file has the visualization channels of [`crate::viz`]
//! (Foxglove schemas); their messages count towards the flush policy like any other.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::Serialize;
use thiserror::Error;

use crate::estimate_json::{EstimateJson, LandmarkChanges};
use crate::gaps::{SeqEvent, SeqTracker, TopicCounts};
use crate::schema;
use crate::topics::{self, Topic};
use crate::viz::{self, VizMessage};

/// Name of the metadata record with per-topic seq-gap counts (written at the end).
pub const GAPS_METADATA: &str = "kalmap.seq_gaps";
/// Name of the metadata record describing the run (written at the start).
pub const RUN_METADATA: &str = "kalmap.run";
/// The run metadata key holding the text of the group's `--dataset-config` file (so a
/// recording re-estimates with it).
pub const DATASET_CONFIG_KEY: &str = "dataset_config";

/// zstd level of the chunks: 1 compresses the JSON messages about as well as the default (3)
/// at a fraction of its CPU time.
const COMPRESSION_LEVEL: u32 = 1;

/// When the open chunk is written out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlushPolicy {
    pub every_messages: u64,
    pub every: Duration,
    /// Uncompressed bytes after which the MCAP writer closes a chunk by itself.
    pub chunk_bytes: u64,
}

impl Default for FlushPolicy {
    fn default() -> Self {
        Self {
            every_messages: 500,
            every: Duration::from_secs(1),
            chunk_bytes: mcap::WriteOptions::DEFAULT_CHUNK_SIZE,
        }
    }
}

#[derive(Debug, Error)]
pub enum RecordError {
    #[error("creating {path}: {reason}")]
    Create {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    #[error("serializing a {topic} message: {reason}")]
    Json {
        topic: &'static str,
        reason: serde_json::Error,
    },
    #[error("unknown topic {0}")]
    UnknownTopic(String),
}

/// Writes kalmap messages to one MCAP file.
pub struct Recorder {
    writer: Writer<BufWriter<File>>,
    channels: HashMap<&'static str, u16>,
    seqs: SeqTracker,
    policy: FlushPolicy,
    unflushed: u64,
    /// Messages handed to the writer so far (every channel).
    written: u64,
    last_flush: Instant,
    buf: Vec<u8>,
    newest_stamp: HashMap<&'static str, u64>,
    /// MCAP sequence per visualization channel.
    viz_seq: HashMap<&'static str, u32>,
    /// The map of the last recorded estimate (estimates carry it only when it changed).
    landmarks: LandmarkChanges,
}

impl Recorder {
    /// Create `path` (parent directories too), register all topics and write the run
    /// metadata record.
    pub fn create(
        path: &Path,
        policy: FlushPolicy,
        run: BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let create_err = |reason| RecordError::Create {
            path: path.to_owned(),
            reason,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(create_err)?;
        }
        let file = File::create(path).map_err(create_err)?;
        let mut writer = WriteOptions::new()
            .profile("")
            .library(concat!("kalmap-logger/", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            // Fast and in this thread: zstd's worker threads (one per core by default) and
            // its default level took most of the logger's CPU at --rate max, on cores the
            // rest of the group needs.
            .compression_level(COMPRESSION_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(policy.chunk_bytes))
            .create(BufWriter::new(file))?;
        let mut channels = HashMap::new();
        for t in topics::ALL {
            let schema_text = schema::for_topic(&t).to_string();
            let schema_id =
                writer.add_schema(t.schema_name, "jsonschema", schema_text.as_bytes())?;
            let meta = BTreeMap::from([("iceoryx2_service".to_owned(), t.service.to_owned())]);
            let id = writer.add_channel(schema_id, t.channel, "json", &meta)?;
            channels.insert(t.channel, id);
        }
        for t in viz::topics::ALL {
            let schema_id = writer.add_schema(t.schema_name, "jsonschema", t.schema.as_bytes())?;
            let id = writer.add_channel(schema_id, t.channel, "json", &BTreeMap::new())?;
            channels.insert(t.channel, id);
        }
        writer.write_metadata(&Metadata {
            name: RUN_METADATA.to_owned(),
            metadata: run,
        })?;
        writer.flush()?;
        Ok(Self {
            writer,
            channels,
            seqs: SeqTracker::new(),
            newest_stamp: HashMap::new(),
            viz_seq: HashMap::new(),
            landmarks: LandmarkChanges::default(),
            policy,
            unflushed: 0,
            written: 0,
            last_flush: Instant::now(),
            buf: Vec::with_capacity(64 * 1024),
        })
    }

    /// Record one message. `log_time = publish_time = stamp_ns` (sim clock);
    /// `publisher` is the iceoryx2 publisher id (for gap tracking).
    pub fn record<T: Serialize>(
        &mut self,
        topic: &Topic,
        publisher: u128,
        seq: u64,
        stamp_ns: u64,
        msg: &T,
    ) -> Result<SeqEvent, RecordError> {
        let channel_id = *self
            .channels
            .get(topic.channel)
            .ok_or_else(|| RecordError::UnknownTopic(topic.channel.to_owned()))?;
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|reason| RecordError::Json {
            topic: topic.channel,
            reason,
        })?;
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                // MCAP's sequence is u32; the full seq is in the JSON.
                sequence: seq as u32,
                log_time: stamp_ns,
                publish_time: stamp_ns,
            },
            &self.buf,
        )?;
        let newest = self.newest_stamp.entry(topic.channel).or_insert(stamp_ns);
        *newest = (*newest).max(stamp_ns);
        let event = self.seqs.observe(topic.channel, publisher, seq);
        match event {
            SeqEvent::Gap { missing } => {
                tracing::warn!(topic = topic.channel, seq, missing, "seq gap")
            }
            SeqEvent::Reset => tracing::info!(topic = topic.channel, seq, "seq reset"),
            SeqEvent::FirstFromPublisher => {
                tracing::info!(topic = topic.channel, seq, "new publisher")
            }
            SeqEvent::InOrder => {}
        }
        self.unflushed += 1;
        self.written += 1;
        if self.unflushed >= self.policy.every_messages {
            self.flush()?;
        }
        Ok(event)
    }

    /// Record one estimate on `/kalmap/estimate`, its landmarks only if they differ from the
    /// previous estimate's (see [`crate::estimate_json`]).
    pub fn record_estimate(
        &mut self,
        publisher: u128,
        e: &kalmap_protocol::Estimate,
    ) -> Result<SeqEvent, RecordError> {
        let with_landmarks = self.landmarks.changed(&e.landmarks);
        let json = EstimateJson::new(e, with_landmarks);
        self.record(&topics::ESTIMATE, publisher, e.seq, e.stamp_ns, &json)
    }

    /// (estimates recorded with their landmarks, estimates that repeated the previous map).
    pub fn landmark_counts(&self) -> (u64, u64) {
        self.landmarks.counts()
    }

    /// Record one derived visualization message (`log_time = publish_time = stamp_ns`).
    pub fn record_viz(&mut self, msg: &VizMessage) -> Result<(), RecordError> {
        let channel_id = *self
            .channels
            .get(msg.topic.channel)
            .ok_or_else(|| RecordError::UnknownTopic(msg.topic.channel.to_owned()))?;
        let seq = self.viz_seq.entry(msg.topic.channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence: *seq,
                log_time: msg.stamp_ns,
                publish_time: msg.stamp_ns,
            },
            &msg.json,
        )?;
        self.unflushed += 1;
        self.written += 1;
        if self.unflushed >= self.policy.every_messages {
            self.flush()?;
        }
        Ok(())
    }

    /// Messages recorded so far, flushed or not (every channel).
    pub fn messages_written(&self) -> u64 {
        self.written
    }

    /// The newest stamp recorded on a channel (e.g. `/kalmap/estimate`).
    pub fn newest_stamp(&self, channel: &str) -> Option<u64> {
        self.newest_stamp.get(channel).copied()
    }

    /// Flush if the time limit of the policy has passed (call on a timer).
    pub fn flush_if_due(&mut self) -> Result<(), RecordError> {
        if self.unflushed > 0 && self.last_flush.elapsed() >= self.policy.every {
            self.flush()?;
        }
        Ok(())
    }

    /// Close the open chunk and hand it to the OS.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush()?;
        self.unflushed = 0;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Counters per topic so far.
    pub fn counts(&self) -> &BTreeMap<&'static str, TopicCounts> {
        self.seqs.counts()
    }

    /// Write the gap metadata, summary and indexes. Must be called for a complete file.
    pub fn finish(mut self) -> Result<BTreeMap<&'static str, TopicCounts>, RecordError> {
        let counts = self.seqs.counts().clone();
        let mut meta = BTreeMap::new();
        for t in topics::ALL {
            let c = counts.get(t.channel).copied().unwrap_or_default();
            meta.insert(format!("{}.messages", t.channel), c.messages.to_string());
            meta.insert(format!("{}.missing", t.channel), c.missing.to_string());
            meta.insert(
                format!("{}.gap_events", t.channel),
                c.gap_events.to_string(),
            );
            meta.insert(format!("{}.resets", t.channel), c.resets.to_string());
            meta.insert(
                format!("{}.publishers", t.channel),
                c.publishers.to_string(),
            );
        }
        self.writer.write_metadata(&Metadata {
            name: GAPS_METADATA.to_owned(),
            metadata: meta,
        })?;
        self.writer.finish()?;
        // Dropping the writer after finish() only flushes the BufWriter.
        Ok(counts)
    }
}
