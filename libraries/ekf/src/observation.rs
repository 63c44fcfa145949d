//! Range-bearing observation of a point landmark, its inverse, and their Jacobians.
//!
//! The sensor sits at `offset_m` in `base_link` (x forward, y left) with its axes aligned to the
//! body. Bearings are counter-clockwise from the body x axis and wrapped to (−π, π].

use crate::angle::wrap_angle;
use nalgebra::{Matrix2, Matrix2x3, Vector2, Vector3};

/// Below this range (m) an observation carries no usable bearing and is refused.
const MIN_RANGE_M: f64 = 1e-6;

/// One range-bearing measurement.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RangeBearing {
    pub range_m: f64,
    pub bearing_rad: f64,
}

impl RangeBearing {
    pub fn as_vector(&self) -> Vector2<f64> {
        Vector2::new(self.range_m, self.bearing_rad)
    }
}

/// A predicted measurement with its Jacobians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedObservation {
    /// (range_m, bearing_rad).
    pub z: Vector2<f64>,
    /// ∂z / ∂(x, y, θ).
    pub jac_pose: Matrix2x3<f64>,
    /// ∂z / ∂(l_x, l_y).
    pub jac_landmark: Matrix2<f64>,
}

/// A landmark position from a measurement, with Jacobians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialisedLandmark {
    pub position: Vector2<f64>,
    /// ∂l / ∂(x, y, θ).
    pub jac_pose: Matrix2x3<f64>,
    /// ∂l / ∂(range, bearing).
    pub jac_measurement: Matrix2<f64>,
}

/// The range-bearing sensor model.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RangeBearingModel {
    /// Sensor position in `base_link`, metres.
    pub offset_m: [f64; 2],
}

impl RangeBearingModel {
    pub fn new(offset_m: [f64; 2]) -> Self {
        Self { offset_m }
    }

    /// Sensor position in the map frame and its derivative with respect to θ.
    fn sensor_position(&self, pose: &Vector3<f64>) -> (Vector2<f64>, Vector2<f64>) {
        let (s, c) = pose[2].sin_cos();
        let [ox, oy] = self.offset_m;
        let position = Vector2::new(pose[0] + c * ox - s * oy, pose[1] + s * ox + c * oy);
        let d_dtheta = Vector2::new(-s * ox - c * oy, c * ox - s * oy);
        (position, d_dtheta)
    }

    /// Predicts the measurement of `landmark` from `pose`; `None` when the landmark sits on the sensor.
    pub fn predict(
        &self,
        pose: &Vector3<f64>,
        landmark: &Vector2<f64>,
    ) -> Option<PredictedObservation> {
        let (sensor, dsensor_dtheta) = self.sensor_position(pose);
        let d = landmark - sensor;
        let q = d.norm_squared();
        let r = q.sqrt();
        if r.is_nan() || r <= MIN_RANGE_M {
            return None;
        }
        let bearing = wrap_angle(d[1].atan2(d[0]) - pose[2]);
        let dr_dl = Vector2::new(d[0] / r, d[1] / r);
        let db_dl = Vector2::new(-d[1] / q, d[0] / q);
        let jac_landmark = Matrix2::new(dr_dl[0], dr_dl[1], db_dl[0], db_dl[1]);
        // ∂/∂p = −∂/∂l; ∂/∂θ through the sensor position, and −1 on the bearing.
        let dr_dtheta = -dr_dl.dot(&dsensor_dtheta);
        let db_dtheta = -db_dl.dot(&dsensor_dtheta) - 1.0;
        let jac_pose = Matrix2x3::new(
            -dr_dl[0], -dr_dl[1], dr_dtheta, //
            -db_dl[0], -db_dl[1], db_dtheta,
        );
        Some(PredictedObservation {
            z: Vector2::new(r, bearing),
            jac_pose,
            jac_landmark,
        })
    }

    /// The inverse model: where a landmark measured as `z` from `pose` is.
    pub fn initialise(&self, pose: &Vector3<f64>, z: &RangeBearing) -> InitialisedLandmark {
        let (sensor, dsensor_dtheta) = self.sensor_position(pose);
        let (s, c) = (pose[2] + z.bearing_rad).sin_cos();
        let r = z.range_m;
        let position = sensor + Vector2::new(r * c, r * s);
        let jac_pose = Matrix2x3::new(
            1.0,
            0.0,
            dsensor_dtheta[0] - r * s, //
            0.0,
            1.0,
            dsensor_dtheta[1] + r * c,
        );
        let jac_measurement = Matrix2::new(c, -r * s, s, r * c);
        InitialisedLandmark {
            position,
            jac_pose,
            jac_measurement,
        }
    }
}
