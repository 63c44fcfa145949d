//! A dataset named the way every kalmap process takes it (`--dataset mrclam:<DIR> --robot N`,
//! `--dataset victoria-park:<DIR>`), read once and set up on demand.

use super::config_file;
use super::global_init::GlobalFix;
use super::mrclam::{self, MrclamConfig, MrclamData};
use super::victoria_park::{self, VictoriaConfig, VictoriaData};
use super::{DatasetSpec, RunSetup};
use kalmap_datasets::DatasetError;
use kalmap_datasets::text::read_text;
use kalmap_ekf::{AssociationConfig, AssociationMethod, Input, LandmarkMap, Linearisation, Mode};
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error(transparent)]
    Read(#[from] DatasetError),
    #[error("{0}")]
    Unsupported(String),
}

/// Which recorded dataset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DatasetRef {
    /// One robot (1..5) of an MRCLAM `DatasetN` directory.
    Mrclam { dir: PathBuf, robot: u32 },
    /// Victoria Park's `rfs_slam_processed` directory.
    VictoriaPark { dir: PathBuf },
}

impl DatasetRef {
    /// `mrclam:<DIR>` (with `robot`) or `victoria-park:<DIR>`; `None` for any other kind
    /// (`sim:`, `mcap:`), which the caller handles.
    pub fn parse(spec: &str, robot: u32) -> Option<Self> {
        if let Some(dir) = spec.strip_prefix("mrclam:") {
            return Some(Self::Mrclam {
                dir: dir.into(),
                robot,
            });
        }
        spec.strip_prefix("victoria-park:")
            .map(|dir| Self::VictoriaPark { dir: dir.into() })
    }

    /// Reads the dataset with the documented defaults (the ones `kalmap eval` uses).
    pub fn load(&self) -> Result<Loaded, DatasetError> {
        self.load_with(&LoadOptions::default())
    }

    /// [`DatasetRef::load`], configured as `options` say.
    pub fn load_with(&self, options: &LoadOptions) -> Result<Loaded, DatasetError> {
        Ok(match self {
            Self::Mrclam { dir, robot } => {
                let mut config = options.configured(MrclamConfig::default())?;
                if let Some(d) = options.range_distortion {
                    config.calibration.range_distortion = d;
                }
                if options.as_published {
                    config.calibration.fix_known_errata = false;
                }
                let data = mrclam::load(dir, *robot, &config)?;
                Loaded::Mrclam { data, config }
            }
            Self::VictoriaPark { dir } => {
                let config = options.configured(VictoriaConfig::default())?;
                let data = victoria_park::load(dir, &config)?;
                Loaded::VictoriaPark { data, config }
            }
        })
    }
}

/// What a caller changes in how a dataset is read and run: a configuration (`--dataset-config`,
/// see [`config_file`]) and, over it, MRCLAM's `--range-distortion` and `--as-published`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Keys overriding some of the dataset's defaults.
    pub config: ConfigSource,
    /// The cameras' range distortion to divide out instead of the configuration's (see
    /// [`kalmap_datasets::mrclam::Calibration::range_distortion`]).
    pub range_distortion: Option<[f64; 2]>,
    /// The files exactly as published: no known erratum corrected (see
    /// [`kalmap_datasets::mrclam::KNOWN_ERRATA`]).
    pub as_published: bool,
}

/// Where a run's configuration file comes from.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum ConfigSource {
    /// None: the documented defaults.
    #[default]
    Defaults,
    /// A TOML file (`--dataset-config FILE.toml`).
    File(PathBuf),
    /// The text of the file a recorded group ran with (the logger's `dataset_config` run
    /// metadata), named `label` in errors.
    Recorded { label: String, text: String },
}

impl ConfigSource {
    /// `File(path)`, or the defaults without a path.
    pub fn file(path: Option<&std::path::Path>) -> Self {
        path.map_or(Self::Defaults, |p| Self::File(p.to_path_buf()))
    }

    /// How reports name it (`dataset_config`): `defaults`, the file's path or `recorded`.
    pub fn name(&self) -> String {
        match self {
            Self::Defaults => "defaults".into(),
            Self::File(path) => path.display().to_string(),
            Self::Recorded { .. } => "recorded".into(),
        }
    }
}

impl LoadOptions {
    /// `defaults` with the configuration file's keys in place.
    fn configured<T>(&self, defaults: T) -> Result<T, DatasetError>
    where
        T: serde::Serialize + serde::de::DeserializeOwned + super::config_check::CheckedConfig,
    {
        match &self.config {
            ConfigSource::Defaults => Ok(defaults),
            ConfigSource::File(path) => config_file::apply(&defaults, &read_text(path)?, path),
            ConfigSource::Recorded { label, text } => {
                config_file::apply(&defaults, text, std::path::Path::new(label))
            }
        }
    }
}

/// A read dataset with its configuration.
pub enum Loaded {
    Mrclam {
        data: MrclamData,
        config: MrclamConfig,
    },
    VictoriaPark {
        data: VictoriaData,
        config: VictoriaConfig,
    },
}

