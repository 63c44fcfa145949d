//! How a run starts: a recorded dataset set up for a run (its inputs, what it is scored
//! against, and how the filter starts), its configuration file and replay schedules, and the
//! [`filter_source::FilterSource`] that sets a filter up for a simulated world or a dataset.
//! One place for `kalmap eval` and the process group (`kalmap-robot`, `kalmap-sensor`,
//! `kalmap-estimator` with `--dataset mrclam:<DIR>` or `victoria-park:<DIR>`), so the
//! processes start and feed the filter exactly as eval does.

pub mod config_check;
pub mod config_file;
pub mod filter_source;
pub mod heading_alignment;
/// Global initialisation lives with the filter (it also re-localizes a lost one).
pub use kalmap_ekf::global_fix as global_init;
pub mod mrclam;
pub mod replay;
pub mod source;
pub mod victoria_park;

use kalmap_datasets::interp::PoseTrack;
use kalmap_ekf::motion::MotionModel;
use kalmap_ekf::{Ekf, Estimator, FilterConfig, Input, LandmarkMap, Mode};
use nalgebra::{Matrix3, Vector2, Vector3};

pub use source::{ConfigSource, DatasetRef, LoadOptions, Loaded, SourceError};

/// A dataset turned into estimator inputs plus what it is scored against.
#[derive(Debug, Clone, Default)]
pub struct DatasetSpec {
    pub inputs: Vec<Input>,
    /// Where the trajectory is recorded (increasing).
    pub record_stamps_ns: Vec<u64>,
    /// Robot ground truth (MRCLAM Dataset6).
    pub truth: Option<PoseTrack>,
    /// Position fixes to score against (Victoria Park GPS).
    pub gps: Vec<(u64, Vector2<f64>)>,
    /// True landmark positions (MRCLAM `Landmark_Groundtruth.dat`).
    pub landmark_truth: Option<LandmarkMap>,
    /// Known errata of the files corrected while reading them (MRCLAM Dataset1's).
    pub errata_fixed: Vec<&'static str>,
    /// What the reader read, dropped and repaired, by name (MRCLAM's barcodes it does not
    /// know, repeated stamps; Victoria Park's detections out of range).
    pub read_counts: Vec<(&'static str, usize)>,
}

/// How the filter starts.
#[derive(Debug)]
pub struct RunSetup {
    pub mode: Mode,
    pub filter: FilterConfig,
    pub motion: Box<dyn MotionModel>,
    pub initial_pose: Vector3<f64>,
    pub initial_pose_cov: Matrix3<f64>,
    /// The clock starts here (the initial pose holds at this stamp).
    pub start_stamp_ns: u64,
    /// The fixed map of localization.
    pub map: Option<LandmarkMap>,
    /// Priors of prior-slam.
    pub prior: Option<LandmarkMap>,
    /// Data association (default: known).
    pub association: Option<kalmap_ekf::association::AssociationConfig>,
    /// Run slam with the compressed EKF ([`Ekf::set_compressed`]).
    pub compressed: bool,
    /// When and how a lost filter re-localizes.
    pub recovery: kalmap_ekf::RecoveryConfig,
    /// Whether the odometry's scales are estimated online.
    pub odometry_scale: kalmap_ekf::OdometryScaleConfig,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot start in {mode}: {reason}")]
    Mode {
        mode: Mode,
        reason: kalmap_ekf::filter::ModeError,
    },
    #[error(transparent)]
    OutOfOrder(#[from] kalmap_ekf::pipeline::OutOfOrder),
}

/// The control in force at `start_ns` among `inputs` (stamp order): the last one stamped
/// before it. A run that starts later than its first control predicts from the start with it
/// ([`Estimator::set_control`]), as the robot moved then.
pub fn control_in_force(inputs: &[Input], start_ns: u64) -> Option<Vector2<f64>> {
    let before = inputs.partition_point(|i| i.stamp_ns() < start_ns);
    inputs[..before].iter().rev().find_map(|i| match i {
        Input::Control { control, .. } => Some(*control),
        Input::Scan { .. } => None,
    })
}

/// The filter of `setup`, before any input.
pub fn initial_estimator(setup: RunSetup) -> Result<Estimator, RunError> {
    let mode = setup.mode;
    let mut ekf = Ekf::new(
        setup.filter,
        setup.motion,
        setup.initial_pose,
        setup.initial_pose_cov,
    );
    if let Some(association) = setup.association {
        ekf.set_association(association);
    }
    ekf.set_compressed(setup.compressed);
    let mode_error = |reason| RunError::Mode { mode, reason };
    match mode {
        Mode::Slam => {}
        Mode::Localization => {
            ekf.switch_mode(Mode::Localization, setup.map.as_ref(), None)
                .map_err(mode_error)?;
        }
        Mode::PriorSlam => {
            ekf.switch_mode(Mode::PriorSlam, None, setup.prior.as_ref())
                .map_err(mode_error)?;
        }
    }
    let mut estimator = Estimator::new(ekf);
    estimator.set_recovery_config(setup.recovery);
    estimator.set_odometry_scale_config(setup.odometry_scale);
    estimator.start_clock_at(setup.start_stamp_ns);
    Ok(estimator)
}
