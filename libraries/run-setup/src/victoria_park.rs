//! Victoria Park runs: Ackermann model, nn association (detections carry no ids), initial pose
//! from the first GPS fixes, scored against GPS.
//!
//! Initial pose: the position is the GPS fix interpolated at the first control stamp; the heading
//! is the direction from the first fix to the first fix at least `heading_baseline_m` away
//! (the car drives straight at the start), then, with `heading_alignment_s` > 0, corrected by
//! the rotation that lays the filter's trajectory of the first `heading_alignment_s` seconds
//! onto the GPS fixes of that time ([`crate::heading_alignment`]). Nothing is fitted afterwards.

use super::{DatasetSpec, RunSetup};
use crate::heading_alignment::{self, HeadingAlignment};
use kalmap_datasets::DatasetError;
use kalmap_datasets::victoria_park::{RangeLimits, read};
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::association::{AssociationConfig, AssociationMethod};
use kalmap_ekf::motion::{AckermannModel, AckermannNoise};
use kalmap_ekf::{FilterConfig, Linearisation, Mode};
use nalgebra::{Matrix3, Vector2, Vector3};
use std::path::Path;

/// Everything configurable about a Victoria Park run (a `--dataset-config` file sets any of it
/// but `end_s`; see [`super::config_file`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VictoriaConfig {
    pub filter: FilterConfig,
    pub noise: AckermannNoise,
    pub association: AssociationConfig,
    pub limits: RangeLimits,
    pub initial_pose_sigma: [f64; 3],
    pub heading_baseline_m: f64,
    /// Seconds of the start whose GPS fixes align the start heading (0: the chord alone).
    #[serde(default)]
    pub heading_alignment_s: f64,
    /// Use only the inputs up to this many seconds (tuning runs); `None`: the whole run.
    #[serde(skip)]
    pub end_s: Option<f64>,
    /// Run the compressed EKF (the same estimate in exact arithmetic, several times faster on
    /// this map; see `kalmap_ekf::Ekf::set_compressed`).
    pub compressed: bool,
    /// The odometry's scales (speed, steering) estimated online (see
    /// `kalmap_ekf::odometry_scale`).
    #[serde(default)]
    pub odometry_scale: kalmap_ekf::OdometryScaleConfig,
}

impl Default for VictoriaConfig {
    /// Detections within 1–30 m (farther trunks add landmarks and time, not accuracy);
    /// σ_range 0.5 m, σ_bearing 0.02 rad; control densities 0.01225 (m/s)²·s and
    /// 7.6e-6 rad²·s (σ 0.7 m/s and 1° over a 25 ms step: the encoder's speed is the least
    /// reliable input); the start heading aligned on the first minute of GPS.
    fn default() -> Self {
        Self {
            filter: FilterConfig {
                range_sigma_m: 0.5,
                bearing_sigma_rad: 0.02,
                gate_probability: 0.999,
                // First-estimate Jacobians: the plain EKF's spurious heading information rotates
                // the map as it grows (gps_rmse_m 15.9 m against 8.0; README).
                linearisation: Linearisation::FirstEstimates,
                ..FilterConfig::default()
            },
            noise: AckermannNoise {
                speed_density: 0.01225,
                steering_density: 7.6e-6,
                additive: [0.0; 3],
            },
            association: AssociationConfig::with_method(AssociationMethod::NearestNeighbor),
            limits: RangeLimits {
                min_m: 1.0,
                max_m: 30.0,
            },
            initial_pose_sigma: [1.0, 1.0, 0.05],
            heading_baseline_m: 5.0,
            heading_alignment_s: 60.0,
            end_s: None,
            compressed: true,
            odometry_scale: kalmap_ekf::OdometryScaleConfig::default(),
        }
    }
}

pub struct VictoriaData {
    pub spec: DatasetSpec,
    pub detections: usize,
}

pub fn load(dir: &Path, config: &VictoriaConfig) -> Result<VictoriaData, DatasetError> {
    let mut run = read(dir, config.limits)?;
    if let Some(end_s) = config.end_s {
        let end_ns = (end_s * 1e9) as u64;
        run.inputs.retain(|i| i.stamp_ns() <= end_ns);
        run.control_stamps_ns.retain(|&t| t <= end_ns);
        run.gps.retain(|g| g.0 <= end_ns);
    }
    Ok(VictoriaData {
        detections: run.detections,
        spec: DatasetSpec {
            inputs: run.inputs,
            record_stamps_ns: run.control_stamps_ns,
            truth: None,
            gps: run.gps,
            landmark_truth: None,
            errata_fixed: Vec::new(),
            read_counts: vec![
                ("detections", run.detections),
                (
                    "detections_out_of_range_dropped",
                    run.detections_out_of_range,
                ),
            ],
        },
    })
}

