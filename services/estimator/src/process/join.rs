//! Where the filter starts: at the scenario's start, or, for an estimator that joins a running
//! group without a checkpoint, from ground truth, or without it from the sightings of the
//! known map (localization, prior-slam) or in a new frame (slam).

use super::Core;
use kalmap_protocol::{GroundTruth, Ipc};
use nalgebra::Vector3;
use std::time::Duration;

/// Decides where the filter starts. A group started together begins at the scenario's start,
/// exactly like `kalmap eval`. An estimator that joins a running group (a restart) has no idea
/// where the robot is; in simulation it takes the pose from ground truth once, says so, and
/// tracks from there. Where no ground truth comes within [`NO_TRUTH_AFTER`] (a dataset without
/// it), SLAM starts a new map at the origin of a new frame, as a fresh SLAM run on such a
/// dataset does; localization and prior-SLAM need the world frame and find it as a fresh
/// localization run on such a dataset does, by global initialisation against the known map from
/// the sightings queued since the estimator joined, saying every [`NO_TRUTH_AFTER`] while they
/// do not place the robot yet.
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
        // A dataset run starts where its setup says (when the first command takes effect, or
        // at a global fix): what came before is not part of it, as in `kalmap eval`.
        if let Some(start_ns) = core.estimator.last_stamp_ns() {
            let dropped = core.reorder.start_at(start_ns);
            tracing::info!(start_ns, dropped, "the run starts at its setup's start");
        }
        core.initialised = true;
        return Ok(());
    }
    let waited = core
        .reorder
        .first_input_at()
        .map_or(Duration::ZERO, |t| t.elapsed());
    let Some(gt) = latest else {
        if waited < NO_TRUTH_AFTER {
            return Ok(());
        }
        return start_without_truth(core, first, waited);
    };
    if !(gt.x_m.is_finite() && gt.y_m.is_finite() && gt.theta_rad.is_finite()) {
        return Ok(());
    }
    let pose = Vector3::new(gt.x_m, gt.y_m, gt.theta_rad);
    let dropped = start_fresh_at(core, gt.stamp_ns, pose, None)?;
    tracing::info!(
        stamp_ns = gt.stamp_ns,
        pose = ?Vector3::new(gt.x_m, gt.y_m, gt.theta_rad),
        dropped,
        "joined a running group: started fresh at the ground-truth pose"
    );
    Ok(())
}

/// How long a late joiner waits for a ground-truth pose before deciding there is none.
pub const NO_TRUTH_AFTER: Duration = Duration::from_secs(2);

/// A late joiner in a group without ground truth: SLAM starts over at the origin; the other
/// modes place the robot in their map from the queued sightings, or wait for more.
fn start_without_truth(core: &mut Core, first: u64, waited: Duration) -> anyhow::Result<()> {
    let mode = core.estimator.ekf().mode();
    if mode != kalmap_ekf::Mode::Slam {
        if let Some((fix, sigma)) = locate_from_queue(core) {
            let dropped = start_fresh_at(core, fix.stamp_ns, fix.pose, Some(sigma))?;
            tracing::info!(
                stamp_ns = fix.stamp_ns,
                pose = ?fix.pose,
                sightings = fix.sightings,
                window_sightings = fix.window_sightings,
                spread_m = fix.spread_m,
                dropped,
                "joined a running group that publishes no ground truth: {mode} placed the robot in its map from the sightings since it joined (global initialisation)"
            );
            return Ok(());
        }
        let periods = waited.as_millis() / NO_TRUTH_AFTER.as_millis().max(1);
        if periods > core.no_truth_warnings {
            core.no_truth_warnings = periods;
            tracing::warn!(
                %mode,
                waited_s = waited.as_secs(),
                "joined a running group that publishes no ground truth, without a checkpoint: {mode} cannot place the robot in its map yet, so no estimate is published; it needs 20 sightings of at least 4 landmarks spanning 1 m within 60 s (restart the estimator with --checkpoint to avoid the wait, or switch it to slam)"
            );
        }
        return Ok(());
    }
    let dropped = start_fresh_at(core, first, Vector3::zeros(), None)?;
    tracing::warn!(
        stamp_ns = first,
        dropped,
        "joined a running group that publishes no ground truth, without a checkpoint: slam starts a new map at the origin of a new frame"
    );
    Ok(())
}

/// Replaces the filter with a fresh one at `pose` at `stamp_ns` (σ `pose_sigma`, else the
/// world's start σ) with the control in force then, in the same mode and association as the
/// one it replaces, and drops the queued inputs before it; returns how many were dropped.
fn start_fresh_at(
    core: &mut Core,
    stamp_ns: u64,
    pose: Vector3<f64>,
    pose_sigma: Option<[f64; 3]>,
) -> anyhow::Result<usize> {
    let (mode, association) = (
        core.estimator.ekf().mode(),
        *core.estimator.ekf().association(),
    );
    core.estimator = core
        .source
        .restart_at(stamp_ns, pose, pose_sigma, mode, association)?;
    // The robot moves with the control in force at the start, not from rest.
    if let Some(control) = core.reorder.newest_control_before(stamp_ns) {
        core.estimator.set_control(control);
    }
    let dropped = core.reorder.drop_before(stamp_ns);
    core.scoring.restart(stamp_ns);
    core.joined_late = true;
    core.initialised = true;
    Ok(dropped)
}

/// Global initialisation from the queued inputs, tried again only once the queue reaches a
/// newer stamp (the queue grows until the robot is placed; a fix needs new sightings).
fn locate_from_queue(
    core: &mut Core,
) -> Option<(kalmap_run_setup::filter_source::GlobalFix, [f64; 3])> {
    let newest = core.reorder.last_stamp()?;
    if core.located_at_ns.is_some_and(|t| newest <= t) {
        return None;
    }
    core.located_at_ns = Some(newest);
    let inputs: Vec<kalmap_ekf::Input> = core.reorder.queued().cloned().collect();
    core.source.locate(&inputs)
}
