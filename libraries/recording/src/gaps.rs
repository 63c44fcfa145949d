//! Counting lost messages from `seq` gaps, per topic and per publisher.
//!
//! Each publisher numbers its messages from 0. Gaps are only counted between two messages
//! of the same publisher (a late start or a restarted publisher is not a loss); a `seq`
//! that goes backwards on the same publisher is counted as a reset.

use std::collections::{BTreeMap, HashMap};

/// Per-topic counters.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct TopicCounts {
    pub messages: u64,
    /// Messages missing between consecutive samples of one publisher.
    pub missing: u64,
    /// Number of gap events (one event may miss many messages).
    pub gap_events: u64,
    /// `seq` went backwards or repeated on one publisher.
    pub resets: u64,
    /// Distinct publishers seen.
    pub publishers: u64,
}

/// Tracks the last `seq` per (topic, publisher).
#[derive(Debug, Default)]
pub struct SeqTracker {
    last: HashMap<(&'static str, u128), u64>,
    counts: BTreeMap<&'static str, TopicCounts>,
}

/// What one observation of a `seq` meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    InOrder,
    FirstFromPublisher,
    Gap { missing: u64 },
    Reset,
}

impl SeqTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// Record that `publisher` sent `seq` on `topic`.
    pub fn observe(&mut self, topic: &'static str, publisher: u128, seq: u64) -> SeqEvent {
        let c = self.counts.entry(topic).or_default();
        c.messages += 1;
        match self.last.insert((topic, publisher), seq) {
            None => {
                c.publishers += 1;
                SeqEvent::FirstFromPublisher
            }
            Some(prev) if seq == prev.wrapping_add(1) => SeqEvent::InOrder,
            Some(prev) if seq > prev => {
                let missing = seq - prev - 1;
                c.missing += missing;
                c.gap_events += 1;
                SeqEvent::Gap { missing }
            }
            Some(_) => {
                c.resets += 1;
                SeqEvent::Reset
            }
        }
    }

    /// Counters per topic (topics never seen are absent).
    pub fn counts(&self) -> &BTreeMap<&'static str, TopicCounts> {
        &self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_gaps_per_publisher() {
        let mut t = SeqTracker::new();
        assert_eq!(t.observe("a", 1, 5), SeqEvent::FirstFromPublisher);
        assert_eq!(t.observe("a", 1, 6), SeqEvent::InOrder);
        assert_eq!(t.observe("a", 1, 9), SeqEvent::Gap { missing: 2 });
        assert_eq!(t.observe("a", 2, 0), SeqEvent::FirstFromPublisher);
        assert_eq!(t.observe("a", 1, 10), SeqEvent::InOrder);
        assert_eq!(t.observe("a", 1, 3), SeqEvent::Reset);
        assert_eq!(t.observe("b", 1, 0), SeqEvent::FirstFromPublisher);
        let a = t.counts()["a"];
        assert_eq!(
            (a.messages, a.missing, a.gap_events, a.resets, a.publishers),
            (6, 2, 1, 1, 2)
        );
        assert_eq!(t.counts()["b"].missing, 0);
    }
}
