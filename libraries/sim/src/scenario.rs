//! Scenarios: the world, the path the robot drives, the noise and the sensor.
//!
//! A scenario is a built-in (`loop`, `open-path`, `figure-eight`, `bailey-<map>`) or a TOML
//! file with the same fields (see `data/scenarios/example.toml`).

use super::world::World;
use kalmap_ekf::filter::FilterConfig;
use kalmap_ekf::map::{LandmarkMap, MapError, MapLandmark};
use kalmap_ekf::motion::VelocityNoise;
use kalmap_ekf::observation::RangeBearingModel;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("unknown built-in scenario {0:?} (built-ins: {BUILTINS})")]
    UnknownBuiltin(String),
    #[error("dataset spec {0:?} is not `sim:<scenario>` or `sim:<file.toml>`")]
    BadSpec(String),
    #[error("cannot read scenario file {path}: {reason}")]
    Io {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error("scenario file {path}: {reason}")]
    Toml {
        path: PathBuf,
        reason: Box<toml::de::Error>,
    },
    #[error("scenario {name}: {reason}")]
    Invalid { name: String, reason: String },
    #[error(transparent)]
    Map(#[from] MapError),
}

/// Names accepted as `sim:<name>`.
pub const BUILTINS: &str = "loop, kidnap, open-path, figure-eight, bailey-smallmap, bailey-webmap, bailey-densemap, bailey-linemap";

/// Where the true landmarks come from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// `[id, x_m, y_m]` rows.
    #[serde(default)]
    pub landmarks: Vec<[f64; 3]>,
    /// A map file (the estimator's format) whose means are the truth.
    #[serde(default)]
    pub map_file: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathConfig {
    /// `[x_m, y_m]` in driving order.
    pub waypoints: Vec<[f64; 2]>,
    /// How many times the waypoint list is driven.
    #[serde(default = "one")]
    pub laps: u32,
    /// Waypoints driven after the laps (e.g. past the start to close a loop).
    #[serde(default)]
    pub then: Vec<[f64; 2]>,
    pub speed_mps: f64,
    #[serde(default = "default_turn_rate")]
    pub max_turn_rate_radps: f64,
    #[serde(default = "default_reach")]
    pub reach_radius_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    pub max_range_m: f64,
    /// Full field of view; observations need |bearing| ≤ fov/2.
    pub fov_rad: f64,
    pub range_sigma_m: f64,
    pub bearing_sigma_rad: f64,
    /// Scan period; a multiple of the control period.
    pub period_s: f64,
    /// Sensor position in `base_link`.
    pub offset_m: [f64; 2],
    /// Mean number of false detections per scan (Poisson), uniform over range and view.
    pub clutter_per_scan: f64,
    /// Probability that a visible landmark is not detected in a scan.
    pub miss_probability: f64,
    /// Report no landmark ids (unknown data association); the scan order is shuffled.
    pub hide_ids: bool,
    /// A fault to inject: every range measured in a time window is off by a bias.
    pub range_bias: Option<RangeBias>,
}

/// A sensor fault: `bias_m` added to every range measured from `from_s` until `until_s`
/// (seconds after the epoch). `[sensor.range_bias]` in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeBias {
    pub bias_m: f64,
    pub from_s: f64,
    pub until_s: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            max_range_m: 10.0,
            fov_rad: std::f64::consts::PI,
            range_sigma_m: 0.1,
            bearing_sigma_rad: 0.01,
            period_s: 0.2,
            offset_m: [0.0, 0.0],
            clutter_per_scan: 0.0,
            miss_probability: 0.0,
            hide_ids: false,
            range_bias: None,
        }
    }
}

/// A kidnap: at `at_s` (seconds after the epoch) the robot is carried by `[dx_m, dy_m]` in the
/// map frame and turned by `dtheta_rad`, and odometry sees nothing of it. `[kidnap]` in a
/// scenario file; the estimator must notice and find itself again.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KidnapConfig {
    pub at_s: f64,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dtheta_rad: f64,
}

/// Priors for some landmarks (used by prior-slam when no prior file is given).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorConfig {
    pub ids: Vec<u32>,
    pub sigma_m: f64,
}

