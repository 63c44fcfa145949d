//! Counting refusals per reason, with rate-limited warnings.

use kalmap_protocol::{Rejection, RejectionCounts};
use std::time::{Duration, Instant};

/// At most one warning per reason per this long; the next one says how many were not logged.
const LOG_EVERY: Duration = Duration::from_secs(1);

#[derive(Debug, Default)]
pub struct Rejections {
    counts: RejectionCounts,
    /// Whole input messages refused (observations dropped from a used scan do not count).
    pub messages: u64,
    /// Per reason (index in `Rejection::ALL`): when it was last logged and how many since.
    logged: Vec<(Option<Instant>, u64)>,
}

impl Rejections {
    pub fn counts(&self) -> &RejectionCounts {
        &self.counts
    }

    /// Counts `reason` and logs it unless it was logged less than [`LOG_EVERY`] ago.
    pub fn refuse(&mut self, reason: Rejection, what: &str, seq: u64, detail: &str) {
        self.counts.add(reason);
        if self.logged.is_empty() {
            self.logged = vec![(None, 0); Rejection::ALL.len()];
        }
        let slot = Rejection::ALL.iter().position(|r| *r == reason);
        let Some(entry) = slot.and_then(|i| self.logged.get_mut(i)) else {
            return;
        };
        let now = Instant::now();
        if entry.0.is_some_and(|t| now.duration_since(t) < LOG_EVERY) {
            entry.1 += 1;
            return;
        }
        let suppressed = std::mem::take(&mut entry.1);
        entry.0 = Some(now);
        tracing::warn!(
            %reason,
            what,
            seq,
            detail,
            not_logged_since_last = suppressed,
            total = self.counts.get(reason),
            "refused"
        );
    }

    /// Counts a whole refused message.
    pub fn refuse_message(&mut self, reason: Rejection, what: &str, seq: u64, detail: &str) {
        self.messages += 1;
        self.refuse(reason, what, seq, detail);
    }
}
