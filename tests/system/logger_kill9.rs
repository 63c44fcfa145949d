//! `kill -9` of the logger mid-run. Flush policy: a chunk is closed and written after
//! `--flush-messages` messages (or `--flush-ms` of wall time, or `--flush-bytes`). With the
//! time and size limits out of reach,
//! the file must hold exactly the messages of the closed chunks: a whole number of
//! `--flush-messages` (so at most one chunk, `--flush-messages` messages, is lost), and they
//! are a gap-free prefix of every topic.

use super::recording_group::start;
use super::support::{Domain, read, wait_until};
use std::collections::BTreeMap;
use std::time::Duration;

const FLUSH_MESSAGES: usize = 300;

#[test]
fn kill_9_keeps_every_message_up_to_the_last_closed_chunk() {
    let _serial = super::support::exclusive();
    let domain = Domain::new("k9");
    let every = FLUSH_MESSAGES.to_string();
    let (mut logger, _estimator, _sensor, _robot, path) = start(
        &domain,
        "sim:loop",
        "slam",
        &[
            "--flush-messages",
            &every,
            "--flush-ms",
            "600000",
            "--flush-bytes",
            "4000000000",
        ],
    );
    // Let a few chunks be written, then kill it mid-run.
    wait_until("a few chunks on disk", Duration::from_secs(60), || {
        std::fs::metadata(&path).map_or(0, |m| m.len()) > 400_000
    });
    logger.kill9();

    let recording = read(&path);
    assert!(!recording.complete, "no summary after kill -9");
    let n = recording.messages.len();
    eprintln!(
        "recovered {n} messages from a {} byte file ({:?})",
        std::fs::metadata(&path).map_or(0, |m| m.len()),
        recording.truncated
    );
    assert!(n >= FLUSH_MESSAGES, "at least one chunk");
    assert_eq!(
        n % FLUSH_MESSAGES,
        0,
        "whole chunks, nothing of a chunk lost"
    );
    // A prefix of every raw topic: seqs contiguous from the first one recorded.
    let mut seqs: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    for m in &recording.messages {
        if let Some(seq) = m.value.get("seq").and_then(|s| s.as_u64())
            && m.topic.starts_with("/kalmap/")
            && !m.topic.starts_with("/kalmap/viz")
        {
            seqs.entry(m.topic.as_str()).or_default().push(seq);
        }
    }
    for (topic, s) in &seqs {
        assert!(
            s.windows(2).all(|w| w[1] == w[0] + 1),
            "{topic}: recorded seqs have a hole"
        );
    }
    assert!(seqs.contains_key("/kalmap/estimate"));
}
