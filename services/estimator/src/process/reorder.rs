//! Puts the two input streams (odometry, scans) back into time-stamp order.
//!
//! Each stream is in order on its own, but they arrive interleaved arbitrarily. An input is
//! released once every live stream has reached its stamp (a watermark per stream), so the
//! filter sees exactly the order `kalmap eval` uses: by stamp, control before scan at equal
//! stamps, then by `seq`. A stream that has not advanced for `stall_timeout` (wall clock) while
//! the other has inputs waiting stops holding the other back; anything it sends later that is
//! older than what was already released is dropped and counted. An input stamped more than
//! `max_jump` after the newest stamp accepted on any stream is refused unless the next input
//! (of either stream) confirms the new time: one corrupt stamp cannot move the clock so far
//! that everything after it is "too old", while a real jump (a robot paused for a while) costs
//! one input.

use kalmap_ekf::Input;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Which stream an input came from (also its order at equal stamps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stream {
    Odometry = 0,
    Scan = 1,
}

/// Why an input was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// Older than an input already processed.
    TooLate,
    /// A `seq` not above the stream's last one.
    DuplicateSeq,
    /// Too far after the newest stamp accepted so far, not (yet) confirmed.
    StampJump,
    /// Before the run's start ([`ReorderBuffer::start_at`]): not part of the run, not an error.
    BeforeStart,
}

#[derive(Debug, Default, Clone, Copy)]
struct StreamMark {
    stamp_ns: Option<u64>,
    seq: Option<u64>,
    advanced_at: Option<Instant>,
}

#[derive(Debug)]
pub struct ReorderBuffer {
    pending: BTreeMap<(u64, Stream, u64), Input>,
    marks: [StreamMark; 2],
    released_ns: Option<u64>,
    first_input_at: Option<Instant>,
    stall_timeout: Duration,
    max_jump_ns: u64,
    /// The stamp of the last input refused as a jump: an input within `max_jump` after it
    /// confirms the new time.
    jump_candidate: Option<u64>,
    /// Inputs stamped before this are not part of the run.
    run_start_ns: Option<u64>,
    /// The newest control dropped before the run's start: the one in force at the start.
    control_before_start: Option<(u64, Input)>,
    pub dropped_too_late: u64,
    pub dropped_duplicate: u64,
    pub dropped_before_start: u64,
}

impl ReorderBuffer {
    pub fn new(stall_timeout: Duration, max_jump: Duration) -> Self {
        Self {
            max_jump_ns: u64::try_from(max_jump.as_nanos()).unwrap_or(u64::MAX),
            jump_candidate: None,
            run_start_ns: None,
            control_before_start: None,
            pending: BTreeMap::new(),
            marks: [StreamMark::default(); 2],
            released_ns: None,
            first_input_at: None,
            stall_timeout,
            dropped_too_late: 0,
            dropped_duplicate: 0,
            dropped_before_start: 0,
        }
    }

    /// Queues an input; refuses one that can no longer be processed in order.
    pub fn push(
        &mut self,
        stream: Stream,
        seq: u64,
        input: Input,
        now: Instant,
    ) -> Result<(), DropReason> {
        let stamp = input.stamp_ns();
        self.first_input_at.get_or_insert(now);
        let mark = &mut self.marks[stream as usize];
        // A seq that does not advance is a duplicate, unless time moves on: then the
        // publisher restarted and counts from zero again.
        let stamp_advances = mark.stamp_ns.is_none_or(|s| stamp > s);
        if mark.seq.is_some_and(|last| seq <= last) && !stamp_advances {
            self.dropped_duplicate += 1;
            return Err(DropReason::DuplicateSeq);
        }
        let newest = self.marks.iter().filter_map(|m| m.stamp_ns).max();
        if newest.is_some_and(|n| stamp > n.saturating_add(self.max_jump_ns)) {
            let confirmed = self
                .jump_candidate
                .is_some_and(|c| stamp >= c && stamp - c <= self.max_jump_ns);
            if !confirmed {
                self.jump_candidate = Some(stamp);
                return Err(DropReason::StampJump);
            }
        }
        self.jump_candidate = None;
        let mark = &mut self.marks[stream as usize];
        if self.released_ns.is_some_and(|r| stamp < r) {
            self.dropped_too_late += 1;
            mark.seq = Some(seq);
            return Err(DropReason::TooLate);
        }
        mark.seq = Some(seq);
        if mark.stamp_ns.is_none_or(|s| stamp >= s) {
            mark.stamp_ns = Some(stamp);
            mark.advanced_at = Some(now);
        }
        if self.run_start_ns.is_some_and(|start| stamp < start) {
            self.dropped_before_start += 1;
            self.keep_if_newest_control(input);
            return Err(DropReason::BeforeStart);
        }
        self.pending.insert((stamp, stream, seq), input);
        Ok(())
    }