impl Loaded {
    /// The robot's pose found from `inputs` against the dataset's landmark map, as an MRCLAM run
    /// without ground truth starts localization ([`mrclam::global_start`]), with the σ
    /// (x_m, y_m, θ_rad) to start from; `None` until the inputs place it, and always for
    /// Victoria Park (no map).
    pub fn locate(&self, inputs: &[Input]) -> Option<(GlobalFix, [f64; 3])> {
        match self {
            Loaded::Mrclam { data, config } => mrclam::locate(inputs, &data.run.landmarks)
                .map(|fix| (fix, config.global_init_sigma)),
            Loaded::VictoriaPark { .. } => None,
        }
    }

    /// Evaluates the Jacobians at `linearisation` instead of the dataset's default.
    pub fn set_linearisation(&mut self, linearisation: Linearisation) {
        match self {
            Loaded::Mrclam { config, .. } => config.filter.linearisation = linearisation,
            Loaded::VictoriaPark { config, .. } => config.filter.linearisation = linearisation,
        }
    }

    /// Runs slam with the compressed EKF, or not, instead of the dataset's default.
    pub fn set_compressed(&mut self, compressed: bool) {
        match self {
            Loaded::Mrclam { config, .. } => config.compressed = compressed,
            Loaded::VictoriaPark { config, .. } => config.compressed = compressed,
        }
    }

    /// The configuration this run uses, as a TOML file `--dataset-config` reads back.
    pub fn config_toml(&self) -> String {
        match self {
            Loaded::Mrclam { config, .. } => config_file::to_toml(config),
            Loaded::VictoriaPark { config, .. } => config_file::to_toml(config),
        }
    }

    pub fn spec(&self) -> &DatasetSpec {
        match self {
            Loaded::Mrclam { data, .. } => &data.spec,
            Loaded::VictoriaPark { data, .. } => &data.spec,
        }
    }

    /// Whether the controls are `(v, ω)` of a unicycle (MRCLAM) rather than `(speed,
    /// steering)` of a car (Victoria Park).
    pub fn is_unicycle(&self) -> bool {
        matches!(self, Loaded::Mrclam { .. })
    }

    /// The landmark map of localization and the default priors (MRCLAM's surveyed landmarks).
    pub fn known_map(&self) -> Option<&LandmarkMap> {
        match self {
            Loaded::Mrclam { data, .. } => Some(&data.run.landmarks),
            Loaded::VictoriaPark { .. } => None,
        }
    }

    /// The association settings for `method`: MRCLAM's barcodes identify the landmarks
    /// (`known`), and with `nn` or `jcbb` they only score the association; Victoria Park's
    /// detections carry no ids, so `known` means its configured method.
    pub fn association(&self, method: AssociationMethod) -> AssociationConfig {
        match self {
            Loaded::Mrclam { .. } if method == AssociationMethod::Known => {
                AssociationConfig::default()
            }
            Loaded::Mrclam { .. } => mrclam::association_config(method),
            Loaded::VictoriaPark { config, .. } => match method {
                AssociationMethod::Known => config.association,
                method => AssociationConfig {
                    method,
                    ..config.association
                },
            },
        }
    }

    /// [`Self::setup`] associating with `method`: `nn` and `jcbb` put their association in
    /// the set-up, `known` leaves the dataset's own (what `kalmap eval` and a dataset-fed
    /// estimator both run).
    pub fn setup_associating(
        &self,
        mode: Mode,
        method: AssociationMethod,
        map: Option<LandmarkMap>,
        prior: Option<LandmarkMap>,
    ) -> Result<RunSetup, SourceError> {
        let mut setup = self.setup(mode, map, prior)?;
        if method != AssociationMethod::Known {
            setup.association = Some(self.association(method));
        }
        Ok(setup)
    }

    /// Where a run starts unless it must find the robot first (localization on MRCLAM without
    /// ground truth starts at its global fix): MRCLAM at [`mrclam::run_start`], Victoria Park
    /// at its first input. What comes before, the estimator skips.
    pub fn run_start_ns(&self) -> u64 {
        match self {
            Loaded::Mrclam { data, config } => mrclam::run_start(data, config).0,
            Loaded::VictoriaPark { data, .. } => {
                data.spec.inputs.first().map_or(0, |i| i.stamp_ns())
            }
        }
    }

    /// The setup `kalmap eval` uses for `mode` (`map`, `prior`: overrides of the defaults).
    pub fn setup(
        &self,
        mode: Mode,
        map: Option<LandmarkMap>,
        prior: Option<LandmarkMap>,
    ) -> Result<RunSetup, SourceError> {
        match self {
            Loaded::Mrclam { data, config } => Ok(mrclam::setup(data, config, mode, map, prior)),
            Loaded::VictoriaPark { .. } if mode != Mode::Slam => Err(SourceError::Unsupported(
                "victoria-park has no landmark map or priors: only --mode slam".into(),
            )),
            Loaded::VictoriaPark { data, config } => Ok(victoria_park::setup(data, config)),
        }
    }
}
