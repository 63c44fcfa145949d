//! The EKF serving all three modes: localization, SLAM and prior-SLAM.
//!
//! * `localization`: the state is the pose only; landmarks come from a fixed map whose 2×2
//!   covariance is added to the innovation covariance (the map is uncertain but not estimated).
//! * `slam`: a landmark enters the state the first time it is seen (undelayed initialisation
//!   with the full cross-covariance).
//! * `prior-slam`: SLAM where landmarks with a prior start in the state, uncorrelated with the
//!   pose; a prior for a landmark already in the state is fused as a direct observation of its
//!   position, which acts like a loop closure.
//!
//! Mode switches are described on [`Ekf::switch_mode`].

mod mode;
mod predict;
mod update;

pub use mode::{Mode, ModeChange, ModeError};
pub use update::UpdateOutcome;

use crate::chi2;
use crate::map::LandmarkMap;
use crate::motion::MotionModel;
use crate::observation::{RangeBearing, RangeBearingModel};
use crate::state::EkfState;
use nalgebra::{Matrix2, Matrix3, Vector3};

/// Sensor noise, gate and sensor geometry.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FilterConfig {
    pub range_sigma_m: f64,
    pub bearing_sigma_rad: f64,
    /// Probability mass inside the χ²(2) innovation gate; observations outside are rejected.
    pub gate_probability: f64,
    pub sensor: RangeBearingModel,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.1,
            bearing_sigma_rad: 0.01,
            gate_probability: 0.999,
            sensor: RangeBearingModel::default(),
        }
    }
}

impl FilterConfig {
    pub fn measurement_cov(&self) -> Matrix2<f64> {
        Matrix2::new(
            self.range_sigma_m.powi(2),
            0.0,
            0.0,
            self.bearing_sigma_rad.powi(2),
        )
    }
}

/// What the filter has done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub predictions: u64,
    pub observations_used: u64,
    pub observations_rejected: u64,
    pub observations_unknown: u64,
    pub observations_degenerate: u64,
    pub landmarks_initialised: u64,
    pub priors_fused: u64,
    /// Sum of the NIS of used observations (for the mean).
    pub nis_sum: f64,
}

/// One observation handed to the filter with its (known) association.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    pub landmark_id: u32,
    pub z: RangeBearing,
}

/// The extended Kalman filter.
#[derive(Debug)]
pub struct Ekf {
    config: FilterConfig,
    gate_nis: f64,
    motion: Box<dyn MotionModel>,
    mode: Mode,
    state: EkfState,
    /// The fixed map used in localization.
    fixed_map: LandmarkMap,
    counters: Counters,
    /// Scratch `P Hᵀ` (N × 2), reused so updates do not allocate.
    scratch_pht: Vec<[f64; 2]>,
}

impl Ekf {
    /// A filter in `slam` mode with the given initial pose.
    pub fn new(
        config: FilterConfig,
        motion: Box<dyn MotionModel>,
        pose: Vector3<f64>,
        pose_cov: Matrix3<f64>,
    ) -> Self {
        Self {
            gate_nis: chi2::quantile(config.gate_probability, 2.0),
            config,
            motion,
            mode: Mode::Slam,
            state: EkfState::new(pose, pose_cov),
            fixed_map: LandmarkMap::new(),
            counters: Counters::default(),
            scratch_pht: Vec::new(),
        }
    }

    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn state(&self) -> &EkfState {
        &self.state
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The fixed map used in localization (empty otherwise).
    pub fn fixed_map(&self) -> &LandmarkMap {
        &self.fixed_map
    }

    /// The NIS threshold of the gate.
    pub fn gate_nis(&self) -> f64 {
        self.gate_nis
    }

    /// The landmarks the filter currently believes in: the state's in SLAM modes, the fixed map
    /// in localization.
    pub fn current_map(&self) -> LandmarkMap {
        match self.mode {
            Mode::Localization => self.fixed_map.clone(),
            Mode::Slam | Mode::PriorSlam => mode::map_from_state(&self.state),
        }
    }
}
