//! The robot's publishers: odometry and ground truth, each with its event notifier.
//!
//! At `--rate max` the notifications are deferred to [`Outputs::notify_pending`], which the
//! robot calls before it waits for its consumers and after its last tick: one wake-up per
//! burst of ticks for the sensor, the estimator and every logger instead of one per message.

use anyhow::{Context, Result};
use iceoryx2::prelude::Node;
use kalmap_protocol::{GroundTruth, Ipc, Odometry, services};
use std::cell::Cell;

pub struct Outputs {
    odometry: iceoryx2::port::publisher::Publisher<Ipc, Odometry, ()>,
    odometry_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    truth: iceoryx2::port::publisher::Publisher<Ipc, GroundTruth, ()>,
    truth_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    defer: bool,
    /// (odometry, truth) sent since their last notification.
    pending: Cell<(bool, bool)>,
}

impl Outputs {
    /// `defer_notifications`: notify only in [`Self::notify_pending`] (else after every send).
    pub fn new(node: &Node<Ipc>, defer_notifications: bool) -> Result<Self> {
        Ok(Self {
            odometry: services::odometry_service(node)?
                .publisher_builder()
                .create()
                .context("odometry publisher")?,
            odometry_notifier: services::odometry_events(node)?
                .notifier_builder()
                .create()
                .context("odometry notifier")?,
            truth: services::ground_truth_service(node)?
                .publisher_builder()
                .create()
                .context("truth publisher")?,
            truth_notifier: services::ground_truth_events(node)?
                .notifier_builder()
                .create()
                .context("truth notifier")?,
            defer: defer_notifications,
            pending: Cell::new((false, false)),
        })
    }

    /// Notifies the topics sent on since their last notification.
    pub fn notify_pending(&self) {
        let (odometry, truth) = self.pending.take();
        if truth {
            let _ = self.truth_notifier.notify();
        }
        if odometry {
            let _ = self.odometry_notifier.notify();
        }
    }

    pub fn truth(&self, truth: GroundTruth) -> Result<()> {
        self.truth.send_copy(truth).context("sending truth")?;
        let (odometry, _) = self.pending.get();
        self.pending.set((odometry, true));
        if !self.defer {
            self.notify_pending();
        }
        Ok(())
    }

    pub fn odometry(&self, odometry: Odometry) -> Result<()> {
        self.odometry
            .send_copy(odometry)
            .context("sending odometry")?;
        let (_, truth) = self.pending.get();
        self.pending.set((true, truth));
        if !self.defer {
            self.notify_pending();
        }
        Ok(())
    }
}
