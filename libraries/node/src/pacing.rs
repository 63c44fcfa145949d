//! Pacing a producer of inputs (`kalmap-robot`, `kalmap replay`): against the wall clock
//! (`--rate k`) or against the estimator's and every logger's progress (`--rate max`, lossless:
//! the producer stays within `lead_ns` of the slowest consumer).

use iceoryx2::prelude::*;
use kalmap_protocol::{Estimate, Ipc, ProtocolError, services};
use std::collections::HashMap;
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum PacingError {
    #[error("rate {0:?} is neither a positive real-time factor nor `max`")]
    BadRate(String),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error("iceoryx2 {what}: {detail}")]
    Ipc { what: &'static str, detail: String },
}

type Result<T> = std::result::Result<T, PacingError>;

trait Context<T> {
    fn context(self, what: &'static str) -> Result<T>;
}

impl<T, E: core::fmt::Debug> Context<T> for std::result::Result<T, E> {
    fn context(self, what: &'static str) -> Result<T> {
        self.map_err(|e| PacingError::Ipc {
            what,
            detail: format!("{e:?}"),
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    RealTimeFactor(f64),
    Max,
}

impl std::str::FromStr for Rate {
    type Err = PacingError;
    fn from_str(s: &str) -> Result<Self> {
        if s == "max" {
            return Ok(Rate::Max);
        }
        match s.parse::<f64>() {
            Ok(k) if k.is_finite() && k > 0.0 => Ok(Rate::RealTimeFactor(k)),
            _ => Err(PacingError::BadRate(s.to_owned())),
        }
    }
}

pub struct Pacer {
    rate: Rate,
    lead_ns: u64,
    started: Option<Instant>,
    estimates: iceoryx2::port::subscriber::Subscriber<Ipc, Estimate, ()>,
    estimate_listener: iceoryx2::port::listener::Listener<Ipc>,
    estimate_service: services::PubSub<Estimate>,
    scan_service: services::PubSub<kalmap_protocol::Scan>,
    latest_estimate_ns: u64,
    first_stamp_ns: Option<u64>,
    /// The last stamp `pace` let through.
    last_paced_ns: Option<u64>,
    progress_service: services::PubSub<kalmap_protocol::Progress>,
    progress: iceoryx2::port::subscriber::Subscriber<Ipc, kalmap_protocol::Progress, ()>,
    progress_listener: iceoryx2::port::listener::Listener<Ipc>,
    /// Per logger: newest recorded estimate stamp and when it last reported.
    loggers: HashMap<u64, (u64, Instant)>,
}

/// How long the estimator may show no progress before the robot stops waiting for it.
/// Long enough to ride out a loaded machine (a slow logger), short enough that a dead
/// consumer only pauses a `--rate max` run.
const STALL: Duration = Duration::from_secs(10);

impl Pacer {
    pub fn new(node: &Node<Ipc>, rate: Rate, lead_ns: u64) -> Result<Self> {
        let estimate_service = services::estimate_service(node)?;
        Ok(Self {
            rate,
            lead_ns,
            started: None,
            estimates: estimate_service
                .subscriber_builder()
                .create()
                .context("estimate subscriber")?,
            estimate_listener: services::estimate_events(node)?
                .listener_builder()
                .create()
                .context("estimate listener")?,
            estimate_service,
            scan_service: services::scan_service(node)?,
            latest_estimate_ns: 0,
            first_stamp_ns: None,
            last_paced_ns: None,
            progress_service: services::progress_service(node)?,
            progress: services::progress_service(node)?
                .subscriber_builder()
                .create()
                .context("progress subscriber")?,
            progress_listener: services::progress_events(node)?
                .listener_builder()
                .create()
                .context("progress listener")?,
            loggers: HashMap::new(),
        })
    }

    fn estimator_present(&self) -> bool {
        self.estimate_service
            .dynamic_config()
            .number_of_publishers()
            > 0
    }

    /// Waits until an estimator and a sensor publish (they subscribe before they publish), so
    /// no tick is sent before they listen. Returns `false` if interrupted.
    pub fn wait_for_peers(&mut self, node: &Node<Ipc>, timeout: Duration) -> Result<bool> {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain_estimates()?;
            // At --rate max every logger must have been heard from before the first tick, or
            // the robot could finish the run before a logger's first progress report.
            let loggers_ready = self.rate != Rate::Max
                || self.loggers.len()
                    >= self
                        .progress_service
                        .dynamic_config()
                        .number_of_publishers();
            let ready = self.estimator_present()
                && self.scan_service.dynamic_config().number_of_publishers() > 0
                && loggers_ready;
            if ready {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                tracing::warn!(
                    "estimator, sensor or a logger not up after {timeout:?}; driving anyway"
                );
                return Ok(true);
            }
            if node.wait(Duration::from_millis(10)).is_err() {
                return Ok(false);
            }
        }
    }

    fn drain_estimates(&mut self) -> Result<()> {
        while let Some(e) = self.estimates.receive().context("receiving estimates")? {
            self.latest_estimate_ns = self.latest_estimate_ns.max(e.stamp_ns);
        }
        let now = Instant::now();
        while let Some(p) = self.progress.receive().context("receiving progress")? {
            let entry = self
                .loggers
                .entry(p.consumer_id)
                .or_insert((p.stamp_ns, now));
            if p.stamp_ns >= entry.0 {
                *entry = (p.stamp_ns, now);
            }
        }
        // A logger that has said nothing for a while is gone (or stuck): stop waiting for it.
        self.loggers
            .retain(|_, (_, seen)| now.duration_since(*seen) < STALL);
        Ok(())
    }

    /// How far every live consumer has got: the estimator, and each logger.
    pub fn loggers_seen(&self) -> usize {
        self.loggers.len()
    }

    fn consumed_ns(&self) -> u64 {
        let first = self.first_stamp_ns.unwrap_or(0);
        let loggers = self
            .loggers
            .values()
            .map(|(stamp, _)| *stamp)
            .min()
            .unwrap_or(u64::MAX);
        self.latest_estimate_ns.min(loggers).max(first)
    }

    /// After the last input: waits (at most `timeout`) until the estimator and every logger
    /// have consumed up to `stamp_ns`. Returns whether they did (`false` also on a signal or
    /// without an estimator).
    pub fn wait_consumed(
        &mut self,
        node: &Node<Ipc>,
        stamp_ns: u64,
        timeout: Duration,
    ) -> Result<bool> {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain_estimates()?;
            if self.latest_estimate_ns >= stamp_ns
                && self.loggers.values().all(|(s, _)| *s >= stamp_ns)
            {
                return Ok(true);
            }
            if !self.estimator_present() || Instant::now() >= deadline {
                return Ok(false);
            }
            let _ = self
                .estimate_listener
                .timed_wait(|_| {}, Duration::from_millis(5));
            let _ = self.progress_listener.try_wait(|_| {});
            if node.wait(Duration::ZERO).is_err() {
                return Ok(false);
            }
        }
    }

    /// Waits until the tick at `sim_elapsed_ns` (stamped `stamp_ns`) may be sent. Returns
    /// `false` on SIGINT/SIGTERM. At `--rate max` every tick paced must lead to an estimate
    /// stamped with it (the caller paces only those), so that "caught up" can be seen.
    pub fn pace(&mut self, node: &Node<Ipc>, sim_elapsed_ns: u64, stamp_ns: u64) -> Result<bool> {
        self.pace_with(node, sim_elapsed_ns, stamp_ns, &mut || {})
    }

    /// [`Self::pace`], calling `before_wait` before it blocks: a producer that sends without
    /// notifying (to wake its consumers once per burst, not once per message) notifies there.
    ///
    /// At `--rate max` the producer runs in bursts: a tick more than `lead_ns` ahead of the
    /// slowest consumer waits until it is within `lead_ns / 2`, so the consumers and the
    /// producer wake about once per half lead instead of once per tick, while the consumers
    /// still have half a lead of inputs queued.
    pub fn pace_with(
        &mut self,
        node: &Node<Ipc>,
        sim_elapsed_ns: u64,
        stamp_ns: u64,
        before_wait: &mut dyn FnMut(),
    ) -> Result<bool> {
        match self.rate {
            Rate::RealTimeFactor(k) => {
                let started = *self.started.get_or_insert_with(Instant::now);
                let due = started + Duration::from_secs_f64(sim_elapsed_ns as f64 * 1e-9 / k);
                let now = Instant::now();
                if due > now {
                    before_wait();
                    if node.wait(due - now).is_err() {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            Rate::Max => {
                let mut last_progress = Instant::now();
                // Until the first estimate, count the lead from the first tick.
                self.first_stamp_ns.get_or_insert(stamp_ns);
                let mut lead_ns = self.lead_ns;
                loop {
                    self.drain_estimates()?;
                    // Within the lead, or everyone has caught up with the last tick (a gap in
                    // the stamps longer than the lead, as recorded data has).
                    let consumed = self.consumed_ns();
                    let caught_up = self.last_paced_ns.is_some_and(|p| consumed >= p);
                    if !self.estimator_present() || stamp_ns <= consumed + lead_ns || caught_up {
                        self.last_paced_ns = Some(stamp_ns);
                        return Ok(true);
                    }
                    if last_progress.elapsed() > STALL {
                        tracing::warn!(
                            "estimator made no progress for {STALL:?}; not waiting for it"
                        );
                        self.last_paced_ns = Some(stamp_ns);
                        return Ok(true);
                    }
                    // Held back: go on only once the consumers are within half the lead.
                    lead_ns = self.lead_ns / 2;
                    before_wait();
                    let before = self.consumed_ns();
                    // Woken by whichever consumer holds the robot back: the estimator's next
                    // estimate, or a logger's progress (the other is drained with it).
                    let (wait_on, drain) = if self.latest_estimate_ns > before {
                        (&self.progress_listener, &self.estimate_listener)
                    } else {
                        (&self.estimate_listener, &self.progress_listener)
                    };
                    if let Err(e) = wait_on.timed_wait(|_| {}, Duration::from_millis(5)) {
                        tracing::debug!("consumer listener: {e:?}");
                    }
                    let _ = drain.try_wait(|_| {});
                    if node.wait(Duration::ZERO).is_err() {
                        return Ok(false);
                    }
                    self.drain_estimates()?;
                    if self.consumed_ns() > before {
                        last_progress = Instant::now();
                    }
                }
            }
        }
    }
}
