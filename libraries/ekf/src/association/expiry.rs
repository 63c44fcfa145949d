//! Map management: a confirmed landmark the filter created itself that keeps going unseen
//! where the sensor should see it is removed from the state.
//!
//! Provisional confirmation (k of the first n chances) lets clutter through now and then: when
//! the robot is uncertain its gates are wide and two false detections can fall in one. Such a
//! landmark is then never seen again. Likewise, when a loop closes with the pose off by more
//! than its covariance admits, the landmark the robot sees again is started anew and the old
//! one stops being matched. A real landmark in view is detected with probability `P_D`, so
//! `m` consecutive misses while it is surely in view have probability about `(1 − P_D)ᵐ`;
//! [`DEFAULT_EXPIRE_AFTER_MISSES`] = 5 makes that 10⁻⁵ at the simulator's `P_D` = 0.9, far
//! rarer than the clutter it removes.
//!
//! "Surely in view": the predicted range and bearing lie inside the sensor's limits by two
//! standard deviations of the landmark's position relative to the robot (marginal landmark
//! covariance plus the robot's position and heading covariance), so a landmark near the edge
//! of the view, or one the filter is unsure about, is never counted as missed.

use super::{AssociationConfig, FIRST_CREATED_ID, Fate};
use crate::filter::Ekf;
use std::collections::HashSet;

/// Consecutive in-view misses after which a confirmed landmark is removed.
pub const DEFAULT_EXPIRE_AFTER_MISSES: u32 = 5;

/// Where the sensor sees: range up to `max_range_m`, bearing within ±`fov_rad`/2.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorView {
    pub max_range_m: f64,
    pub fov_rad: f64,
}

/// Standard deviations of margin inside the view.
const MARGIN_SIGMAS: f64 = 2.0;

impl Ekf {
    /// Whether landmark `id` is predicted inside `view` from the current pose (no margin).
    pub(crate) fn in_view(&self, id: u32, view: &SensorView) -> bool {
        let Some((position, _)) = self.landmark_now(id) else {
            return false;
        };
        self.config
            .sensor
            .predict(&self.state.pose(), &position)
            .is_some_and(|pred| {
                pred.z[0] <= view.max_range_m && pred.z[1].abs() <= 0.5 * view.fov_rad
            })
    }

    /// Whether confirmed landmark `id` is inside `view` with margin, from the current pose.
    fn surely_in_view(&self, id: u32, view: &SensorView) -> bool {
        let Some((position, cov)) = self.landmark_now(id) else {
            return false;
        };
        let pose = self.state.pose();
        let pose_cov = self.state.pose_cov();
        let Some(pred) = self.config.sensor.predict(&pose, &position) else {
            return false;
        };
        let (range, bearing) = (pred.z[0], pred.z[1]);
        let sigma_m = (cov.trace() + pose_cov[(0, 0)] + pose_cov[(1, 1)])
            .max(0.0)
            .sqrt()
            + self.range_sigma_at(range);
        let margin = MARGIN_SIGMAS * sigma_m;
        if range <= margin || range + margin >= view.max_range_m {
            return false;
        }
        let sigma_rad =
            sigma_m / range + pose_cov[(2, 2)].max(0.0).sqrt() + self.config.bearing_sigma_rad;
        bearing.abs() + MARGIN_SIGMAS * sigma_rad < 0.5 * view.fov_rad
    }

    /// After a scan's association: counts the misses of the confirmed landmarks surely in view
    /// and removes those missed too often in a row.
    pub(crate) fn expire_unseen(&mut self, fates: &[Fate], config: &AssociationConfig) {
        let Some(view) = config.view else { return };
        let seen: HashSet<u32> = fates.iter().filter_map(Fate::landmark_id).collect();
        let candidates: Vec<u32> = self
            .state
            .landmark_ids()
            .iter()
            .copied()
            .filter(|&id| id >= FIRST_CREATED_ID && !self.provisional.is_tentative(id))
            .collect();
        let mut expired = Vec::new();
        for id in candidates {
            if seen.contains(&id) {
                self.misses_in_view.remove(&id);
            } else if self.surely_in_view(id, &view) {
                let misses = self.misses_in_view.entry(id).or_default();
                *misses += 1;
                if *misses >= config.expire_after_misses {
                    expired.push(id);
                }
            }
        }
        for id in expired {
            self.misses_in_view.remove(&id);
            self.first_estimates.landmarks.remove(&id);
            if self.remove_landmark(id) {
                self.counters.landmarks_removed += 1;
            }
        }
    }
}
