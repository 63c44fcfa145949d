//! The sensor's output: observations of one instant onto the scan topic, one message or
//! several with the same stamp when they exceed a message's capacity (an instant with none
//! still sends an empty one, which moves the estimator's clock on), and the topic's event.

use anyhow::{Context, Result};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::Node;
use iceoryx2_bb_container::vector::Vector;
use kalmap_protocol::{Ipc, MAX_OBSERVATIONS, Scan, Sighting, services};

pub struct ScanOut {
    scans: Publisher<Ipc, Scan, ()>,
    notifier: Notifier<Ipc>,
    /// Messages sent so far (the next message's `seq`).
    pub sent: u64,
}

impl ScanOut {
    pub fn new(node: &Node<Ipc>) -> Result<Self> {
        Ok(Self {
            scans: services::scan_service(node)?
                .publisher_builder()
                .create()
                .context("scan publisher")?,
            notifier: services::scan_events(node)?
                .notifier_builder()
                .create()
                .context("scan notifier")?,
            sent: 0,
        })
    }

    /// Sends `observations` at `stamp_ns` (without notifying: see [`Self::notify`]).
    pub fn send(&mut self, stamp_ns: u64, observations: &[Sighting]) -> Result<()> {
        let mut chunks: Vec<&[Sighting]> = observations.chunks(MAX_OBSERVATIONS).collect();
        if chunks.is_empty() {
            chunks.push(&[]);
        }
        for chunk in chunks {
            let mut scan = Scan {
                stamp_ns,
                seq: self.sent,
                ..Scan::default()
            };
            for o in chunk {
                let _ = scan.observations.push(*o); // chunk length ≤ capacity
            }
            self.scans.send_copy(scan).context("sending a scan")?;
            self.sent += 1;
        }
        Ok(())
    }

    /// Wakes the scan topic's listeners.
    pub fn notify(&self) {
        let _ = self.notifier.notify();
    }
}