/// The initial pose from the first GPS fixes (see the module doc).
pub fn initial_pose(gps: &[(u64, Vector2<f64>)], at_ns: u64, baseline_m: f64) -> Vector3<f64> {
    let Some(&(_, first)) = gps.first() else {
        return Vector3::zeros();
    };
    let position = match gps.windows(2).find(|w| w[1].0 >= at_ns) {
        Some(w) if w[0].0 <= at_ns => {
            let u = (at_ns - w[0].0) as f64 / (w[1].0 - w[0].0) as f64;
            w[0].1 + (w[1].1 - w[0].1) * u
        }
        _ => first,
    };
    let heading = gps
        .iter()
        .find(|(_, p)| (p - first).norm() >= baseline_m)
        .map_or(0.0, |(_, p)| (p[1] - first[1]).atan2(p[0] - first[0]));
    Vector3::new(position[0], position[1], heading)
}

pub fn setup(data: &VictoriaData, config: &VictoriaConfig) -> RunSetup {
    let start_stamp_ns = data.spec.inputs.first().map_or(0, |i| i.stamp_ns());
    let mut pose = initial_pose(&data.spec.gps, start_stamp_ns, config.heading_baseline_m);
    if config.heading_alignment_s > 0.0
        && let Some(alignment) = align_heading(data, config, pose)
    {
        pose[2] = wrap_angle(pose[2] + alignment.rotation_rad);
    }
    setup_from(config, start_stamp_ns, pose)
}

/// The rotation of the start heading that lays the trajectory of the first
/// `heading_alignment_s` seconds, run from `pose`, onto the GPS fixes of that time.
pub fn align_heading(
    data: &VictoriaData,
    config: &VictoriaConfig,
    pose: Vector3<f64>,
) -> Option<HeadingAlignment> {
    let start_ns = data.spec.inputs.first()?.stamp_ns();
    let end_ns = start_ns.saturating_add((config.heading_alignment_s * 1e9) as u64);
    let mut estimator = crate::initial_estimator(setup_from(config, start_ns, pose)).ok()?;
    let mut track: Vec<(u64, Vector2<f64>)> = Vec::new();
    for input in data
        .spec
        .inputs
        .iter()
        .take_while(|i| i.stamp_ns() <= end_ns)
    {
        estimator.process(input).ok()?;
        let p = estimator.ekf().state().pose();
        let sample = (input.stamp_ns(), Vector2::new(p[0], p[1]));
        // Several inputs share a stamp: the last estimate at a stamp stands for it.
        match track.last_mut() {
            Some(last) if last.0 == sample.0 => *last = sample,
            _ => track.push(sample),
        }
    }
    let window: Vec<_> = data
        .spec
        .gps
        .iter()
        .copied()
        .filter(|(t, _)| (start_ns..=end_ns).contains(t))
        .collect();
    let (estimated, gps) = heading_alignment::pairs_at(&track, &window);
    heading_alignment::fit(&estimated, &gps)
}

fn setup_from(
    config: &VictoriaConfig,
    start_stamp_ns: u64,
    initial_pose: Vector3<f64>,
) -> RunSetup {
    let s = config.initial_pose_sigma;
    RunSetup {
        mode: Mode::Slam,
        filter: config.filter,
        motion: Box::new(AckermannModel::victoria_park(config.noise)),
        initial_pose,
        initial_pose_cov: Matrix3::from_diagonal(&Vector3::new(
            s[0] * s[0],
            s[1] * s[1],
            s[2] * s[2],
        )),
        start_stamp_ns,
        map: None,
        prior: None,
        association: Some(config.association),
        compressed: config.compressed,
        // Detections carry no ids: the search has nothing to match.
        recovery: kalmap_ekf::RecoveryConfig {
            enabled: false,
            ..Default::default()
        },
        odometry_scale: config.odometry_scale,
    }
}
