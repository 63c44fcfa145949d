//! Harness for the multi-process tests: the group started and stopped, status, recordings
//! read back, taps on a domain's topics; domains, children, binaries and waits come from
//! `kalmap-test-support`.

use iceoryx2::prelude::PortFactory;
use kalmap_recording::read::Recording;
pub use kalmap_test_support::{Proc, TestDomain, bin, exclusive, wait_until};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Stops each process in order (SIGINT), asserting it exits cleanly within `timeout`.
pub fn stop_all(procs: &mut [&mut Proc], timeout: Duration) {
    for p in procs {
        assert!(p.stop(timeout).success(), "{}: {}", p.name, p.log());
    }
}

/// Runs `kalmap status --json --window-s WINDOW` in `domain` and returns its JSON object.
pub fn status_json(domain: &TestDomain, window_s: &str, timeout: Duration) -> serde_json::Value {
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

pub fn start_group(domain: &TestDomain, spec: &GroupSpec) -> Group {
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
pub fn logger_is_up(domain: &TestDomain) -> bool {
    loggers_up(domain) >= 1
}

/// How many loggers publish progress in the domain.
pub fn loggers_up(domain: &TestDomain) -> usize {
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
        domain: &TestDomain,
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
    pub fn new(domain: &TestDomain) -> Self {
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
