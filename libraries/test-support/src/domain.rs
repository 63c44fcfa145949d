//! A domain of a test's own: a unique iceoryx2 prefix and root path, and a directory for the
//! test's files, all removed when dropped.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

use kalmap_protocol::remove_domain_files;

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A domain unique to this process and call (`t<tag><pid>x<n>`), with a temporary directory;
/// its shared-memory files, root path and directory are removed on drop. Drop it only after
/// every process using the domain has exited.
#[derive(Debug)]
pub struct TestDomain {
    pub name: String,
    pub dir: tempfile::TempDir,
}

impl TestDomain {
    /// `tag` must be short `[a-z0-9]` (the name is limited to 32 chars).
    pub fn new(tag: &str) -> Self {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let name = format!("t{tag}{}x{n}", std::process::id());
        // A leftover of a crashed run that had the same pid would confuse the test.
        let _ = remove_domain_files(&name);
        Self {
            name,
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// `file` in the domain's directory.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.path().join(file)
    }

    /// Shared-memory files and the root directory that belong to this domain.
    pub fn leftovers(&self) -> Vec<String> {
        let prefix = kalmap_protocol::domain_prefix(&self.name).expect("valid domain");
        let mut found: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|entries| {
                entries
                    .flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        let root = kalmap_protocol::domain_root_path(&self.name).expect("valid domain");
        if root.exists() {
            found.push(root.display().to_string());
        }
        found
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        if let Err(e) = remove_domain_files(&self.name) {
            eprintln!("cleaning test domain {}: {e}", self.name);
        }
    }
}
