//! How a scenario configures the filter: the one place `kalmap eval` and the estimator process
//! both build their EKF from, so they start identically.

use super::scenario::{Scenario, ScenarioError};
use kalmap_ekf::filter::ModeError;
use kalmap_ekf::motion::VelocityModel;
use kalmap_ekf::{AssociationConfig, AssociationMethod, Ekf, LandmarkMap, Mode};

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("cannot switch to {mode}: {reason}")]
    Mode { mode: Mode, reason: ModeError },
}

impl Scenario {
    /// A filter in slam mode at the scenario's nominal start, with its noise models (honest:
    /// the simulator's own).
    pub fn new_filter(&self) -> Ekf {
        let mut ekf = Ekf::new(
            self.filter_config(),
            Box::new(VelocityModel::new(self.noise)),
            self.initial_pose(),
            self.initial_pose_cov(),
        );
        ekf.set_compressed(self.covariance == kalmap_ekf::CovarianceForm::Compressed);
        ekf
    }

    /// A filter set up to start in `mode` with `association`: the one constructor `kalmap
    /// eval`, the estimator process and a restarted estimator all use, so they start alike.
    pub fn filter_for(
        &self,
        mode: Mode,
        seed: u64,
        association: AssociationConfig,
        map: Option<&LandmarkMap>,
        prior: Option<&LandmarkMap>,
    ) -> Result<Ekf, SetupError> {
        let mut ekf = self.new_filter();
        ekf.set_association(association);
        if mode != Mode::Slam {
            self.switch_filter(&mut ekf, mode, seed, map, prior)?;
        }
        Ok(ekf)
    }

    /// The association settings that match this sensor: its clutter density per metre of range
    /// and radian of bearing, and its detection probability.
    pub fn association_config(&self, method: AssociationMethod) -> AssociationConfig {
        let s = &self.sensor;
        AssociationConfig {
            clutter_density: s.clutter_per_scan / (s.max_range_m * s.fov_rad),
            detection_probability: 1.0 - s.miss_probability,
            view: Some(kalmap_ekf::association::SensorView {
                max_range_m: s.max_range_m,
                fov_rad: s.fov_rad,
            }),
            ..AssociationConfig::with_method(method)
        }
    }

    /// Switches `ekf` to `mode` with the scenario's defaults: localization uses `map`, else the
    /// frozen SLAM map if the state has landmarks, else the scenario's surveyed map;
    /// prior-slam uses `prior`, else the scenario's priors.
    pub fn switch_filter(
        &self,
        ekf: &mut Ekf,
        mode: Mode,
        seed: u64,
        map: Option<&LandmarkMap>,
        prior: Option<&LandmarkMap>,
    ) -> Result<kalmap_ekf::filter::ModeChange, SetupError> {
        let mode_error = |reason| SetupError::Mode { mode, reason };
        match mode {
            Mode::Slam => ekf.switch_mode(Mode::Slam, map, None).map_err(mode_error),
            Mode::Localization => {
                let fallback;
                let map = match map {
                    Some(m) => Some(m),
                    None if ekf.keeps_its_map() => None,
                    None => {
                        fallback = self.known_map(seed)?;
                        Some(&fallback)
                    }
                };
                ekf.switch_mode(Mode::Localization, map, None)
                    .map_err(mode_error)
            }
            Mode::PriorSlam => {
                let fallback;
                let prior = match prior {
                    Some(p) => Some(p),
                    None => {
                        fallback = self.priors(seed)?;
                        fallback.as_ref()
                    }
                };
                ekf.switch_mode(Mode::PriorSlam, map, prior)
                    .map_err(mode_error)
            }
        }
    }
}
