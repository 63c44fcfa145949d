//! Protocol messages into filter inputs, with validation, and the filter's first pose.
//!
//! Every message is checked before it may reach the filter; a refusal is counted per
//! [`Rejection`] reason. Odometry and scans are refused whole for bad message-level fields;
//! a scan's observations are checked one by one: a bad one is dropped with its reason and the
//! rest of the scan is used.

use super::Core;
use super::limits::InputLimits;
use super::reorder::{DropReason, Stream};
use kalmap_ekf::filter::Observation;
use kalmap_ekf::{AssociationMethod, Ekf, Input, Mode};
use kalmap_protocol::{ControlKind, Odometry, Rejection, Scan};
use std::time::Instant;

/// Odometry as a filter input, or why not. `unicycle`: the filter's controls are `(v, ω)`;
/// otherwise `(speed, steering)` of a car.
pub fn validate_odometry(
    odometry: &Odometry,
    limits: &InputLimits,
    unicycle: bool,
) -> Result<Input, Rejection> {
    let kind = if unicycle {
        ControlKind::Unicycle
    } else {
        ControlKind::Ackermann
    };
    let control = kalmap_wire::input::control(odometry, kind)?;
    let second_limit = if unicycle {
        limits.max_yaw_rate_radps
    } else {
        std::f64::consts::FRAC_PI_2
    };
    if control[0].abs() > limits.max_speed_mps || control[1].abs() > second_limit {
        return Err(Rejection::ControlOutOfLimits);
    }
    Ok(Input::Control {
        stamp_ns: odometry.stamp_ns,
        control,
    })
}

/// One observation as the filter takes it, or why not. With known association an
/// observation needs an id, and in localization one the fixed map has.
pub fn validate_observation(
    o: &kalmap_protocol::Sighting,
    limits: &InputLimits,
    ekf: &Ekf,
) -> Result<Observation, Rejection> {
    let observation = kalmap_wire::input::observation(o, limits.max_range_m)?;
    let known = ekf.association().method == AssociationMethod::Known;
    if known && !o.has_id() {
        return Err(Rejection::MissingLandmarkId);
    }
    if known && ekf.mode() == Mode::Localization && ekf.fixed_map().get(o.landmark_id).is_none() {
        return Err(Rejection::UnknownLandmarkId);
    }
    Ok(observation)
}

/// A scan checked as a whole and observation by observation.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedScan {
    pub input: Input,
    /// The reason for each observation left out.
    pub dropped: Vec<Rejection>,
    /// The truth of each observation kept (`Some(None)`: clutter), or `None` when any of them
    /// carries none; for scoring only.
    pub truth: Option<Vec<Option<u32>>>,
}

/// A scan as a filter input with the observations that passed, or why the whole scan is
/// refused.
pub fn validate_scan(
    scan: &Scan,
    limits: &InputLimits,
    ekf: &Ekf,
) -> Result<CheckedScan, Rejection> {
    if scan.observations.len() > limits.max_observations {
        return Err(Rejection::TooManyObservations);
    }
    let mut observations = Vec::with_capacity(scan.observations.len());
    let mut dropped = Vec::new();
    let mut truth = Some(Vec::with_capacity(scan.observations.len()));
    for o in scan.observations.iter() {
        match validate_observation(o, limits, ekf) {
            Ok(obs) => {
                observations.push(obs);
                truth = truth.zip(o.truth()).map(|(mut t, o)| {
                    t.push(o);
                    t
                });
            }
            Err(reason) => dropped.push(reason),
        }
    }
    Ok(CheckedScan {
        input: Input::Scan {
            stamp_ns: scan.stamp_ns,
            observations,
        },
        dropped,
        truth,
    })
}

/// The rejection an input the reorder buffer dropped counts as (`None`: before the run's
/// start, which is not an error).
fn reorder_reason(reason: DropReason) -> Option<Rejection> {
    match reason {
        DropReason::TooLate => Some(Rejection::StampTooOld),
        DropReason::DuplicateSeq => Some(Rejection::DuplicateSeq),
        DropReason::StampJump => Some(Rejection::StampJump),
        DropReason::BeforeStart => None,
    }
}

/// Validates odometry and queues it for the filter; returns whether it was queued.
pub fn queue_odometry(core: &mut Core, odometry: &Odometry, now: Instant) -> bool {
    let seq = odometry.seq;
    let input = match validate_odometry(odometry, &core.limits, core.source.is_unicycle()) {
        Ok(input) => input,
        Err(reason) => {
            core.rejections
                .refuse_message(reason, "odometry", seq, &format!("{odometry:?}"));
            return false;
        }
    };
    match core.reorder.push(Stream::Odometry, seq, input, now) {
        Ok(()) => true,
        Err(reason) => {
            if let Some(rejection) = reorder_reason(reason) {
                let detail = format!("stamp {} ns", odometry.stamp_ns);
                core.rejections
                    .refuse_message(rejection, "odometry", seq, &detail);
            }
            false
        }
    }
}

/// Validates a scan and queues what passes for the filter; returns whether it was queued.
pub fn queue_scan(core: &mut Core, scan: &Scan, now: Instant) -> bool {
    let checked = match validate_scan(scan, &core.limits, core.estimator.ekf()) {
        Ok(checked) => checked,
        Err(reason) => {
            let detail = format!("{} observations", scan.observations.len());
            core.rejections
                .refuse_message(reason, "scan", scan.seq, &detail);
            return false;
        }
    };
    match core
        .reorder
        .push(Stream::Scan, scan.seq, checked.input, now)
    {
        Ok(()) => {
            core.scoring.queued(scan.stamp_ns, scan.seq, checked.truth);
            for reason in checked.dropped {
                core.rejections.refuse(
                    reason,
                    "observation",
                    scan.seq,
                    "dropped, rest of scan used",
                );
            }
            true
        }
        Err(reason) => {
            if let Some(rejection) = reorder_reason(reason) {
                let detail = format!("stamp {} ns", scan.stamp_ns);
                core.rejections
                    .refuse_message(rejection, "scan", scan.seq, &detail);
            }
            false
        }
    }
}