/// A complete simulated run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default = "default_control_period")]
    pub control_period_s: f64,
    #[serde(default = "default_max_duration")]
    pub max_duration_s: f64,
    /// Simulation time of the first tick, ns since the Unix epoch (viewers show sane dates).
    #[serde(default = "default_epoch")]
    pub epoch_ns: u64,
    pub world: WorldConfig,
    pub path: PathConfig,
    #[serde(default)]
    pub sensor: SensorConfig,
    #[serde(default)]
    pub noise: VelocityNoise,
    /// Nominal start `(x_m, y_m, theta_rad)`; the truth starts there plus noise of
    /// `initial_pose_sigma`, the filter starts there with that covariance.
    pub initial_pose: [f64; 3],
    #[serde(default = "default_initial_sigma")]
    pub initial_pose_sigma: [f64; 3],
    /// σ of the known map used in localization (its means are drawn around the truth).
    #[serde(default = "default_map_sigma")]
    pub map_sigma_m: f64,
    #[serde(default)]
    pub priors: Option<PriorConfig>,
    /// Where the filter's Jacobians are evaluated in slam and prior-slam: `current`,
    /// `first-estimates` or `observability-constrained` (see `kalmap_ekf::Linearisation`).
    #[serde(default)]
    pub linearisation: kalmap_ekf::Linearisation,
    /// How slam and prior-slam update P: `dense` or `compressed` (the compressed EKF, see
    /// `kalmap_ekf::CovarianceForm`).
    #[serde(default)]
    pub covariance: kalmap_ekf::CovarianceForm,
    /// The robot is carried elsewhere once during the run.
    #[serde(default)]
    pub kidnap: Option<KidnapConfig>,
}

fn one() -> u32 {
    1
}
fn default_turn_rate() -> f64 {
    0.6
}
fn default_reach() -> f64 {
    1.5
}
fn default_control_period() -> f64 {
    0.1
}
fn default_max_duration() -> f64 {
    3600.0
}
fn default_epoch() -> u64 {
    1_767_225_600_000_000_000 // 2026-01-01T00:00:00Z
}
fn default_initial_sigma() -> [f64; 3] {
    [0.01, 0.01, 0.001]
}
fn default_map_sigma() -> f64 {
    0.001
}

impl Scenario {
    /// Resolves `sim:<name>` or `sim:<file.toml>` (the `sim:` prefix is optional here).
    pub fn from_spec(spec: &str) -> Result<Self, ScenarioError> {
        let body = spec.strip_prefix("sim:").unwrap_or(spec);
        if body.is_empty() {
            return Err(ScenarioError::BadSpec(spec.to_string()));
        }
        if body.ends_with(".toml") || body.contains('/') {
            Self::from_file(Path::new(body))
        } else {
            Self::builtin(body)
        }
    }

