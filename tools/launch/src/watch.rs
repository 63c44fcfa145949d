//! The launcher's subscriptions to the group's estimates, ground truth and odometry.
//!
//! Every kalmap service overflows safely: a subscriber that falls behind loses its oldest
//! samples and never holds a publisher back. The launcher reads without blocking, a bounded
//! number of samples per poll, and gives up on a topic whose receive fails rather than stop
//! the supervision.

use std::time::Instant;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use kalmap_protocol::{Estimate, GroundTruth, Ipc, Odometry, services};
use nalgebra::Vector3;

use crate::run_stats::{EstimateSample, RunStats};

/// Samples read per topic and poll: the rest waits for the next poll (or is lost to the
/// queue's overflow), so a flood cannot stall the supervision loop.
const MAX_PER_POLL: usize = 4096;

pub struct Watch {
    // The node must outlive its ports; fields drop in order.
    estimates: Option<Subscriber<Ipc, Estimate, ()>>,
    truth: Option<Subscriber<Ipc, GroundTruth, ()>>,
    odometry: Option<Subscriber<Ipc, Odometry, ()>>,
    _node: Node<Ipc>,
    t0: Instant,
    stats: RunStats,
}

impl Watch {
    pub fn new(domain: &str) -> anyhow::Result<Self> {
        let node = kalmap_protocol::create_node(domain, "launch-watch")?;
        let estimates = services::estimate_service(&node)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("estimate subscriber: {e:?}"))?;
        // Inputs keep a long history for a resuming estimator; the launcher wants only what
        // comes from now on.
        let truth = services::ground_truth_service(&node)?
            .subscriber_builder()
            .history_request(1)
            .create()
            .map_err(|e| anyhow::anyhow!("ground-truth subscriber: {e:?}"))?;
        let odometry = services::odometry_service(&node)?
            .subscriber_builder()
            .history_request(1)
            .create()
            .map_err(|e| anyhow::anyhow!("odometry subscriber: {e:?}"))?;
        Ok(Self {
            estimates: Some(estimates),
            truth: Some(truth),
            odometry: Some(odometry),
            _node: node,
            t0: Instant::now(),
            stats: RunStats::default(),
        })
    }

    /// Read what has arrived: truth first, so an estimate finds the truth sent before it.
    pub fn poll(&mut self) {
        let wall_s = self.t0.elapsed().as_secs_f64();
        let stats = &mut self.stats;
        drain(&mut self.truth, "ground truth", |g: &GroundTruth| {
            stats.truth(g.stamp_ns, Vector3::new(g.x_m, g.y_m, g.theta_rad));
        });
        drain(&mut self.odometry, "odometry", |o: &Odometry| {
            stats.replay_end(o.end_stamp_ns);
        });
        drain(&mut self.estimates, "estimates", |e: &Estimate| {
            stats.estimate(EstimateSample::from(e), wall_s);
        });
    }

    pub fn stats(&self) -> &RunStats {
        &self.stats
    }

    pub fn into_stats(self) -> RunStats {
        self.stats
    }
}

/// Reads up to [`MAX_PER_POLL`] samples; a receive error closes the subscription (logged once).
fn drain<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    port: &mut Option<Subscriber<Ipc, T, ()>>,
    what: &str,
    mut on: impl FnMut(&T),
) {
    let Some(sub) = port else { return };
    for _ in 0..MAX_PER_POLL {
        match sub.receive() {
            Ok(Some(sample)) => on(&sample),
            Ok(None) => return,
            Err(e) => {
                tracing::warn!("reading {what} for the status line: {e:?}; no longer shown");
                *port = None;
                return;
            }
        }
    }
}