    /// The run starts at `stamp_ns` (a dataset run's setup, as in `kalmap eval`): inputs
    /// before it, queued or still to come, are dropped and counted without being refused.
    /// Returns how many queued ones were dropped.
    pub fn start_at(&mut self, stamp_ns: u64) -> usize {
        self.run_start_ns = Some(stamp_ns);
        let keep = self.pending.split_off(&(stamp_ns, Stream::Odometry, 0));
        let before = std::mem::replace(&mut self.pending, keep);
        let dropped = before.len();
        self.dropped_before_start += dropped as u64;
        for input in before.into_values() {
            self.keep_if_newest_control(input);
        }
        dropped
    }

    /// Keeps `input`, dropped before the start, as the control in force there if it is the
    /// newest control so far and nothing has been released yet.
    fn keep_if_newest_control(&mut self, input: Input) {
        if self.released_ns.is_none()
            && matches!(input, Input::Control { .. })
            && self
                .control_before_start
                .as_ref()
                .is_none_or(|(t, _)| input.stamp_ns() >= *t)
        {
            self.control_before_start = Some((input.stamp_ns(), input));
        }
    }

    /// The control in force at the run's start, once: the newest one dropped before it. By
    /// the time an input at or after the start is released every earlier control has come
    /// (each stream is in order; a control later than that, after a stall, is not kept).
    pub fn take_control_before_start(&mut self) -> Option<Input> {
        self.control_before_start.take().map(|(_, input)| input)
    }

    /// A stream holds the others back unless it has stalled: it reported and has not advanced
    /// for `stall_timeout`, or it never reported and the first input came that long ago.
    fn holds(&self, mark: &StreamMark, now: Instant) -> bool {
        let since = |t: Instant| now.duration_since(t) < self.stall_timeout;
        match mark.advanced_at {
            Some(t) => since(t),
            None => self.first_input_at.is_none_or(since),
        }
    }

    /// The stamp up to which inputs may be released now (`u64::MAX`: everything).
    fn watermark(&self, now: Instant) -> Option<u64> {
        let mut limit = u64::MAX;
        for mark in self.marks.iter().filter(|m| self.holds(m, now)) {
            limit = limit.min(mark.stamp_ns?);
        }
        Some(limit)
    }

    /// The next input in order, if it may be processed now.
    pub fn pop_ready(&mut self, now: Instant) -> Option<(u64, Input)> {
        let limit = self.watermark(now)?;
        let (&key, _) = self.pending.iter().next()?;
        if key.0 > limit {
            return None;
        }
        let input = self.pending.remove(&key)?;
        self.released_ns = Some(key.0);
        Some((key.2, input))
    }

    /// When the first input arrived (wall clock).
    pub fn first_input_at(&self) -> Option<Instant> {
        self.first_input_at
    }

    /// The oldest queued stamp.
    pub fn first_stamp(&self) -> Option<u64> {
        self.pending.keys().next().map(|k| k.0)
    }

