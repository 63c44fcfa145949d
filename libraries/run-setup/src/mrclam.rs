//! MRCLAM runs: the documented defaults (tuned once on Dataset6, used for every dataset) and
//! the setup of a run.

use super::global_init::GlobalFix;
use super::{DatasetSpec, RunSetup};
use kalmap_datasets::DatasetError;
use kalmap_datasets::mrclam::{Calibration, FITTED_RANGE_DISTORTION, MrclamRun, read_robot};
use kalmap_ekf::association::RangeNoise;
use kalmap_ekf::motion::{VelocityModel, VelocityNoise};
use kalmap_ekf::{
    AssociationConfig, AssociationMethod, FilterConfig, LandmarkMap, Linearisation, Mode,
};
use kalmap_ekf::{OdometryScaleConfig, RecoveryConfig};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// Everything configurable about an MRCLAM run (a `--dataset-config` file sets any of it; see
/// [`super::config_file`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MrclamConfig {
    pub filter: FilterConfig,
    pub noise: VelocityNoise,
    pub calibration: Calibration,
    /// σ of the initial pose (x_m, y_m, θ_rad).
    pub initial_pose_sigma: [f64; 3],
    /// σ of a start pose found by global initialisation.
    pub global_init_sigma: [f64; 3],
    /// Run slam with the compressed EKF (off: MRCLAM's maps are small).
    pub compressed: bool,
    /// Re-localization of a lost filter against its map (see `kalmap_ekf::recovery`).
    #[serde(default)]
    pub recovery: RecoveryConfig,
    /// The odometry's scales estimated online, on top of `calibration`'s (see
    /// `kalmap_ekf::odometry_scale`).
    #[serde(default)]
    pub odometry_scale: OdometryScaleConfig,
}

impl Default for MrclamConfig {
    /// The defaults, chosen once on Dataset6 (see `data/README.md` and the report table).
    fn default() -> Self {
        Self {
            filter: FilterConfig {
                range_sigma_m: 0.5,
                bearing_sigma_rad: 0.0124,
                gate_probability: 0.999,
                // Chosen on Dataset6 from a grid over the update, the linearisation, the loss,
                // the ω scale and the range correction (README, MRCLAM section): the OC-EKF
                // keeps the unobservable global heading from gaining spurious information, and
                // with it iterated updates and a Cauchy loss change little on Dataset6 (and
                // lose track on Dataset9 robot 3), so the update is the single plain one.
                update_iterations: 1,
                linearisation: Linearisation::ObservabilityConstrained,
                cauchy_half_weight_nis: 0.0,
                ..FilterConfig::default()
            },
            noise: VelocityNoise {
                v_const: 1e-6,
                v_per_v2: 0.01086,
                v_per_w2: 0.00211,
                w_const: 0.00055,
                w_per_v2: 0.0,
                w_per_w2: 0.0676,
                additive: [0.0; 3],
            },
            calibration: Calibration {
                control_delay_s: 0.2,
                v_scale: 0.93,
                // The gain of commands held ≥ 0.8 s at 0.35–0.45 rad/s (0.95–0.98 per robot);
                // 0.91 is the mean over all commands, short ones included.
                w_scale: 0.97,
                measurement_delay_s: 0.05,
                // The cameras' radial distortion, fitted on Dataset6 at the Vicon poses.
                range_distortion: FITTED_RANGE_DISTORTION,
                // Dataset1's swapped subjects (data/README.md); `--as-published` reads it raw.
                fix_known_errata: true,
            },
            initial_pose_sigma: [0.01, 0.01, 0.01],
            global_init_sigma: [0.3, 0.3, 0.1],
            compressed: false,
            recovery: RecoveryConfig::default(),
            odometry_scale: OdometryScaleConfig::default(),
        }
    }
}

/// A read robot with its spec.
pub struct MrclamData {
    pub run: MrclamRun,
    pub spec: DatasetSpec,
}

/// Reads robot `robot` of the dataset in `dir`.
pub fn load(dir: &Path, robot: u32, config: &MrclamConfig) -> Result<MrclamData, DatasetError> {
    let mut run = read_robot(dir, robot, &config.calibration)?;
    let spec = DatasetSpec {
        inputs: std::mem::take(&mut run.inputs),
        record_stamps_ns: run.odometry_stamps_ns.clone(),
        truth: run.ground_truth.clone(),
        gps: Vec::new(),
        landmark_truth: Some(run.landmarks.clone()),
        errata_fixed: std::mem::take(&mut run.errata_fixed),
        read_counts: run.stats.counts(),
    };
    Ok(MrclamData { run, spec })
}

