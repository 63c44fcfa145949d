//! An estimator process of the benchmarks' own: started on `sim:loop` in a private domain,
//! with the test side's input publishers and estimate subscriber; on drop the ports go first,
//! then the process is killed and reaped and the domain's files removed.

use anyhow::{Context, Result, bail};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{Node, PortFactory};
use iceoryx2_bb_container::vector::Vector;
use kalmap_protocol::{Estimate, Ipc, Odometry, Scan, Sighting, services};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The benchmark's side of the group.
pub struct Ports {
    pub odometry: Publisher<Ipc, Odometry, ()>,
    pub odometry_events: Notifier<Ipc>,
    pub scans: Publisher<Ipc, Scan, ()>,
    pub scan_events: Notifier<Ipc>,
    pub estimates: Subscriber<Ipc, Estimate, ()>,
    pub estimate_listener: Listener<Ipc>,
    pub node: Node<Ipc>,
}

pub struct BenchEstimator {
    ports: Option<Ports>,
    child: Child,
    pub domain: String,
}

impl BenchEstimator {
    /// Starts `kalmap-estimator` (next to this binary) in domain `<tag><pid>` with
    /// `extra_args`, and waits (≤ 10 s) until it publishes.
    pub fn start(tag: &str, extra_args: &[&str]) -> Result<Self> {
        let domain = format!("{tag}{}", std::process::id());
        let exe = std::env::current_exe()?.with_file_name("kalmap-estimator");
        let child = Command::new(&exe)
            .args(["--domain", &domain, "--dataset", "sim:loop"])
            .args(extra_args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let mut this = Self {
            ports: None,
            child,
            domain,
        };
        let node = kalmap_protocol::create_node(&this.domain, tag)?;
        let estimate_service = services::estimate_service(&node)?;
        let ports = Ports {
            odometry: services::odometry_service(&node)?
                .publisher_builder()
                .create()
                .context("odometry")?,
            odometry_events: services::odometry_events(&node)?
                .notifier_builder()
                .create()
                .context("odometry events")?,
            scans: services::scan_service(&node)?
                .publisher_builder()
                .create()
                .context("scans")?,
            scan_events: services::scan_events(&node)?
                .notifier_builder()
                .create()
                .context("scan events")?,
            estimates: estimate_service
                .subscriber_builder()
                .create()
                .context("estimates")?,
            estimate_listener: services::estimate_events(&node)?
                .listener_builder()
                .create()
                .context("estimate events")?,
            node,
        };
        let deadline = Instant::now() + Duration::from_secs(10);
        while estimate_service.dynamic_config().number_of_publishers() == 0 {
            if Instant::now() > deadline {
                bail!("the estimator did not start");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = ports.odometry.update_connections();
        let _ = ports.scans.update_connections();
        this.ports = Some(ports);
        Ok(this)
    }

    pub fn ports(&self) -> &Ports {
        self.ports.as_ref().expect("ports live until drop")
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Tick `k` of the benchmark's clock (10 Hz from 2026-01-01): sends a zero control and a
    /// scan of `observations`, and waits (≤ `timeout`) for the estimate stamped with it.
    pub fn tick(
        &self,
        k: u64,
        observations: impl IntoIterator<Item = Sighting>,
        timeout: Duration,
    ) -> Result<TickEstimate> {
        const EPOCH_NS: u64 = 1_767_225_600_000_000_000;
        const PERIOD_NS: u64 = 100_000_000;
        let p = self.ports();
        let stamp_ns = EPOCH_NS + k * PERIOD_NS;
        p.odometry.send_copy(Odometry {
            stamp_ns,
            seq: k,
            ..Odometry::default()
        })?;
        let _ = p.odometry_events.notify();
        let mut scan = Scan {
            stamp_ns,
            seq: k,
            ..Scan::default()
        };
        for o in observations {
            let _ = scan.observations.push(o); // a full scan keeps its first ones
        }
        let sent = Instant::now();
        p.scans.send_copy(scan)?;
        let _ = p.scan_events.notify();
        let wait_until = sent + timeout;
        loop {
            while let Some(e) = p.estimates.receive()? {
                if e.stamp_ns == stamp_ns {
                    return Ok(TickEstimate {
                        latency_us: sent.elapsed().as_secs_f64() * 1e6,
                        landmarks_total: e.landmarks_total,
                        seq: e.seq,
                    });
                }
            }
            let now = Instant::now();
            if now > wait_until {
                bail!("no estimate for the scan at {stamp_ns}");
            }
            p.estimate_listener.timed_wait(|_| {}, wait_until - now)?;
        }
    }
}

/// What [`BenchEstimator::tick`] measured.
pub struct TickEstimate {
    /// Scan sent → its estimate received.
    pub latency_us: f64,
    pub landmarks_total: u64,
    pub seq: u64,
}

impl Drop for BenchEstimator {
    fn drop(&mut self) {
        drop(self.ports.take());
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = kalmap_protocol::remove_domain_files(&self.domain);
    }
}
