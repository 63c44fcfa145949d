//! The robot's publishers: odometry and ground truth, each with its event notifier.

use anyhow::{Context, Result};
use iceoryx2::prelude::Node;
use kalmap_protocol::{GroundTruth, Ipc, Odometry, services};

pub struct Outputs {
    odometry: iceoryx2::port::publisher::Publisher<Ipc, Odometry, ()>,
    odometry_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    truth: iceoryx2::port::publisher::Publisher<Ipc, GroundTruth, ()>,
    truth_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
}

impl Outputs {
    pub fn new(node: &Node<Ipc>) -> Result<Self> {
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
        })
    }

    pub fn truth(&self, truth: GroundTruth) -> Result<()> {
        self.truth.send_copy(truth).context("sending truth")?;
        let _ = self.truth_notifier.notify();
        Ok(())
    }

    pub fn odometry(&self, odometry: Odometry) -> Result<()> {
        self.odometry
            .send_copy(odometry)
            .context("sending odometry")?;
        let _ = self.odometry_notifier.notify();
        Ok(())
    }
}
