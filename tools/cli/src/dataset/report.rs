//! Scoring a dataset run: the core's JSON keys plus dataset-only ones.

use super::align::{MapAlignment, map_alignment};
use super::{DatasetRun, DatasetSpec};
use crate::sim_eval::EvalReport;
use kalmap_datasets::interp::PoseTrack;
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::{LandmarkMap, Mode};
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// The JSON report of a dataset run: every key of the simulator's [`EvalReport`] (position and
/// heading figures are `null` without robot ground truth) plus the dataset keys.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DatasetReport {
    #[serde(flatten)]
    pub core: EvalReport,
    /// Map RMSE after a rigid 2-D alignment of the estimate to the true landmarks.
    pub aligned_landmark_rmse_m: Option<f64>,
    /// What that alignment takes out: how far the estimated map is turned against the truth
    /// about its centroid (counter-clockwise positive), and how far its centroid is off.
    pub map_rotation_rad: Option<f64>,
    pub map_offset_m: Option<f64>,
    /// Position RMSE against the GPS fixes inside the estimate's span.
    pub gps_rmse_m: Option<f64>,
    /// The same without the GPS glitches (fixes implying a speed the vehicle cannot reach),
    /// and the median error over every fix: figures a few gross fixes cannot move.
    pub gps_rmse_clean_m: Option<f64>,
    pub gps_median_m: Option<f64>,
    /// GPS fixes taken for glitches.
    pub gps_glitches: usize,
    /// Record stamps inside the ground-truth span (the ones scored).
    pub scored_steps: usize,
    /// Landmarks in the final map that are not in the landmark truth.
    pub landmarks_unmatched: usize,
    /// How slam updated P: `dense` or `compressed` (`--covariance`), and the compressed
    /// filter's global updates (0 for dense).
    pub covariance: String,
    pub global_updates: u64,
    /// How the update was made (`--linearisation`; the iterated update's Gauss–Newton steps;
    /// the Cauchy loss's half-weight NIS, 0 for none): the figures depend on them.
    pub linearisation: String,
    pub update_iterations: u32,
    pub cauchy_half_weight_nis: f64,
    /// Known errata of the files the reader corrected (`--as-published`: none).
    pub errata_fixed: Vec<String>,
    /// What the reader read, dropped and repaired (MRCLAM: rows, sightings, barcodes it does
    /// not know; Victoria Park: detections); empty for a recording.
    pub reader: BTreeMap<String, usize>,
    /// The configuration file the run read (`--dataset-config`), or `defaults` (the caller
    /// says; [`score`] does not know).
    pub dataset_config: String,
    /// The odometry's scales estimated online (speed, turn rate or steering), and their σ;
    /// `null` when they are not estimated.
    pub odometry_scale: Option<[f64; 2]>,
    pub odometry_scale_sigma: Option<[f64; 2]>,
}

impl DatasetReport {
    /// The keys a rigid alignment of the map fills (`None`: no map to align).
    pub fn set_map_alignment(&mut self, alignment: Option<MapAlignment>) {
        self.aligned_landmark_rmse_m = alignment.map(|a| a.aligned_rmse_m);
        self.map_rotation_rad = alignment.map(|a| a.rotation_rad);
        self.map_offset_m = alignment.map(|a| a.offset_m.norm());
    }
}

/// A GPS fix implying, to its fixes before and after, a speed the vehicle cannot reach: 1.5×
/// the fastest its odometry reports. The fix jumped, not the vehicle (a glitch). Fixes without
/// both neighbours are kept.
pub(crate) fn gps_glitches(gps: &[(u64, nalgebra::Vector2<f64>)], max_speed_mps: f64) -> Vec<bool> {
    let limit = 1.5 * max_speed_mps;
    let speed = |a: &(u64, nalgebra::Vector2<f64>), b: &(u64, nalgebra::Vector2<f64>)| {
        let dt_s = a.0.abs_diff(b.0) as f64 * 1e-9;
        (a.1 - b.1).norm() / dt_s.max(1e-9)
    };
    (0..gps.len())
        .map(|i| {
            i > 0
                && i + 1 < gps.len()
                && speed(&gps[i], &gps[i - 1]) > limit
                && speed(&gps[i], &gps[i + 1]) > limit
        })
        .collect()
}

/// The fastest forward speed any control input reports, m/s.
fn max_control_speed_mps(inputs: &[kalmap_ekf::Input]) -> f64 {
    inputs
        .iter()
        .filter_map(|i| match i {
            kalmap_ekf::Input::Control { control, .. } => Some(control[0].abs()),
            kalmap_ekf::Input::Scan { .. } => None,
        })
        .fold(0.0, f64::max)
}

/// The median; `None` for no values.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

/// Root mean square; `None` for no values.
pub(crate) fn rms(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v * v;
        n += 1;
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// The errors of a map against the landmark truth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapErrors {
    /// Landmark RMSE, unaligned.
    pub rmse_m: Option<f64>,
    /// What a rigid alignment takes out and leaves.
    pub alignment: Option<MapAlignment>,
    /// Mapped landmarks without a truth.
    pub unmatched: usize,
}

/// The errors of `map` against `truth`.
pub fn map_errors(map: &LandmarkMap, truth: &LandmarkMap) -> MapErrors {
    let pairs: Vec<_> = map
        .iter()
        .filter_map(|l| truth.get(l.id).map(|t| (l.position_m, t.position_m)))
        .collect();
    MapErrors {
        rmse_m: rms(pairs.iter().map(|(e, t)| (e - t).norm())),
        alignment: map_alignment(&pairs),
        unmatched: map.len() - pairs.len(),
    }
}

