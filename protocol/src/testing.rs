//! Helpers for tests that touch iceoryx2: a unique, self-cleaning domain.

use std::sync::atomic::{AtomicU32, Ordering};

use crate::domain::remove_domain_files;

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A domain unique to this process and call (`t<tag><pid>x<n>`); its files are removed on
/// drop. Drop it only after every process using the domain has exited.
#[derive(Debug)]
pub struct TestDomain {
    name: String,
}

impl TestDomain {
    /// `tag` must be short `[a-z0-9]` (the name is limited to 32 chars).
    pub fn new(tag: &str) -> Self {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let name = format!("t{tag}{}x{n}", std::process::id());
        // A leftover from a crashed earlier run with the same pid would confuse the test.
        let _ = remove_domain_files(&name);
        Self { name }
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        if let Err(e) = remove_domain_files(&self.name) {
            eprintln!("cleaning test domain {}: {e}", self.name);
        }
    }
}
