//! Protocol messages as filter inputs: the one conversion both the estimator (after its
//! checks against its limits and its mode) and the tools that re-run the filter over a
//! recording apply, so the two cannot read a message differently.

use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Input, UNKNOWN_ID};
use kalmap_protocol::{ControlKind, Odometry, Rejection, Sighting};
use nalgebra::Vector2;
use std::f64::consts::PI;

/// Odometry as the input of a filter that predicts with `kind`: the control `(v, ω)` of a
/// unicycle or `(speed, steering)` of a car. Refused: a field that is not finite, or another
/// control kind.
pub fn odometry_input(odometry: &Odometry, kind: ControlKind) -> Result<Input, Rejection> {
    Ok(Input::Control {
        stamp_ns: odometry.stamp_ns,
        control: control(odometry, kind)?,
    })
}

/// The control of [`odometry_input`].
pub fn control(odometry: &Odometry, kind: ControlKind) -> Result<Vector2<f64>, Rejection> {
    let o = odometry;
    if ![o.v_mps, o.omega_radps, o.steer_rad]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(Rejection::NonFinite);
    }
    if !o.control_kind().is_ok_and(|k| k == kind) {
        return Err(Rejection::MotionModelMismatch);
    }
    let second = match kind {
        ControlKind::Unicycle => o.omega_radps,
        ControlKind::Ackermann => o.steer_rad,
    };
    Ok(Vector2::new(o.v_mps, second))
}

/// A sighting as the filter's observation (an id-less one with [`UNKNOWN_ID`]). Refused: not
/// finite, a negative range, a range of zero or beyond `max_range_m`, a bearing outside
/// (−π, π].
pub fn observation(o: &Sighting, max_range_m: f64) -> Result<Observation, Rejection> {
    if !(o.range_m.is_finite() && o.bearing_rad.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    if o.range_m < 0.0 {
        return Err(Rejection::RangeNegative);
    }
    if o.range_m == 0.0 || o.range_m > max_range_m {
        return Err(Rejection::RangeOutOfLimits);
    }
    if !(o.bearing_rad > -PI && o.bearing_rad <= PI) {
        return Err(Rejection::BearingOutOfRange);
    }
    let landmark_id = if o.has_id() {
        o.landmark_id
    } else {
        UNKNOWN_ID
    };
    Ok(Observation {
        landmark_id,
        z: RangeBearing {
            range_m: o.range_m,
            bearing_rad: o.bearing_rad,
        },
    })
}
