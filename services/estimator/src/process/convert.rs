//! Protocol messages into filter inputs, with validation, and the filter's first pose.

use super::Core;
use super::reorder::Stream;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{AssociationMethod, Input};
use kalmap_protocol::{GroundTruth, Ipc, Odometry, Scan};
use nalgebra::{Vector2, Vector3};
use std::time::Instant;

/// Odometry into the reorder buffer; non-finite values are refused.
pub fn queue_odometry(core: &mut Core, odometry: &Odometry, now: Instant) {
    // The second component is the model's: a yaw rate (unicycle) or a steering angle (car).
    let second = match odometry.motion_model() {
        Ok(kalmap_protocol::MotionModel::Ackermann) => odometry.steer_rad,
        _ => odometry.omega_radps,
    };
    if !(odometry.v_mps.is_finite() && second.is_finite()) {
        core.inputs_refused += 1;
        tracing::warn!(
            seq = odometry.seq,
            "refused odometry with a non-finite control"
        );
        return;
    }
    let input = Input::Control {
        stamp_ns: odometry.stamp_ns,
        control: Vector2::new(odometry.v_mps, second),
    };
    if let Err(reason) = core
        .reorder
        .push(Stream::Odometry, odometry.seq, input, now)
    {
        tracing::warn!(
            seq = odometry.seq,
            stamp_ns = odometry.stamp_ns,
            ?reason,
            "dropped odometry"
        );
    }
}

/// A scan into the reorder buffer; observations with bad numbers are left out, and so are
/// those without an id unless the filter associates them itself (nn, jcbb).
pub fn queue_scan(core: &mut Core, scan: &Scan, now: Instant) {
    let associates = core.estimator.ekf().association().method != AssociationMethod::Known;
    let observations: Vec<Observation> = scan
        .observations
        .iter()
        .filter(|o| {
            (o.has_id() || associates) && o.range_m.is_finite() && o.bearing_rad.is_finite()
        })
        .map(|o| Observation {
            landmark_id: o.landmark_id,
            z: RangeBearing {
                range_m: o.range_m,
                bearing_rad: o.bearing_rad,
            },
        })
        .collect();
    let refused = scan.observations.len() - observations.len();
    if refused > 0 {
        core.inputs_refused += refused as u64;
        tracing::warn!(
            seq = scan.seq,
            refused,
            "left out observations without an id or with non-finite values"
        );
    }
    let input = Input::Scan {
        stamp_ns: scan.stamp_ns,
        observations,
    };
    if let Err(reason) = core.reorder.push(Stream::Scan, scan.seq, input, now) {
        tracing::warn!(
            seq = scan.seq,
            stamp_ns = scan.stamp_ns,
            ?reason,
            "dropped a scan"
        );
    }
}

/// Decides where the filter starts. A group started together begins at the scenario's start,
/// exactly like `kalmap eval`. An estimator that joins a running group (a restart) has no idea
/// where the robot is; in simulation it takes the pose from ground truth once, says so, and
/// tracks from there (a real robot would relocalise against the map).
pub fn initialise(
    core: &mut Core,
    truth: &iceoryx2::port::subscriber::Subscriber<Ipc, GroundTruth, ()>,
) -> anyhow::Result<()> {
    let mut latest: Option<GroundTruth> = None;
    while let Some(sample) = truth.receive()? {
        latest = Some(*sample);
    }
    let Some(first) = core.reorder.first_stamp() else {
        return Ok(());
    };
    if first <= core.source.fresh_until_ns() {
        core.initialised = true;
        return Ok(());
    }
    let Some(gt) = latest else { return Ok(()) };
    if !(gt.x_m.is_finite() && gt.y_m.is_finite() && gt.theta_rad.is_finite()) {
        return Ok(());
    }
    // Same mode and association as the filter it replaces.
    let (mode, association) = (
        core.estimator.ekf().mode(),
        *core.estimator.ekf().association(),
    );
    let pose = Vector3::new(gt.x_m, gt.y_m, gt.theta_rad);
    core.estimator = core
        .source
        .restart_at(gt.stamp_ns, pose, mode, association)?;
    let dropped = core.reorder.drop_before(gt.stamp_ns);
    core.joined_late = true;
    core.initialised = true;
    tracing::info!(
        stamp_ns = gt.stamp_ns,
        pose = ?Vector3::new(gt.x_m, gt.y_m, gt.theta_rad),
        dropped,
        "joined a running group: started fresh at the ground-truth pose"
    );
    Ok(())
}
