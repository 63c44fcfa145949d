//! `kill -9` of the logger mid-run. Flush policy: a chunk is closed and written after
//! `--flush-messages` messages (or `--flush-ms` of wall time, or `--flush-bytes`). With the
//! time and size limits out of reach, the file must hold exactly the messages of the closed
//! chunks: a whole number of `--flush-messages`, a gap-free prefix of every topic, and fewer
//! than `--flush-messages` short of what the logger had received (its progress reports say
//! how many; the robot is paused first so that number is final when the logger dies).

use super::recording_group::start;
use super::support::{Tap, TestDomain, read, wait_until};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

const FLUSH_MESSAGES: usize = 300;

#[test]
fn kill_9_keeps_every_message_up_to_the_last_closed_chunk() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("k9");
    let every = FLUSH_MESSAGES.to_string();
    let (mut logger, _estimator, _sensor, robot, path) = start(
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
    let mut progress = ProgressProbe::new(&domain);
    // Let a few chunks be written, then pause the producers until the logger has taken
    // everything, and kill it mid-run.
    wait_until("a few chunks on disk", Duration::from_secs(60), || {
        std::fs::metadata(&path).map_or(0, |m| m.len()) > 400_000
    });
    robot.signal(libc::SIGSTOP);
    let received = progress.settled(Duration::from_millis(1500), Duration::from_secs(20));
    logger.kill9();
    robot.signal(libc::SIGCONT);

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
    let lost = received - n as u64;
    eprintln!("the logger had received {received}: {lost} lost with the open chunk");
    assert!(
        received >= n as u64 && lost < FLUSH_MESSAGES as u64,
        "received {received}, recovered {n}: at most the open chunk may be lost"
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

/// The logger's progress reports: how many messages it has recorded.
struct ProgressProbe {
    tap: Tap<kalmap_protocol::Progress>,
    written: u64,
}

impl ProgressProbe {
    fn new(domain: &TestDomain) -> Self {
        Self {
            tap: Tap::new(
                domain,
                "progress-probe",
                kalmap_protocol::services::progress_service,
            ),
            written: 0,
        }
    }

    fn poll(&mut self) -> u64 {
        let written = &mut self.written;
        self.tap
            .drain(|p| *written = (*written).max(p.messages_written));
        self.written
    }

    /// The count once it has not changed for `quiet` (panics after `timeout`).
    fn settled(&mut self, quiet: Duration, timeout: Duration) -> u64 {
        let started = Instant::now();
        let (mut last, mut since) = (self.poll(), Instant::now());
        while started.elapsed() < timeout {
            std::thread::sleep(Duration::from_millis(50));
            let now = self.poll();
            if now != last {
                (last, since) = (now, Instant::now());
            } else if since.elapsed() >= quiet && now > 0 {
                return now;
            }
        }
        panic!("the logger's progress did not settle in {timeout:?} (last {last})");
    }
}
