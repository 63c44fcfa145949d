//! Child processes of a test, and the binaries they run.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::TestDomain;

static EXCLUSIVE: Mutex<()> = Mutex::new(());

/// Tests that start process groups run one at a time: several groups at once on a 2-core
/// machine starve each other (a starved logger is a failure of the machine, not of the code
/// under test).
pub fn exclusive() -> MutexGuard<'static, ()> {
    EXCLUSIVE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Where cargo put the binary `name`: next to the test binary's `deps/` directory
/// (`target/<profile>/`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: run `cargo build --workspace --bins` first",
        path.display()
    );
    path
}

/// A child process, killed and reaped when dropped.
pub struct Proc {
    pub name: String,
    child: Option<Child>,
    log: Option<PathBuf>,
}

impl Proc {
    /// Starts `command` as `name`; its output goes where `command` sends it.
    pub fn start(name: &str, command: &mut Command) -> Self {
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
        Self {
            name: name.to_owned(),
            child: Some(child),
            log: None,
        }
    }

    /// Starts the binary `bin_name` ([`bin`]) in `domain` with `args`, `RUST_LOG=info`, its
    /// stdout and stderr in `<name>.log` of the domain's directory.
    pub fn spawn(domain: &TestDomain, name: &str, bin_name: &str, args: &[&str]) -> Self {
        let log = domain.path(&format!("{name}.log"));
        let out = std::fs::File::create(&log).expect("log file");
        let err = out.try_clone().expect("log file");
        let mut proc = Self::start(
            bin_name,
            Command::new(bin(bin_name))
                .args(args)
                .env(kalmap_protocol::DOMAIN_ENV, &domain.name)
                .env("RUST_LOG", "info")
                .stdin(Stdio::null())
                .stdout(out)
                .stderr(err),
        );
        proc.name = name.to_owned();
        proc.log = Some(log);
        proc
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    /// What it wrote so far (empty unless started by [`Proc::spawn`]).
    pub fn log(&self) -> String {
        self.log
            .as_ref()
            .and_then(|l| std::fs::read_to_string(l).ok())
            .unwrap_or_default()
    }

    /// Still running?
    pub fn alive(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    #[allow(unsafe_code)] // kill(2)
    pub fn signal(&self, signal: i32) {
        if self.child.is_some() {
            // SAFETY: plain kill(2) on our own child's pid, not reaped yet.
            unsafe {
                libc::kill(self.pid(), signal);
            }
        }
    }

    /// Waits for the exit; kills it and panics with the log after `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        let child = self.child.as_mut().expect("a running child");
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                self.child = None;
                return status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                panic!(
                    "{} did not exit within {timeout:?}; log:\n{}",
                    self.name,
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGINT, then waits for a clean exit.
    pub fn stop(&mut self, timeout: Duration) -> ExitStatus {
        self.signal(libc::SIGINT);
        self.wait(timeout)
    }

    /// `kill -9` and reap.
    pub fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill9();
    }
}

/// Polls `condition` until it holds; panics after `timeout`.
pub fn wait_until(what: &str, timeout: Duration, mut condition: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !condition() {
        assert!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `kalmap eval <args…> --json`'s report, run as a user runs it; panics with its stderr if it
/// fails.
pub fn eval_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(bin("kalmap"))
        .arg("eval")
        .args(args)
        .arg("--json")
        .output()
        .expect("run kalmap eval");
    assert!(
        out.status.success(),
        "kalmap eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("eval prints one JSON object")
}
