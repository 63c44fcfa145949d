//! Harness for multi-process tests: a unique iceoryx2 domain per test, children that are
//! killed and reaped on drop, waits with deadlines, and recordings read back.

use iceoryx2::prelude::PortFactory;
use kalmap_recording::read::Recording;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

static COUNTER: AtomicU32 = AtomicU32::new(0);
static EXCLUSIVE: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Multi-process tests run one at a time: each starts a whole process group, and several at
/// once on a 2-core machine starve each other (a starved logger is a failure of the machine,
/// not of the code under test).
pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
    EXCLUSIVE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Where cargo put the binaries: next to this test binary's `deps/` directory.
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

/// A domain of its own, removed (shared memory and root files) when dropped.
pub struct Domain {
    pub name: String,
    pub dir: tempfile::TempDir,
}

impl Domain {
    pub fn new(tag: &str) -> Self {
        let n = COUNTER.fetch_add(1, Ordering::SeqCst);
        let name = format!("t{}{}{}", tag, std::process::id(), n);
        Self {
            name,
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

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

impl Drop for Domain {
    fn drop(&mut self) {
        let _ = kalmap_protocol::remove_domain_files(&self.name);
    }
}

/// A child process, killed and reaped when dropped.
pub struct Proc {
    pub name: String,
    child: Option<Child>,
    log: PathBuf,
}

impl Proc {
    pub fn spawn(domain: &Domain, name: &str, bin_name: &str, args: &[&str]) -> Self {
        let log = domain.path(&format!("{name}.log"));
        let out = std::fs::File::create(&log).expect("log file");
        let err = out.try_clone().expect("log file");
        let child = Command::new(bin(bin_name))
            .args(args)
            .env("KALMAP_DOMAIN", &domain.name)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {bin_name}: {e}"));
        Self {
            name: name.to_owned(),
            child: Some(child),
            log,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Still running?
    pub fn alive(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    pub fn signal(&self, signal: i32) {
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe {
            libc::kill(self.pid(), signal);
        }
    }

    /// Waits for the exit; panics with the log after `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let deadline = Instant::now() + timeout;
        let child = self.child.as_mut().expect("child");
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
    pub fn stop(&mut self, timeout: Duration) -> std::process::ExitStatus {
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

/// Stops each process in order (SIGINT), asserting it exits cleanly within `timeout`.
pub fn stop_all(procs: &mut [&mut Proc], timeout: Duration) {
    for p in procs {
        assert!(p.stop(timeout).success(), "{}: {}", p.name, p.log());
    }
}

/// Runs `kalmap status --json --window-s WINDOW` in `domain` and returns its JSON object.
pub fn status_json(domain: &Domain, window_s: &str, timeout: Duration) -> serde_json::Value {
    let mut status = Proc::spawn(
        domain,
        "status",
        "kalmap",
        &["status", "--json", "--window-s", window_s],
    );
    assert!(status.wait(timeout).success(), "status: {}", status.log());
    let log = status.log();
    let line = log
        .lines()
        .find(|l| l.starts_with('{'))
        .expect("a status JSON line");
    serde_json::from_str(line).expect("status JSON")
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

/// The standard group: logger, estimator, sensor, then the robot.
pub struct Group {
    pub logger: Proc,
    pub estimator: Proc,
    pub sensor: Proc,
    pub robot: Proc,
    pub recording: PathBuf,
}

impl Group {
    /// Stops the group in order (robot, sensor, estimator, logger), each cleanly within
    /// `timeout`.
    pub fn stop(&mut self, timeout: Duration) {
        stop_all(
            &mut [
                &mut self.robot,
                &mut self.sensor,
                &mut self.estimator,
                &mut self.logger,
            ],
            timeout,
        );
    }
}

pub struct GroupSpec<'a> {
    pub dataset: &'a str,
    pub seed: u64,
    pub rate: &'a str,
    pub mode: &'a str,
    /// The estimator's `--association`.
    pub association: &'a str,
}

impl Default for GroupSpec<'_> {
    fn default() -> Self {
        Self {
            dataset: "sim:loop",
            seed: 1,
            rate: "max",
            mode: "slam",
            association: "known",
        }
    }
}

pub fn start_group(domain: &Domain, spec: &GroupSpec) -> Group {
    let recording = domain.path("run.mcap");
    let seed = spec.seed.to_string();
    let logger = Proc::spawn(
        domain,
        "logger",
        "kalmap-logger",
        &["--out", recording.to_str().expect("utf-8 path")],
    );
    let estimator = Proc::spawn(
        domain,
        "estimator",
        "kalmap-estimator",
        &[
            "--dataset",
            spec.dataset,
            "--seed",
            &seed,
            "--mode",
            spec.mode,
            "--association",
            spec.association,
        ],
    );
    let sensor = Proc::spawn(
        domain,
        "sensor",
        "kalmap-sensor",
        &["--dataset", spec.dataset, "--seed", &seed],
    );
    // The logger should be listening before the first tick so nothing is missed.
    wait_until("the logger to subscribe", Duration::from_secs(10), || {
        logger_is_up(domain)
    });
    let robot = Proc::spawn(
        domain,
        "robot",
        "kalmap-robot",
        &[
            "--dataset",
            spec.dataset,
            "--seed",
            &seed,
            "--rate",
            spec.rate,
            "--linger-s",
            "1.5",
        ],
    );
    Group {
        logger,
        estimator,
        sensor,
        robot,
        recording,
    }
}

/// A logger announces itself on the progress topic once its subscribers exist.
pub fn logger_is_up(domain: &Domain) -> bool {
    loggers_up(domain) >= 1
}

/// How many loggers publish progress in the domain.
pub fn loggers_up(domain: &Domain) -> usize {
    let Ok(node) = kalmap_protocol::create_node(&domain.name, "probe") else {
        return 0;
    };
    let Ok(service) = kalmap_protocol::services::progress_service(&node) else {
        return 0;
    };
    service.dynamic_config().number_of_publishers()
}

/// Reads a finished recording.
pub fn read(path: &Path) -> Recording {
    kalmap_recording::read::read_recording(path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// Decoded messages of one topic, in file order.
pub fn topic<T: serde::de::DeserializeOwned>(recording: &Recording, topic: &str) -> Vec<T> {
    recording
        .messages
        .iter()
        .filter(|m| m.topic == topic)
        .map(|m| {
            m.decode()
                .unwrap_or_else(|e| panic!("decoding {topic}: {e}"))
        })
        .collect()
}

/// A subscriber of the test process's own on one of a domain's services.
pub struct Tap<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    _node: iceoryx2::prelude::Node<kalmap_protocol::Ipc>,
    subscriber: iceoryx2::port::subscriber::Subscriber<kalmap_protocol::Ipc, T, ()>,
}

impl<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> Tap<T> {
    pub fn new(
        domain: &Domain,
        name: &str,
        service: impl FnOnce(
            &iceoryx2::prelude::Node<kalmap_protocol::Ipc>,
        ) -> Result<
            kalmap_protocol::services::PubSub<T>,
            kalmap_protocol::ProtocolError,
        >,
    ) -> Self {
        let node = kalmap_protocol::create_node(&domain.name, name).expect("node");
        let subscriber = service(&node)
            .expect("service")
            .subscriber_builder()
            .create()
            .expect("subscriber");
        Self {
            _node: node,
            subscriber,
        }
    }

    /// Calls `f` on everything that arrived since the last call.
    pub fn drain(&mut self, mut f: impl FnMut(&T)) {
        while let Ok(Some(sample)) = self.subscriber.receive() {
            f(sample.payload());
        }
    }
}

/// Watches a domain's estimates from the test process: how many arrived, and the newest seq.
pub struct EstimateProbe {
    tap: Tap<kalmap_protocol::Estimate>,
    pub count: u64,
    pub latest_seq: u64,
}

impl EstimateProbe {
    pub fn new(domain: &Domain) -> Self {
        Self {
            tap: Tap::new(domain, "probe", kalmap_protocol::services::estimate_service),
            count: 0,
            latest_seq: 0,
        }
    }

    /// Takes everything that arrived since the last call.
    pub fn poll(&mut self) -> &mut Self {
        let (count, latest_seq) = (&mut self.count, &mut self.latest_seq);
        self.tap.drain(|e| {
            *count += 1;
            *latest_seq = (*latest_seq).max(e.seq);
        });
        self
    }
}
