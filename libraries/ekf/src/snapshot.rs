//! The estimator's complete state as plain data, for checkpoints: everything that changes while
//! it runs (mode, mean, covariance, landmark registry, fixed map, tentative landmarks,
//! association bookkeeping, counters, clock and control in force). What does not change (the
//! motion model, the noise and gate configuration) comes from a freshly built filter that the
//! snapshot is restored into; the snapshot carries the configuration only to check that it is
//! the same filter.
//!
//! A restored estimator processes the following inputs exactly like the one that was
//! snapshotted (a test checks it bit for bit).

use crate::association::AssociationConfig;
use crate::association::provisional::Provisional;
use crate::filter::{Counters, Ekf, FilterConfig, Mode};
use crate::health::HealthMonitor;
use crate::map::{LandmarkMap, MapLandmark};
use crate::pipeline::Estimator;
use crate::state::EkfState;
use nalgebra::{DMatrix, DVector, Matrix2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// One landmark of the fixed map: id, position, row-major 2×2 covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapEntry {
    pub id: u32,
    pub position_m: [f64; 2],
    pub cov_m2: [f64; 4],
}

/// The filter's changing state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EkfSnapshot {
    pub mode: Mode,
    /// Checked against the filter restored into, never applied.
    pub config: FilterConfig,
    pub association: AssociationConfig,
    pub mean: Vec<f64>,
    /// Row-major, `mean.len()²`.
    pub cov: Vec<f64>,
    /// Landmark ids in slot order.
    pub ids: Vec<u32>,
    pub fixed_map: Vec<MapEntry>,
    pub counters: Counters,
    pub provisional: Provisional,
    pub next_landmark_id: u32,
    pub scans_seen: u64,
    /// Sorted by id (the filter keeps hash maps; their order never matters).
    pub last_matched_scan: Vec<(u32, u64)>,
    pub reacquire_votes: Vec<(u32, u32)>,
    /// (Absent in snapshots made before landmark expiry: none counted.)
    #[serde(default)]
    pub misses_in_view: Vec<(u32, u32)>,
    /// Pairs of landmarks matched in one scan (`a < b`, sorted).
    #[serde(default)]
    pub seen_together: Vec<(u32, u32)>,
    /// First-estimates linearisation points: the last predicted pose and each landmark's
    /// first position (sorted by id).
    #[serde(default)]
    pub predicted_pose: Option<[f64; 3]>,
    #[serde(default)]
    pub first_landmarks: Vec<(u32, [f64; 2])>,
    /// Heading rate of the last prediction (for the stamp-jitter term of R).
    #[serde(default)]
    pub heading_rate_radps: f64,
}