/// Where a run starts unless it must find the robot first, and the ground-truth pose there:
/// when the first command takes effect (the control delay after the first odometry record),
/// or at the first ground truth if that starts later (the inputs before are skipped, as for a
/// late joiner, not run from the origin of the world frame).
///
/// Before the first command takes effect the robot answers commands sent before the log
/// began, which the data does not hold (Dataset6's robot 2 is already turning at its first
/// record), so the motion model has no input to predict with.
pub fn run_start(data: &MrclamData, config: &MrclamConfig) -> (u64, Option<Vector3<f64>>) {
    // The first odometry record (a sighting logged before it has no command to follow).
    let first_record_ns = data
        .spec
        .inputs
        .iter()
        .find(|i| matches!(i, kalmap_ekf::Input::Control { .. }))
        .or(data.spec.inputs.first())
        .map_or(0, kalmap_ekf::Input::stamp_ns);
    let first_command_ns = first_record_ns + config.calibration.control_delay_ns();
    let truth = data.spec.truth.as_ref().and_then(|t| {
        let at = first_command_ns.max(t.span_ns()?.0);
        t.at(at).map(|pose| (at, pose))
    });
    match truth {
        Some((at, pose)) => (at, Some(pose)),
        None => (first_command_ns, None),
    }
}

/// The setup of a run in `mode`: it starts at [`run_start`], from ground truth there (the world
/// origin without ground truth); localization without ground truth starts at its global fix
/// instead. Localization uses the dataset's landmark map unless `map` is given; prior-slam uses
/// `prior` (default: the dataset's landmark truth).
pub fn setup(
    data: &MrclamData,
    config: &MrclamConfig,
    mode: Mode,
    map: Option<LandmarkMap>,
    prior: Option<LandmarkMap>,
) -> RunSetup {
    let (mut start_stamp_ns, truth_start) = run_start(data, config);
    let mut s = config.initial_pose_sigma;
    let initial_pose = match truth_start {
        Some(pose) => pose,
        // No ground truth: slam starts at the origin (the frame is the start pose);
        // localization finds its pose from the first sightings of the known map, and starts
        // at the first of them.
        None if mode == Mode::Localization => {
            let fix = map
                .as_ref()
                .or(Some(&data.run.landmarks))
                .and_then(|m| global_start(data, m));
            match fix {
                Some(fix) => {
                    s = config.global_init_sigma;
                    start_stamp_ns = fix.stamp_ns;
                    fix.pose
                }
                None => Vector3::zeros(),
            }
        }
        None => Vector3::zeros(),
    };
    RunSetup {
        mode,
        filter: config.filter,
        motion: Box::new(VelocityModel::new(config.noise)),
        initial_pose,
        initial_pose_cov: Matrix3::from_diagonal(&Vector3::new(
            s[0] * s[0],
            s[1] * s[1],
            s[2] * s[2],
        )),
        start_stamp_ns,
        map: Some(map.unwrap_or_else(|| data.run.landmarks.clone())),
        prior: Some(prior.unwrap_or_else(|| data.run.landmarks.clone())),
        association: None,
        compressed: config.compressed,
        recovery: config.recovery,
        odometry_scale: config.odometry_scale,
    }
}

/// The pose at the first sighting of `map`, from at least 4 distinct landmarks within 60 s of
/// it (3 is ambiguous on MRCLAM: pairs of landmarks 0.18 m apart repeat across the arena).
pub fn global_start(data: &MrclamData, map: &LandmarkMap) -> Option<GlobalFix> {
    locate(&data.spec.inputs, map)
}

/// [`global_start`] from `inputs` (an estimator that joined a running group has only those).
pub fn locate(inputs: &[kalmap_ekf::Input], map: &LandmarkMap) -> Option<GlobalFix> {
    super::global_init::locate(inputs, map, 4, 60.0)
}

/// The cameras' range spread, fitted on Dataset6 at the Vicon poses (robust σ per 0.5 m bin
/// of the distortion-corrected ranges, a line through them;
/// `docs/experiments/mrclam_range_noise.py`): 0.03 m at 1.5 m, 0.12 m at 7 m.
pub const FITTED_RANGE_NOISE: RangeNoise = RangeNoise {
    sigma_m: 0.005,
    sigma_per_m: 0.017,
};

/// Association with the barcodes hidden: the defaults (3-of-5 provisional landmarks), no
/// clutter model (MRCLAM's false sightings are bursts on real landmarks, not clutter), and
/// the cameras' fitted range spread instead of the known-association filter's 0.5 m (which
/// rides out outlier bursts that the barcode already assigns, but lets one sighting fit every
/// landmark within a metre).
pub fn association_config(method: AssociationMethod) -> AssociationConfig {
    AssociationConfig {
        range_noise: Some(FITTED_RANGE_NOISE),
        ..AssociationConfig::with_method(method)
    }
}