pub fn score(spec: &DatasetSpec, run: &DatasetRun) -> DatasetReport {
    let ekf = run.estimator.ekf();
    let c = ekf.counters();
    let slam = ekf.mode() != Mode::Localization;
    let scored: Vec<(Vector3<f64>, &super::PoseRecord)> = match &spec.truth {
        Some(truth) => run
            .records
            .iter()
            .filter_map(|r| truth.at(r.stamp_ns).map(|t| (t, r)))
            .collect(),
        None => Vec::new(),
    };
    let position_error = |(t, r): &(Vector3<f64>, &super::PoseRecord)| {
        (r.pose.fixed_rows::<2>(0) - t.fixed_rows::<2>(0)).norm()
    };
    let nees = |(t, r): &(Vector3<f64>, &super::PoseRecord)| {
        crate::nees::pose_nees(&r.pose, t, &r.pose_cov).unwrap_or(f64::INFINITY)
    };
    let map = ekf.current_map();
    let map_errors = match (&spec.landmark_truth, slam) {
        (Some(truth), true) => map_errors(&map, truth),
        _ => MapErrors::default(),
    };
    let gps_errors: Vec<(f64, bool)> = if spec.gps.is_empty() || run.records.len() < 2 {
        Vec::new()
    } else {
        let track = PoseTrack::new(run.records.iter().map(|r| (r.stamp_ns, r.pose)).collect());
        let glitch = gps_glitches(&spec.gps, max_control_speed_mps(&spec.inputs));
        spec.gps
            .iter()
            .zip(glitch)
            .filter_map(|((t, p), g)| track.at(*t).map(|e| ((e.fixed_rows::<2>(0) - p).norm(), g)))
            .collect()
    };
    let gps_rmse = rms(gps_errors.iter().map(|e| e.0));
    let gps_rmse_clean = rms(gps_errors.iter().filter(|e| !e.1).map(|e| e.0));
    let gps_median = median(gps_errors.iter().map(|e| e.0).collect());
    let nan_if_none = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let core = EvalReport {
        association: None,
        position_rmse_m: nan_if_none(rms(scored.iter().map(position_error))),
        heading_rmse_rad: nan_if_none(rms(scored
            .iter()
            .map(|(t, r)| wrap_angle(r.pose[2] - t[2])))),
        final_position_error_m: nan_if_none(scored.last().map(position_error)),
        landmark_rmse_m: map_errors.rmse_m,
        landmarks_mapped: if slam {
            ekf.state().landmark_count()
        } else {
            0
        },
        nees_mean: if scored.is_empty() {
            f64::NAN
        } else {
            scored.iter().map(nees).sum::<f64>() / scored.len() as f64
        },
        nis_mean: if c.observations_used > 0 {
            c.nis_sum / c.observations_used as f64
        } else {
            0.0
        },
        observations_used: c.observations_used,
        observations_rejected: c.observations_rejected,
        steps: run.records.len(),
        wall_s: run.wall_s,
        recoveries: run.estimator.recoveries(),
        health_time: run.estimator.health_time(),
    };
    let mut report = DatasetReport {
        core,
        aligned_landmark_rmse_m: None,
        map_rotation_rad: None,
        map_offset_m: None,
        gps_rmse_m: gps_rmse,
        gps_rmse_clean_m: gps_rmse_clean,
        gps_median_m: gps_median,
        gps_glitches: gps_errors.iter().filter(|e| e.1).count(),
        scored_steps: scored.len(),
        landmarks_unmatched: map_errors.unmatched,
        covariance: if ekf.compressed() {
            kalmap_ekf::CovarianceForm::Compressed
        } else {
            kalmap_ekf::CovarianceForm::Dense
        }
        .to_string(),
        global_updates: ekf.global_updates(),
        linearisation: ekf.config().linearisation.to_string(),
        update_iterations: ekf.config().update_iterations,
        cauchy_half_weight_nis: ekf.config().cauchy_half_weight_nis,
        errata_fixed: spec.errata_fixed.iter().map(|e| e.to_string()).collect(),
        reader: spec
            .read_counts
            .iter()
            .map(|&(name, n)| (name.to_string(), n))
            .collect(),
        dataset_config: "defaults".into(),
        odometry_scale: None,
        odometry_scale_sigma: None,
    };
    let scale = run.estimator.odometry_scale();
    if scale.enabled() {
        report.odometry_scale = Some(scale.scale().into());
        report.odometry_scale_sigma = Some(scale.sigma().into());
    }
    report.set_map_alignment(map_errors.alignment);
    report
}

#[cfg(test)]
mod tests {
    use super::{gps_glitches, median};
    use nalgebra::Vector2;

    /// A drive along x at 2 m/s with a fix every 0.2 s.
    fn drive(n: usize) -> Vec<(u64, Vector2<f64>)> {
        (0..n)
            .map(|k| (k as u64 * 200_000_000, Vector2::new(0.4 * k as f64, 0.0)))
            .collect()
    }

    #[test]
    fn a_fix_that_jumps_is_a_glitch_and_a_gap_or_an_end_is_not() {
        let mut gps = drive(20);
        gps[7].1.y += 30.0; // 150 m/s to both neighbours
        gps[0].1.y += 30.0; // an end: one neighbour only
        for fix in &mut gps[12..] {
            fix.0 += 30_000_000_000; // 30 s without a fix, and the vehicle 4 m on: not a jump
        }
        let glitch = gps_glitches(&gps, 2.0);
        let flagged: Vec<usize> = (0..gps.len()).filter(|&i| glitch[i]).collect();
        assert_eq!(flagged, vec![7]);
        // The vehicle's own top speed is not a glitch.
        assert!(!gps_glitches(&drive(20), 2.0).iter().any(|g| *g));
    }

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(Vec::new()), None);
    }
}