/// [`Estimator`]: the filter plus its clock, the control in force and its counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSnapshot {
    pub ekf: EkfSnapshot,
    pub last_stamp_ns: Option<u64>,
    pub control: [f64; 2],
    pub inputs_processed: u64,
    pub inputs_refused: u64,
    /// The odometry's scales (absent in snapshots made before they were estimated: off).
    #[serde(default)]
    pub odometry_scale: crate::odometry_scale::OdometryScale,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SnapshotError {
    #[error("the snapshot was taken with another filter configuration ({0})")]
    ConfigMismatch(&'static str),
    #[error("inconsistent snapshot: {0}")]
    Inconsistent(String),
}

fn sorted<V: Copy>(map: &std::collections::HashMap<u32, V>) -> Vec<(u32, V)> {
    let mut v: Vec<(u32, V)> = map.iter().map(|(&k, &v)| (k, v)).collect();
    v.sort_by_key(|(k, _)| *k);
    v
}

impl Estimator {
    /// Everything needed to continue later exactly from here.
    pub fn snapshot(&self) -> EstimatorSnapshot {
        let ekf = &self.ekf;
        let state = ekf.state();
        let d = state.dim();
        EstimatorSnapshot {
            ekf: EkfSnapshot {
                mode: ekf.mode,
                config: ekf.config,
                association: ekf.association,
                mean: state.mean().iter().copied().collect(),
                cov: {
                    let cov = ekf.covariance_now();
                    (0..d * d).map(|k| cov[(k / d, k % d)]).collect()
                },
                ids: state.landmark_ids().to_vec(),
                fixed_map: ekf
                    .fixed_map
                    .iter()
                    .map(|l| MapEntry {
                        id: l.id,
                        position_m: [l.position_m[0], l.position_m[1]],
                        cov_m2: [
                            l.cov_m2[(0, 0)],
                            l.cov_m2[(0, 1)],
                            l.cov_m2[(1, 0)],
                            l.cov_m2[(1, 1)],
                        ],
                    })
                    .collect(),
                counters: ekf.counters,
                provisional: ekf.provisional.clone(),
                next_landmark_id: ekf.next_landmark_id,
                scans_seen: ekf.scans_seen,
                last_matched_scan: sorted(&ekf.last_matched_scan),
                reacquire_votes: sorted(&ekf.reacquire_votes),
                misses_in_view: sorted(&ekf.misses_in_view),
                seen_together: ekf.seen_together.pairs(),
                predicted_pose: ekf
                    .first_estimates
                    .predicted_pose
                    .map(|p| [p[0], p[1], p[2]]),
                first_landmarks: {
                    let mut v: Vec<_> = ekf
                        .first_estimates
                        .landmarks
                        .iter()
                        .map(|(&id, p)| (id, [p[0], p[1]]))
                        .collect();
                    v.sort_by_key(|&(id, _)| id);
                    v
                },
                heading_rate_radps: ekf.heading_rate_radps,
            },
            last_stamp_ns: self.last_stamp_ns,
            control: [self.control[0], self.control[1]],
            inputs_processed: self.inputs_processed,
            inputs_refused: self.inputs_refused,
            odometry_scale: self.odometry_scale.clone(),
        }
    }

    /// Puts `snapshot` into `ekf`, a freshly built filter with the same configuration.
    /// Everything is checked before anything is applied: on error nothing is half loaded.
    pub fn restore(mut ekf: Ekf, snapshot: &EstimatorSnapshot) -> Result<Self, SnapshotError> {
        // The state is replaced whole: no compressed interval may go on over it.
        ekf.settle();
        let s = &snapshot.ekf;
        if s.config != ekf.config {
            return Err(SnapshotError::ConfigMismatch(
                "sensor noise, gate or geometry",
            ));
        }
        let bad = |what: &str| SnapshotError::Inconsistent(what.to_owned());
        let d = s.mean.len();
        if s.cov.len() != d * d {
            return Err(bad("covariance size does not match the mean"));
        }
        if !s.mean.iter().chain(&s.cov).all(|v| v.is_finite())
            || !snapshot.control.iter().all(|v| v.is_finite())
            || !s.predicted_pose.iter().flatten().all(|v| v.is_finite())
            || !s
                .first_landmarks
                .iter()
                .all(|(_, p)| p.iter().all(|v| v.is_finite()))
            || !s.heading_rate_radps.is_finite()
        {
            return Err(bad("non-finite numbers"));
        }
        let state = EkfState::from_parts(
            DVector::from_column_slice(&s.mean),
            DMatrix::from_row_slice(d, d, &s.cov),
            s.ids.clone(),
        )
        .map_err(bad)?;
        let mut fixed_map = LandmarkMap::new();
        for l in &s.fixed_map {
            fixed_map
                .insert(MapLandmark {
                    id: l.id,
                    position_m: Vector2::from(l.position_m),
                    cov_m2: Matrix2::from_row_slice(&l.cov_m2),
                })
                .map_err(|e| SnapshotError::Inconsistent(format!("fixed map: {e}")))?;
        }
        if s.mode == Mode::Localization && state.landmark_count() > 0 {
            return Err(bad("landmarks in the state in localization mode"));
        }
        ekf.set_association(s.association);
        ekf.mode = s.mode;
        ekf.state = state;
        ekf.fixed_map = fixed_map;
        ekf.counters = s.counters;
        ekf.provisional = s.provisional.clone();
        ekf.next_landmark_id = s.next_landmark_id;
        ekf.scans_seen = s.scans_seen;
        ekf.last_matched_scan = s.last_matched_scan.iter().copied().collect();
        ekf.reacquire_votes = s.reacquire_votes.iter().copied().collect();
        ekf.misses_in_view = s.misses_in_view.iter().copied().collect();
        ekf.seen_together = crate::association::SeenTogether::from_pairs(&s.seen_together);
        ekf.first_estimates.predicted_pose = s.predicted_pose.map(Vector3::from);
        ekf.first_estimates.landmarks = s
            .first_landmarks
            .iter()
            .map(|&(id, p)| (id, Vector2::from(p)))
            .collect();
        ekf.heading_rate_radps = s.heading_rate_radps;
        ekf.reacquire_votes_this_scan.clear();
        ekf.reacquire_held_this_scan.clear();
        Ok(Self {
            ekf,
            last_stamp_ns: snapshot.last_stamp_ns,
            control: Vector2::from(snapshot.control),
            inputs_processed: snapshot.inputs_processed,
            inputs_refused: snapshot.inputs_refused,
            // The health window starts afresh: it judges the innovations seen from here on.
            health: HealthMonitor::default(),
            pose_inflations: 0,
            recovery: crate::recovery::RecoveryConfig::default(),
            recent: Default::default(),
            recoveries: 0,
            health_time_s: Default::default(),
            health_now: crate::health::Health::Ok,
            odometry_scale: snapshot.odometry_scale.clone(),
        })
    }
}
