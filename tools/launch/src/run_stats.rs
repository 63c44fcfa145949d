//! The run as the launcher has seen it: the latest estimate, the sim rate, the error against
//! ground truth and its running scores. Pure bookkeeping; `watch` feeds it what it reads.

use std::collections::VecDeque;

use kalmap_ekf::HealthTime;
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::nees::pose_nees;
use kalmap_protocol::{Estimate, EstimatorMode, Health};
use nalgebra::{Matrix3, Vector3};

use crate::truth_match::{PoseEstimate, TruthMatcher};

/// The rate (× real time) is measured over this much wall time.
const RATE_WINDOW_S: f64 = 5.0;

/// The scalars of one estimate the launcher shows (an `Estimate` is ~112 KiB: never copied).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateSample {
    pub stamp_ns: u64,
    pub seq: u64,
    pub estimator_instance: u64,
    pub mode: u32,
    pub health: u32,
    pub pose: Vector3<f64>,
    pub pose_cov: [f64; 9],
    pub landmarks: u64,
    pub inputs_dropped: u64,
}

impl From<&Estimate> for EstimateSample {
    fn from(e: &Estimate) -> Self {
        Self {
            stamp_ns: e.stamp_ns,
            seq: e.seq,
            estimator_instance: e.estimator_instance,
            mode: e.mode,
            health: e.health.state,
            pose: Vector3::new(e.x_m, e.y_m, e.theta_rad),
            pose_cov: e.pose_cov,
            landmarks: e.landmarks_total,
            inputs_dropped: e.inputs_dropped,
        }
    }
}

impl EstimateSample {
    /// The mode's name, or the raw code of an unknown one.
    pub fn mode_name(&self) -> String {
        EstimatorMode::try_from(self.mode)
            .map_or_else(|_| format!("unknown({})", self.mode), |m| m.to_string())
    }

    pub fn health(&self) -> Option<Health> {
        Health::try_from(self.health).ok()
    }

    /// σ of the position as one length: √(σx² + σy²), the RMS of the position error the
    /// filter expects, comparable with the error against ground truth. NaN if not finite.
    pub fn sigma_position_m(&self) -> f64 {
        (self.pose_cov[0] + self.pose_cov[4]).max(0.0).sqrt()
    }

    pub fn sigma_heading_rad(&self) -> f64 {
        self.pose_cov[8].max(0.0).sqrt()
    }
}

/// Error of an estimate against the truth of its stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseError {
    pub position_m: f64,
    /// Wrapped to (−π, π].
    pub heading_rad: f64,
}

impl PoseError {
    fn of(pose: &Vector3<f64>, truth: &Vector3<f64>) -> Self {
        Self {
            position_m: (pose.fixed_rows::<2>(0) - truth.fixed_rows::<2>(0)).norm(),
            heading_rad: wrap_angle(pose[2] - truth[2]),
        }
    }
}

#[derive(Debug, Default)]
pub struct RunStats {
    latest: Option<EstimateSample>,
    first_stamp_ns: Option<u64>,
    /// (wall s, estimate stamp) over the last [`RATE_WINDOW_S`].
    rate_window: VecDeque<(f64, u64)>,
    /// The stamp of a replay's last control (from the robot's odometry).
    replay_end_ns: Option<u64>,
    matcher: TruthMatcher,
    latest_error: Option<PoseError>,
    squared_position_error_sum: f64,
    matched: u64,
    nees_sum: f64,
    nees_count: u64,
    health: HealthTime,
    estimates_seen: u64,
    /// Estimates the launcher did not read (seq gaps: it loses samples rather than slow the
    /// estimator).
    estimates_missed: u64,
}

impl RunStats {
    /// One estimate, read at `wall_s` since the launch.
    pub fn estimate(&mut self, e: EstimateSample, wall_s: f64) {
        if let Some(prev) = &self.latest {
            if prev.estimator_instance == e.estimator_instance && e.seq > prev.seq {
                self.estimates_missed += e.seq - prev.seq - 1;
            }
            // The previous verdict holds until this estimate (as `kalmap eval` counts it).
            if e.stamp_ns > prev.stamp_ns
                && let Some(h) = prev.health()
            {
                self.health.add(
                    kalmap_wire::ekf_health(h),
                    (e.stamp_ns - prev.stamp_ns) as f64 * 1e-9,
                );
            }
        }
        self.first_stamp_ns.get_or_insert(e.stamp_ns);
        self.estimates_seen += 1;
        self.rate_window.push_back((wall_s, e.stamp_ns));
        while self
            .rate_window
            .front()
            .is_some_and(|(w, _)| wall_s - w > RATE_WINDOW_S)
        {
            self.rate_window.pop_front();
        }
        self.matcher.estimate(PoseEstimate {
            stamp_ns: e.stamp_ns,
            pose: e.pose,
            pose_cov: e.pose_cov,
        });
        self.latest = Some(e);
        self.score();
    }

    /// One ground-truth sample (`x_m, y_m, θ_rad`).
    pub fn truth(&mut self, stamp_ns: u64, pose: Vector3<f64>) {
        self.matcher.truth(stamp_ns, pose);
        self.score();
    }

    /// A replay's end stamp, as the robot's odometry carries it (0: no known end).
    pub fn replay_end(&mut self, end_stamp_ns: u64) {
        if end_stamp_ns > 0 {
            self.replay_end_ns = Some(end_stamp_ns);
        }
    }

