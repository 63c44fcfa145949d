//! Where the filter comes from: a simulated world (`--dataset sim:<scenario>`, with `--seed`)
//! or a recorded dataset (`mrclam:<DIR> --robot N`, `victoria-park:<DIR>`), set up exactly as
//! `kalmap eval` sets it up: the estimator process, a restarted estimator and the offline
//! re-estimation of a recording all start from here.

pub use crate::ConfigSource;
pub use crate::global_init::GlobalFix;
use crate::{DatasetRef, LoadOptions, Loaded, RunError, SourceError, initial_estimator};
use kalmap_datasets::DatasetError;
use kalmap_ekf::filter::ModeError;
use kalmap_ekf::{
    AssociationConfig, AssociationMethod, CovarianceForm, Ekf, Estimator, LandmarkMap,
    Linearisation, Mode,
};
use kalmap_sim::{Scenario, ScenarioError, SetupError};
use nalgebra::{Matrix3, Vector3};

#[derive(Debug, thiserror::Error)]
pub enum FilterSourceError {
    // ScenarioError names the scenario and the file.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error("reading {spec}: {reason}")]
    Read { spec: String, reason: DatasetError },
    #[error(transparent)]
    Dataset(#[from] SourceError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("cannot switch to {mode}: {reason}")]
    Mode { mode: Mode, reason: ModeError },
    #[error("this dataset has no landmark priors")]
    NoPriors,
    #[error("{}", crate::config_file::NOT_FOR_SIMULATION)]
    ConfigOnSimulation,
}

type Result<T> = std::result::Result<T, FilterSourceError>;

/// The world a filter is set up for.
pub enum FilterSource {
    Sim { scenario: Box<Scenario>, seed: u64 },
    Dataset(Box<Loaded>),
}

impl FilterSource {
    /// The world named by `dataset`; `linearisation` overrides the world's own (a scenario's
    /// `linearisation`, a dataset's default), as `kalmap eval --linearisation` does, and a
    /// dataset is configured by `dataset_config` (`--dataset-config`, or a recording's).
    pub fn open(
        dataset: &str,
        robot: u32,
        seed: u64,
        linearisation: Option<Linearisation>,
        dataset_config: ConfigSource,
    ) -> Result<Self> {
        if let Some(source) = DatasetRef::parse(dataset, robot) {
            let options = LoadOptions {
                config: dataset_config,
                ..LoadOptions::default()
            };
            let mut loaded = source
                .load_with(&options)
                .map_err(|e| FilterSourceError::Read {
                    spec: dataset.to_owned(),
                    reason: e,
                })?;
            if let Some(linearisation) = linearisation {
                loaded.set_linearisation(linearisation);
            }
            return Ok(Self::Dataset(Box::new(loaded)));
        }
        if dataset_config != ConfigSource::Defaults {
            return Err(FilterSourceError::ConfigOnSimulation);
        }
        let mut scenario = Scenario::from_spec(dataset)?;
        if let Some(linearisation) = linearisation {
            scenario.linearisation = linearisation;
        }
        Ok(Self::Sim {
            scenario: Box::new(scenario),
            seed,
        })
    }

    /// Updates P in `form` instead of the world's default (a scenario's `covariance`, a
    /// dataset's default), as `kalmap eval --covariance` does.
    pub fn set_covariance(&mut self, form: CovarianceForm) {
        match self {
            Self::Sim { scenario, .. } => scenario.covariance = form,
            Self::Dataset(loaded) => loaded.set_compressed(form == CovarianceForm::Compressed),
        }
    }

    /// The filter a group started together begins with.
    /// Whether the filter's controls are `(v, ω)` of a unicycle (simulator, MRCLAM) rather
    /// than `(speed, steering)` of a car (Victoria Park).
    pub fn is_unicycle(&self) -> bool {
        match self {
            Self::Sim { .. } => true,
            Self::Dataset(loaded) => loaded.is_unicycle(),
        }
    }

    pub fn initial(&self, mode: Mode, method: AssociationMethod) -> Result<Estimator> {
        match self {
            Self::Sim { scenario, seed } => {
                let association = scenario.association_config(method);
                let ekf = scenario.filter_for(mode, *seed, association, None, None)?;
                Ok(Estimator::new(ekf))
            }
            // As `kalmap eval` sets it up (MRCLAM's barcodes are hidden by the sensor's
            // --hide-ids when the estimator associates).
            Self::Dataset(loaded) => Ok(initial_estimator(
                loaded.setup_associating(mode, method, None, None)?,
            )?),
        }
    }