    /// The scenario as a TOML file `from_file` reads back unchanged (tests hand a modified
    /// built-in to a process group this way).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|reason| ScenarioError::Io {
            path: path.into(),
            reason,
        })?;
        let mut scenario: Scenario = toml::from_str(&text).map_err(|e| ScenarioError::Toml {
            path: path.into(),
            reason: Box::new(e),
        })?;
        // A relative map file is relative to the scenario file.
        if let Some(map) = &scenario.world.map_file
            && map.is_relative()
        {
            let base = path.parent().unwrap_or(Path::new("."));
            scenario.world.map_file = Some(base.join(map));
        }
        scenario.validate()?;
        Ok(scenario)
    }

    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        let scenario = match name {
            "loop" => super::scenario_builtins::loop_scenario(),
            "kidnap" => super::scenario_builtins::kidnap(),
            "open-path" => super::scenario_builtins::open_path(),
            "figure-eight" => super::scenario_builtins::figure_eight(),
            other => match other.strip_prefix("bailey-") {
                Some(map) => super::scenario_builtins::bailey(map)
                    .ok_or_else(|| ScenarioError::UnknownBuiltin(other.to_string()))?,
                None => return Err(ScenarioError::UnknownBuiltin(other.to_string())),
            },
        };
        scenario.validate()?;
        Ok(scenario)
    }

    fn invalid(&self, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            name: self.name.clone(),
            reason: reason.into(),
        }
    }

    /// Checks ranges and consistency; every constructor calls it.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.control_period_s) {
            return Err(self.invalid("control_period_s must be > 0"));
        }
        if !positive(self.max_duration_s) {
            return Err(self.invalid("max_duration_s must be > 0"));
        }
        let s = &self.sensor;
        if !(positive(s.max_range_m)
            && positive(s.fov_rad)
            && positive(s.range_sigma_m)
            && positive(s.bearing_sigma_rad))
        {
            return Err(self.invalid(
                "sensor max_range_m, fov_rad, range_sigma_m and bearing_sigma_rad must be > 0",
            ));
        }
        if !(s.clutter_per_scan.is_finite() && s.clutter_per_scan >= 0.0) {
            return Err(self.invalid("sensor clutter_per_scan must be ≥ 0"));
        }
        if !(0.0..=1.0).contains(&s.miss_probability) {
            return Err(self.invalid("sensor miss_probability must be in [0, 1]"));
        }
        if let Some(b) = s.range_bias
            && !(b.bias_m.is_finite()
                && b.from_s.is_finite()
                && b.until_s.is_finite()
                && b.from_s >= 0.0
                && b.from_s < b.until_s)
        {
            return Err(
                self.invalid("sensor range_bias needs a finite bias_m and 0 ≤ from_s < until_s")
            );
        }
        let ratio = s.period_s / self.control_period_s;
        if !(ratio >= 1.0 - 1e-9 && (ratio - ratio.round()).abs() < 1e-6) {
            return Err(
                self.invalid("sensor period_s must be a whole multiple of control_period_s")
            );
        }
        if self.path.waypoints.is_empty() {
            return Err(self.invalid("path needs at least one waypoint"));
        }
        if !(positive(self.path.speed_mps)
            && positive(self.path.max_turn_rate_radps)
            && positive(self.path.reach_radius_m))
        {
            return Err(
                self.invalid("path speed_mps, max_turn_rate_radps and reach_radius_m must be > 0")
            );
        }
        if self
            .initial_pose_sigma
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
            || self.map_sigma_m.is_nan()
            || self.map_sigma_m < 0.0
        {
            return Err(self.invalid("sigmas must be finite and ≥ 0"));
        }
        if self.world.landmarks.is_empty() && self.world.map_file.is_none() {
            return Err(self.invalid("world needs landmarks or a map_file"));
        }
        for row in &self.world.landmarks {
            if row[0] < 0.0 || row[0].fract() != 0.0 || row[0] > u32::MAX as f64 {
                return Err(self.invalid(format!(
                    "landmark id {} is not a non-negative integer",
                    row[0]
                )));
            }
        }
        if let Some(k) = self.kidnap
            && !(positive(k.at_s)
                && k.dx_m.is_finite()
                && k.dy_m.is_finite()
                && k.dtheta_rad.is_finite())
        {
            return Err(self.invalid("kidnap needs at_s > 0 and a finite dx_m, dy_m, dtheta_rad"));
        }
        if let Some(p) = &self.priors
            && !positive(p.sigma_m)
        {
            return Err(self.invalid("priors sigma_m must be > 0"));
        }
        Ok(())
    }

    /// The true landmarks.
    pub fn world(&self) -> Result<World, ScenarioError> {
        let mut landmarks: Vec<(u32, Vector2<f64>)> = self
            .world
            .landmarks
            .iter()
            .map(|r| (r[0] as u32, Vector2::new(r[1], r[2])))
            .collect();
        if let Some(path) = &self.world.map_file {
            let map = LandmarkMap::load(path)?;
            landmarks.extend(map.iter().map(|l| (l.id, l.position_m)));
        }
        landmarks.sort_by_key(|(id, _)| *id);
        if landmarks.windows(2).any(|w| w[0].0 == w[1].0) {
            return Err(self.invalid("two landmarks share an id"));
        }
        Ok(World { landmarks })
    }

    /// All waypoints in driving order (laps then `then`).
    pub fn waypoints(&self) -> Vec<Vector2<f64>> {
        let lap: Vec<Vector2<f64>> = self
            .path
            .waypoints
            .iter()
            .map(|w| Vector2::new(w[0], w[1]))
            .collect();
        let mut all = Vec::new();
        for _ in 0..self.path.laps {
            all.extend_from_slice(&lap);
        }
        all.extend(self.path.then.iter().map(|w| Vector2::new(w[0], w[1])));
        all
    }

    pub fn control_period_ns(&self) -> u64 {
        (self.control_period_s * 1e9).round() as u64
    }

    pub fn sensor_period_ns(&self) -> u64 {
        (self.sensor.period_s * 1e9).round() as u64
    }

    pub fn initial_pose(&self) -> Vector3<f64> {
        Vector3::from(self.initial_pose)
    }

    pub fn initial_pose_cov(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::from(self.initial_pose_sigma).map(|s| s * s))
    }

    /// The filter's sensor configuration (honest: the simulator's noise).
    pub fn filter_config(&self) -> FilterConfig {
        FilterConfig {
            range_sigma_m: self.sensor.range_sigma_m,
            bearing_sigma_rad: self.sensor.bearing_sigma_rad,
            sensor: RangeBearingModel::new(self.sensor.offset_m),
            linearisation: self.linearisation,
            ..FilterConfig::default()
        }
    }

    /// The known map for localization: means drawn around the truth with `map_sigma_m`.
    pub fn known_map(&self, seed: u64) -> Result<LandmarkMap, ScenarioError> {
        let mut rng = super::stream_rng(seed, super::Stream::Map);
        let sigma = self.map_sigma_m;
        let mut map = LandmarkMap::new();
        for (id, truth) in self.world()?.landmarks {
            let noise = Vector2::new(
                super::sensor::gaussian(&mut rng),
                super::sensor::gaussian(&mut rng),
            ) * sigma;
            map.insert(MapLandmark {
                id,
                position_m: truth + noise,
                cov_m2: Matrix2::identity() * sigma * sigma,
            })?;
        }
        Ok(map)
    }

    /// The scenario's priors (means drawn around the truth), or `None` if it defines none.
    pub fn priors(&self, seed: u64) -> Result<Option<LandmarkMap>, ScenarioError> {
        let Some(config) = &self.priors else {
            return Ok(None);
        };
        let world = self.world()?;
        let mut rng = super::stream_rng(seed, super::Stream::Priors);
        let mut map = LandmarkMap::new();
        for &id in &config.ids {
            let truth = world
                .position(id)
                .ok_or_else(|| self.invalid(format!("prior for unknown landmark {id}")))?;
            let noise = Vector2::new(
                super::sensor::gaussian(&mut rng),
                super::sensor::gaussian(&mut rng),
            ) * config.sigma_m;
            map.insert(MapLandmark {
                id,
                position_m: truth + noise,
                cov_m2: Matrix2::identity() * config.sigma_m * config.sigma_m,
            })?;
        }
        Ok(Some(map))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_modified_builtin_survives_toml() {
        for name in ["loop", "bailey-smallmap"] {
            let mut s = Scenario::builtin(name).expect("built-in");
            s.sensor.clutter_per_scan = 2.0;
            s.sensor.miss_probability = 0.1;
            s.sensor.hide_ids = true;
            s.linearisation = kalmap_ekf::Linearisation::ObservabilityConstrained;
            s.covariance = kalmap_ekf::CovarianceForm::Compressed;
            let dir = std::env::temp_dir().join(format!("kalmap-scenario-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("dir");
            let file = dir.join(format!("{name}.toml"));
            std::fs::write(&file, s.to_toml().expect("toml")).expect("write");
            let back = Scenario::from_file(&file).expect("reads back");
            let _ = std::fs::remove_dir_all(&dir);
            assert_eq!(back, s, "{name}");
            assert_eq!(
                back.filter_config().linearisation,
                kalmap_ekf::Linearisation::ObservabilityConstrained
            );
        }
        let text = Scenario::builtin("loop")
            .expect("built-in")
            .to_toml()
            .expect("toml");
        assert!(text.contains("linearisation = \"current\""), "{text}");
        assert!(text.contains("covariance = \"dense\""), "{text}");
    }
}