    /// Drops queued inputs older than `stamp_ns`; returns how many.
    pub fn drop_before(&mut self, stamp_ns: u64) -> usize {
        let keep = self.pending.split_off(&(stamp_ns, Stream::Odometry, 0));
        let dropped = self.pending.len();
        self.pending = keep;
        self.released_ns = Some(stamp_ns);
        dropped
    }

    /// The newest queued control stamped before `stamp_ns`: the one in force there.
    pub fn newest_control_before(&self, stamp_ns: u64) -> Option<nalgebra::Vector2<f64>> {
        self.pending
            .range(..(stamp_ns, Stream::Odometry, 0))
            .rev()
            .find_map(|(_, input)| match input {
                Input::Control { control, .. } => Some(*control),
                Input::Scan { .. } => None,
            })
    }

    /// The newest queued stamp.
    pub fn last_stamp(&self) -> Option<u64> {
        self.pending.keys().next_back().map(|k| k.0)
    }

    /// The queued inputs, in the order they will be released.
    pub fn queued(&self) -> impl Iterator<Item = &Input> {
        self.pending.values()
    }

    #[allow(dead_code)]
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn control(stamp_ns: u64) -> Input {
        Input::Control {
            stamp_ns,
            control: Vector2::zeros(),
        }
    }
    fn scan(stamp_ns: u64) -> Input {
        Input::Scan {
            stamp_ns,
            observations: Vec::new(),
        }
    }

    #[test]
    fn releases_in_stamp_order_once_both_streams_reach_it() {
        let now = Instant::now();
        let mut b = ReorderBuffer::new(Duration::from_secs(1), Duration::from_secs(60));
        b.push(Stream::Odometry, 0, control(10), now)
            .expect("queued");
        b.push(Stream::Odometry, 1, control(20), now)
            .expect("queued");
        assert_eq!(
            b.pop_ready(now),
            None,
            "the scan stream has not reported yet"
        );
        b.push(Stream::Scan, 0, scan(10), now).expect("queued");
        assert_eq!(
            b.pop_ready(now),
            Some((0, control(10))),
            "control first at equal stamps"
        );
        assert_eq!(b.pop_ready(now), Some((0, scan(10))));
        assert_eq!(
            b.pop_ready(now),
            None,
            "control 20 waits for the scan stream"
        );
        b.push(Stream::Scan, 1, scan(20), now).expect("queued");
        assert_eq!(b.pop_ready(now), Some((1, control(20))));
        assert_eq!(b.pop_ready(now), Some((1, scan(20))));
    }

    #[test]
    fn inputs_before_the_run_start_are_dropped_queued_or_late_and_not_refused() {
        let now = Instant::now();
        let mut b = ReorderBuffer::new(Duration::from_secs(1), Duration::from_secs(60));
        b.push(Stream::Odometry, 0, control(10), now)
            .expect("queued");
        assert_eq!(b.start_at(25), 1);
        assert_eq!(
            b.push(Stream::Odometry, 1, control(20), now),
            Err(DropReason::BeforeStart)
        );
        b.push(Stream::Odometry, 2, control(25), now)
            .expect("at the start");
        assert_eq!(
            b.push(Stream::Scan, 0, scan(22), now),
            Err(DropReason::BeforeStart)
        );
        b.push(Stream::Scan, 1, scan(30), now).expect("queued");
        assert_eq!(b.pop_ready(now), Some((2, control(25))));
        assert_eq!(
            (
                b.dropped_before_start,
                b.dropped_too_late,
                b.dropped_duplicate
            ),
            (3, 0, 0)
        );
        // The newest control before the start is the one in force at it, taken once.
        assert_eq!(b.take_control_before_start(), Some(control(20)));
        assert_eq!(b.take_control_before_start(), None);
    }

