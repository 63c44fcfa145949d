//! Where a restarted robot goes on from. The simulation is deterministic (seeded), so a robot
//! restarted mid-run re-simulates silently up to the last tick the group has consumed (the
//! stamp of the estimator's latest estimate, from the estimate topic's history) and publishes
//! from the next tick on, with the same `seq` numbering: the estimator and the sensor see one
//! unbroken stream (a tick sent twice is dropped by both as a duplicate).

use iceoryx2::prelude::*;
use kalmap_protocol::{Ipc, ProtocolError, services};
use std::time::{Duration, Instant};

/// The stamp of the group's latest estimate, if an estimator publishes one within `timeout`
/// (its history reaches a new subscriber within the estimator's housekeeping interval).
/// `Ok(None)`: no estimator, or it has published nothing yet, or a signal arrived.
pub fn latest_estimate_ns(
    node: &Node<Ipc>,
    timeout: Duration,
) -> Result<Option<u64>, ProtocolError> {
    let service = services::estimate_service(node)?;
    let sub_err = |e: &dyn std::fmt::Debug| ProtocolError::Service {
        service: services::names::ESTIMATE.to_owned(),
        pattern: "subscriber",
        detail: format!("{e:?}"),
    };
    let estimates = service
        .subscriber_builder()
        .create()
        .map_err(|e| sub_err(&e))?;
    let deadline = Instant::now() + timeout;
    let mut latest = None;
    while Instant::now() < deadline && service.dynamic_config().number_of_publishers() > 0 {
        while let Some(e) = estimates.receive().map_err(|e| sub_err(&e))? {
            latest = latest.max(Some(e.stamp_ns));
        }
        if latest.is_some() || node.wait(Duration::from_millis(10)).is_err() {
            break;
        }
    }
    Ok(latest)
}