    /// A first input stamped up to this belongs to a group started together; anything later
    /// means the estimator joined a running group.
    pub fn fresh_until_ns(&self) -> u64 {
        match self {
            Self::Sim { scenario, .. } => scenario.epoch_ns,
            // The robot sends the first control before the sensor sends anything, and the
            // estimator drains odometry first: a fresh start always sees it.
            Self::Dataset(loaded) => loaded
                .spec()
                .inputs
                .iter()
                .find(|i| matches!(i, kalmap_ekf::Input::Control { .. }))
                .map_or(0, kalmap_ekf::Input::stamp_ns),
        }
    }

    /// Where `inputs` place the robot in the world's landmark map, with the start σ
    /// (x_m, y_m, θ_rad): global initialisation for a late joiner without ground truth (MRCLAM;
    /// a simulation always has ground truth, Victoria Park has no map).
    pub fn locate(&self, inputs: &[kalmap_ekf::Input]) -> Option<(GlobalFix, [f64; 3])> {
        match self {
            Self::Sim { .. } => None,
            Self::Dataset(loaded) => loaded.locate(inputs),
        }
    }

    /// A fresh filter placed at `pose` at `stamp_ns` (a late join), in `mode` with
    /// `association`; its pose σ (x_m, y_m, θ_rad) is `pose_sigma`, else the world's start σ.
    pub fn restart_at(
        &self,
        stamp_ns: u64,
        pose: Vector3<f64>,
        pose_sigma: Option<[f64; 3]>,
        mode: Mode,
        association: AssociationConfig,
    ) -> Result<Estimator> {
        let mut estimator = match self {
            Self::Sim { scenario, seed } => {
                let mut scenario = scenario.clone();
                scenario.initial_pose = [pose[0], pose[1], pose[2]];
                if let Some(sigma) = pose_sigma {
                    scenario.initial_pose_sigma = sigma;
                }
                Estimator::new(scenario.filter_for(mode, *seed, association, None, None)?)
            }
            Self::Dataset(loaded) => {
                let mut setup = loaded.setup(mode, None, None)?;
                setup.initial_pose = pose;
                if let Some(s) = pose_sigma {
                    setup.initial_pose_cov = Matrix3::from_diagonal(&Vector3::new(
                        s[0] * s[0],
                        s[1] * s[1],
                        s[2] * s[2],
                    ));
                }
                setup.start_stamp_ns = stamp_ns;
                setup.association = Some(association);
                initial_estimator(setup)?
            }
        };
        estimator.start_clock_at(stamp_ns);
        Ok(estimator)
    }

    /// The association settings for `method` (a dataset's: see [`Loaded::association`]).
    pub fn association_config(&self, method: AssociationMethod) -> AssociationConfig {
        match self {
            Self::Sim { scenario, .. } => scenario.association_config(method),
            Self::Dataset(loaded) => loaded.association(method),
        }
    }

    /// Switches `ekf` to `mode`: localization uses `map`, else the frozen SLAM map if the state
    /// has landmarks, else the world's known map; prior-slam uses `prior`, else the world's
    /// priors (a dataset's: its surveyed landmarks).
    pub fn switch(
        &self,
        ekf: &mut Ekf,
        mode: Mode,
        map: Option<&LandmarkMap>,
        prior: Option<&LandmarkMap>,
    ) -> Result<()> {
        let loaded = match self {
            Self::Sim { scenario, seed } => {
                scenario.switch_filter(ekf, mode, *seed, map, prior)?;
                return Ok(());
            }
            Self::Dataset(loaded) => loaded,
        };
        let known = loaded.known_map();
        let result = match mode {
            Mode::Slam => ekf.switch_mode(Mode::Slam, map, None),
            Mode::Localization => {
                let map = map.or(if ekf.keeps_its_map() { None } else { known });
                ekf.switch_mode(Mode::Localization, map, None)
            }
            Mode::PriorSlam => {
                let Some(prior) = prior.or(known) else {
                    return Err(FilterSourceError::NoPriors);
                };
                ekf.switch_mode(Mode::PriorSlam, map, Some(prior))
            }
        };
        result.map_err(|reason| FilterSourceError::Mode { mode, reason })?;
        Ok(())
    }
}