    #[test]
    fn the_newest_control_before_a_stamp_is_the_one_in_force_there() {
        let now = Instant::now();
        let mut b = ReorderBuffer::new(Duration::from_secs(1), Duration::from_secs(60));
        let held = |stamp_ns, v| Input::Control {
            stamp_ns,
            control: Vector2::new(v, 0.0),
        };
        b.push(Stream::Odometry, 0, held(10, 1.0), now)
            .expect("queued");
        b.push(Stream::Odometry, 1, held(20, 2.0), now)
            .expect("queued");
        b.push(Stream::Scan, 0, scan(25), now).expect("queued");
        b.push(Stream::Odometry, 2, held(30, 3.0), now)
            .expect("queued");
        assert_eq!(b.newest_control_before(10), None);
        assert_eq!(b.newest_control_before(21), Some(Vector2::new(2.0, 0.0)));
        assert_eq!(b.newest_control_before(30), Some(Vector2::new(2.0, 0.0)));
    }

    #[test]
    fn one_corrupt_stamp_cannot_move_the_clock_but_a_confirmed_jump_does() {
        let now = Instant::now();
        let s = 1_000_000_000;
        let mut b = ReorderBuffer::new(Duration::from_secs(1), Duration::from_secs(60));
        b.push(Stream::Odometry, 0, control(10 * s), now)
            .expect("queued");
        b.push(Stream::Scan, 0, scan(10 * s), now).expect("queued");
        assert_eq!(
            b.push(Stream::Odometry, 1, control(u64::MAX), now),
            Err(DropReason::StampJump)
        );
        // The next inputs are at the old time: the corrupt one was alone.
        b.push(Stream::Odometry, 2, control(11 * s), now)
            .expect("queued");
        b.push(Stream::Scan, 1, scan(11 * s), now).expect("queued");
        let released: Vec<_> = std::iter::from_fn(|| b.pop_ready(now)).collect();
        assert_eq!(released.len(), 4, "{released:?}");
        // A real jump (a robot paused for two minutes): the first input after it is refused,
        // the second confirms it, from the other stream too.
        assert_eq!(
            b.push(Stream::Odometry, 3, control(131 * s), now),
            Err(DropReason::StampJump)
        );
        b.push(Stream::Scan, 2, scan(131 * s), now)
            .expect("confirmed");
        b.push(Stream::Odometry, 4, control(132 * s), now)
            .expect("queued");
        b.push(Stream::Scan, 3, scan(132 * s), now).expect("queued");
        let after: Vec<_> = std::iter::from_fn(|| b.pop_ready(now)).collect();
        assert_eq!(
            after,
            vec![
                (2, scan(131 * s)),
                (4, control(132 * s)),
                (3, scan(132 * s))
            ]
        );
    }

    #[test]
    fn a_stalled_stream_stops_holding_and_late_inputs_are_dropped() {
        let t0 = Instant::now();
        let mut b = ReorderBuffer::new(Duration::from_millis(100), Duration::from_secs(60));
        b.push(Stream::Scan, 0, scan(5), t0).expect("queued");
        b.push(Stream::Odometry, 0, control(5), t0).expect("queued");
        assert_eq!(b.pop_ready(t0), Some((0, control(5))));
        assert_eq!(b.pop_ready(t0), Some((0, scan(5))));
        let later = t0 + Duration::from_millis(150);
        b.push(Stream::Odometry, 1, control(30), later)
            .expect("queued");
        assert_eq!(
            b.pop_ready(later),
            Some((1, control(30))),
            "the scan stream stalled"
        );
        assert_eq!(
            b.push(Stream::Scan, 1, scan(20), later),
            Err(DropReason::TooLate)
        );
        assert_eq!(
            b.push(Stream::Odometry, 1, control(30), later),
            Err(DropReason::DuplicateSeq)
        );
        assert!(
            b.push(Stream::Odometry, 0, control(40), later).is_ok(),
            "a restarted publisher counts from 0 again"
        );
        assert_eq!((b.dropped_too_late, b.dropped_duplicate), (1, 1));
    }
}