    fn score(&mut self) {
        for (e, t) in self.matcher.matched() {
            let err = PoseError::of(&e.pose, &t);
            self.squared_position_error_sum += err.position_m * err.position_m;
            self.matched += 1;
            if let Some(n) = pose_nees(&e.pose, &t, &Matrix3::from_row_slice(&e.pose_cov))
                .filter(|n| n.is_finite())
            {
                self.nees_sum += n;
                self.nees_count += 1;
            }
            self.latest_error = Some(err);
        }
    }

    pub fn latest(&self) -> Option<&EstimateSample> {
        self.latest.as_ref()
    }

    /// Sim time since the first estimate, s.
    pub fn sim_s(&self) -> Option<f64> {
        let e = self.latest.as_ref()?;
        Some(e.stamp_ns.saturating_sub(self.first_stamp_ns?) as f64 * 1e-9)
    }

    /// Sim seconds per wall second over the last few seconds; `None` before two estimates
    /// a moment apart.
    pub fn rate(&self) -> Option<f64> {
        let (w0, s0) = *self.rate_window.front()?;
        let (w1, s1) = *self.rate_window.back()?;
        (w1 - w0 >= 0.5 && s1 >= s0).then(|| (s1 - s0) as f64 * 1e-9 / (w1 - w0))
    }

    /// How far a replay has got, 0..=1, with its length in sim seconds; `None` without a
    /// known end.
    pub fn replay(&self) -> Option<(f64, f64)> {
        let end = self.replay_end_ns?;
        let first = self.first_stamp_ns?;
        let now = self.latest.as_ref()?.stamp_ns;
        let total_s = end.saturating_sub(first) as f64 * 1e-9;
        let done_s = now.saturating_sub(first) as f64 * 1e-9;
        (total_s > 0.0).then(|| ((done_s / total_s).clamp(0.0, 1.0), total_s))
    }

    /// The latest estimate's error against ground truth, once truth has been matched.
    pub fn latest_error(&self) -> Option<PoseError> {
        self.latest_error
    }

    /// Position RMSE over every matched estimate, m.
    pub fn position_rmse_m(&self) -> Option<f64> {
        (self.matched > 0).then(|| (self.squared_position_error_sum / self.matched as f64).sqrt())
    }

    pub fn nees_mean(&self) -> Option<f64> {
        (self.nees_count > 0).then(|| self.nees_sum / self.nees_count as f64)
    }

    pub fn matched(&self) -> u64 {
        self.matched
    }

    /// Sim time in each health state (the previous verdict holds until the next estimate).
    pub fn health_time(&self) -> HealthTime {
        self.health
    }

    pub fn estimates_seen(&self) -> u64 {
        self.estimates_seen
    }

    pub fn estimates_missed(&self) -> u64 {
        self.estimates_missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, stamp_s: f64, x: f64, health: Health) -> EstimateSample {
        EstimateSample {
            stamp_ns: (stamp_s * 1e9) as u64,
            seq,
            estimator_instance: 7,
            mode: EstimatorMode::Slam.as_u32(),
            health: health.as_u32(),
            pose: Vector3::new(x, 0.0, 0.0),
            pose_cov: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0001],
            landmarks: 3,
            inputs_dropped: 0,
        }
    }

    #[test]
    fn scores_against_the_truth_of_the_same_stamp() {
        let mut s = RunStats::default();
        for k in 0..10u64 {
            let t = k as f64 * 0.1;
            s.truth((t * 1e9) as u64, Vector3::new(0.0, 0.0, 0.0));
            // Position error 0.1 m on every other estimate, 0 on the others.
            let x = if k % 2 == 0 { 0.1 } else { 0.0 };
            s.estimate(sample(k, t, x, Health::Ok), t);
        }
        assert_eq!(s.matched(), 10);
        let rmse = s.position_rmse_m().expect("scored");
        assert!((rmse - (0.005f64).sqrt()).abs() < 1e-12, "{rmse}");
        assert_eq!(s.latest_error().map(|e| e.position_m), Some(0.0));
        // NEES of 0.1 m with σ 0.1 m is 1, of no error 0.
        let nees = s.nees_mean().expect("scored");
        assert!((nees - 0.5).abs() < 1e-9, "{nees}");
        assert!((s.rate().expect("rate") - 1.0).abs() < 1e-9);
        assert!((s.sim_s().expect("sim") - 0.9).abs() < 1e-9);
    }

    #[test]
    fn health_time_counts_the_previous_verdict_and_seq_gaps_are_missed() {
        let mut s = RunStats::default();
        s.estimate(sample(0, 0.0, 0.0, Health::Ok), 0.0);
        s.estimate(sample(1, 2.0, 0.0, Health::Degraded), 0.1);
        s.estimate(sample(5, 3.0, 0.0, Health::Lost), 0.2);
        s.estimate(sample(6, 3.5, 0.0, Health::Ok), 0.3);
        let h = s.health_time();
        assert_eq!(h.ok_s, 2.0);
        assert_eq!(h.degraded_s, 1.0);
        assert_eq!(h.lost_s, 0.5);
        assert_eq!(s.estimates_missed(), 3);
        assert_eq!(s.position_rmse_m(), None, "no ground truth");
        assert_eq!(s.replay(), None, "no known end");
        s.replay_end((7.0 * 1e9) as u64);
        let (done, total_s) = s.replay().expect("a replay");
        assert!((done - 0.5).abs() < 1e-9 && (total_s - 7.0).abs() < 1e-9);
    }
}
