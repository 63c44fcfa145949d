//! A waypoint-following controller: constant speed, turn rate proportional to the heading
//! error, clamped.

use kalmap_ekf::angle::wrap_angle;
use nalgebra::{Vector2, Vector3};

#[derive(Debug, Clone)]
pub struct WaypointController {
    waypoints: Vec<Vector2<f64>>,
    next: usize,
    speed_mps: f64,
    max_turn_rate_radps: f64,
    heading_gain: f64,
    reach_radius_m: f64,
}

impl WaypointController {
    pub fn new(
        waypoints: Vec<Vector2<f64>>,
        speed_mps: f64,
        max_turn_rate_radps: f64,
        reach_radius_m: f64,
    ) -> Self {
        Self {
            waypoints,
            next: 0,
            speed_mps,
            max_turn_rate_radps,
            heading_gain: 2.0,
            reach_radius_m,
        }
    }

    /// The control for the pose, or `None` once the last waypoint is reached.
    pub fn control(&mut self, pose: &Vector3<f64>) -> Option<Vector2<f64>> {
        let position = pose.fixed_rows::<2>(0).into_owned();
        while let Some(target) = self.waypoints.get(self.next) {
            if (target - position).norm() > self.reach_radius_m {
                break;
            }
            self.next += 1;
        }
        let target = self.waypoints.get(self.next)?;
        let d = target - position;
        let error = wrap_angle(d[1].atan2(d[0]) - pose[2]);
        let omega =
            (self.heading_gain * error).clamp(-self.max_turn_rate_radps, self.max_turn_rate_radps);
        Some(Vector2::new(self.speed_mps, omega))
    }

    /// Index of the waypoint being driven to.
    pub fn next_waypoint(&self) -> usize {
        self.next
    }
}
