//! Time-ordered processing of inputs: the one code path shared by `kalmap eval` and the
//! estimator process, so both produce the same estimates bit for bit.
//!
//! A control stamped `t` holds from `t` until the next control. Each input first predicts the
//! state from the previous input's stamp to its own with the control in force, then applies
//! itself. Inputs older than the last processed stamp are refused (the process reorders within
//! a window before calling this).

use crate::association::AssociationMethod;
use crate::association::Fate;
use crate::filter::Mode;
use crate::filter::{Ekf, Observation};
use crate::health::{Health, HealthConfig, HealthMonitor, HealthStatus};
use crate::odometry_scale::{OdometryScale, OdometryScaleConfig, ScanPrior};
use crate::recovery::{RecentInputs, RecoveryConfig};
use nalgebra::Vector2;

/// One input of the estimator.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A control `(v_mps, omega_radps)` (or the model's two components) held from `stamp_ns`.
    Control {
        stamp_ns: u64,
        control: Vector2<f64>,
    },
    /// A scan of observations taken at `stamp_ns`.
    Scan {
        stamp_ns: u64,
        observations: Vec<Observation>,
    },
}

impl Input {
    pub fn stamp_ns(&self) -> u64 {
        match self {
            Input::Control { stamp_ns, .. } | Input::Scan { stamp_ns, .. } => *stamp_ns,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("input stamped {stamp_ns} ns is older than the last processed input ({last_ns} ns)")]
pub struct OutOfOrder {
    pub stamp_ns: u64,
    pub last_ns: u64,
}

/// The filter plus its clock and the control in force.
#[derive(Debug)]
pub struct Estimator {
    pub(crate) ekf: Ekf,
    pub(crate) last_stamp_ns: Option<u64>,
    pub(crate) control: Vector2<f64>,
    pub(crate) inputs_processed: u64,
    pub(crate) inputs_refused: u64,
    /// Windowed NIS test over every scan's innovations.
    pub(crate) health: HealthMonitor,
    /// Scans after which the pose covariance was inflated to re-acquire.
    pub(crate) pose_inflations: u64,
    pub(crate) recovery: RecoveryConfig,
    /// The last inputs, searched for the pose while lost.
    pub(crate) recent: RecentInputs,
    /// Re-localizations after a loss.
    pub(crate) recoveries: u64,
    /// Sim time spent `ok`, `degraded` and `lost` (the verdict after each scan holds until
    /// the next input).
    pub(crate) health_time_s: HealthTime,
    /// The health verdict after the last scan (it changes only when a scan is observed or the
    /// window is reset), kept so the per-input bookkeeping does not re-sum the window.
    pub(crate) health_now: Health,
    /// The odometry's scales, estimated beside the filter.
    pub(crate) odometry_scale: OdometryScale,
}

/// Sim time spent in each health state, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HealthTime {
    pub ok_s: f64,
    pub degraded_s: f64,
    pub lost_s: f64,
}

impl HealthTime {
    /// `dt_s` more spent in `health`.
    pub fn add(&mut self, health: Health, dt_s: f64) {
        match health {
            Health::Ok => self.ok_s += dt_s,
            Health::Degraded => self.degraded_s += dt_s,
            Health::Lost => self.lost_s += dt_s,
        }
    }

    /// Fraction of the time spent `lost` (0 for no time).
    pub fn lost_fraction(&self) -> f64 {
        let total = self.ok_s + self.degraded_s + self.lost_s;
        if total > 0.0 {
            self.lost_s / total
        } else {
            0.0
        }
    }
}

impl Estimator {
    pub fn new(ekf: Ekf) -> Self {
        Self {
            ekf,
            last_stamp_ns: None,
            control: Vector2::zeros(),
            inputs_processed: 0,
            inputs_refused: 0,
            health: HealthMonitor::default(),
            pose_inflations: 0,
            recovery: RecoveryConfig::default(),
            recent: RecentInputs::default(),
            recoveries: 0,
            health_time_s: HealthTime::default(),
            health_now: Health::Ok,
            odometry_scale: OdometryScale::default(),
        }
    }

    /// Turns the online estimate of the odometry's scales on or off (and starts it afresh).
    pub fn set_odometry_scale_config(&mut self, config: OdometryScaleConfig) {
        self.odometry_scale = OdometryScale::new(config);
    }

    /// The odometry's scales as estimated so far (factors of 1 with σ from the prior when
    /// the estimate is off).
    pub fn odometry_scale(&self) -> &OdometryScale {
        &self.odometry_scale
    }

    /// Re-localizations after a loss (see [`crate::recovery`]).
    pub fn recoveries(&self) -> u64 {
        self.recoveries
    }

    /// Sim time spent in each health state so far.
    pub fn health_time(&self) -> HealthTime {
        self.health_time_s
    }

    /// Replaces when and how a lost filter re-localizes.
    pub fn set_recovery_config(&mut self, config: RecoveryConfig) {
        self.recovery = config;
        self.recent = RecentInputs::default();
    }

    pub fn recovery_config(&self) -> &RecoveryConfig {
        &self.recovery
    }

    /// Scans after which the pose covariance was inflated to re-acquire (see
    /// [`HealthConfig::lost_pose_inflation`]).
    pub fn pose_inflations(&self) -> u64 {
        self.pose_inflations
    }

    /// Replaces the health test's window and thresholds (and forgets its window).
    pub fn set_health_config(&mut self, config: HealthConfig) {
        self.health = HealthMonitor::new(config);
        self.health_now = self.health.status().health;
    }

    /// The health test's verdict after the last scan.
    pub fn health(&self) -> HealthStatus {
        self.health.status()
    }

    pub fn ekf(&self) -> &Ekf {
        &self.ekf
    }

    /// Direct access, e.g. for mode switches between inputs.
    /// The filter, without the clock (a checkpoint restores into a freshly built one).
    pub fn into_ekf(self) -> Ekf {
        self.ekf
    }

    /// Brings the filter's covariance up to date everywhere ([`Ekf::settle`]).
    pub fn settle(&mut self) {
        self.ekf.settle();
    }

    pub fn ekf_mut(&mut self) -> &mut Ekf {
        &mut self.ekf
    }

    pub fn last_stamp_ns(&self) -> Option<u64> {
        self.last_stamp_ns
    }

    pub fn inputs_processed(&self) -> u64 {
        self.inputs_processed
    }

    pub fn inputs_refused(&self) -> u64 {
        self.inputs_refused
    }

    /// Sets the clock without predicting (a filter placed at a known pose at `stamp_ns`).
    pub fn start_clock_at(&mut self, stamp_ns: u64) {
        self.last_stamp_ns = Some(stamp_ns);
    }

    /// Sets the control in force without processing an input: a run that starts after its
    /// first control predicts from the start with the one in force then.
    pub fn set_control(&mut self, control: Vector2<f64>) {
        self.control = control;
    }

    /// Predicts from the last stamp to `stamp_ns` with the control in force.
    fn advance_to(&mut self, stamp_ns: u64) -> Result<(), OutOfOrder> {
        if let Some(last_ns) = self.last_stamp_ns {
            if stamp_ns < last_ns {
                self.inputs_refused += 1;
                return Err(OutOfOrder { stamp_ns, last_ns });
            }
            let dt_s = (stamp_ns - last_ns) as f64 * 1e-9;
            let scale = &mut self.odometry_scale;
            let (raw, control) = (self.control, scale.apply(&self.control));
            if scale.active_for(&self.ekf) {
                scale.follow_mode(self.ekf.mode());
                let mut g = None;
                self.ekf.predict_with(&control, dt_s, |f, v| {
                    let (extra, jac_scale) = scale.predict(f, v, &raw, dt_s);
                    g = Some(jac_scale);
                    extra
                });
                if let Some(g) = g {
                    let terms = scale.landmark_cross_terms(&g);
                    self.ekf.add_to_pose_cross_covariance(&terms);
                }
            } else {
                // Held: the state goes on without its correlation with the scales.
                scale.forget_correlation();
                self.ekf.predict(&control, dt_s);
            }
            self.health_time_s.add(self.health_now, dt_s);
        }
        self.last_stamp_ns = Some(stamp_ns);
        Ok(())
    }

    /// Processes one input; returns the outcome of each observation of a scan.
    pub fn process(&mut self, input: &Input) -> Result<Vec<Fate>, OutOfOrder> {
        let control_before = self.control;
        self.advance_to(input.stamp_ns())?;
        self.inputs_processed += 1;
        let fates = if self.searching(input.stamp_ns()) {
            self.hold(input)
        } else {
            let fates = self.apply(input);
            self.recent.observe(input.stamp_ns(), &fates);
            fates
        };
        self.recover_if_lost(input, control_before);
        Ok(fates)
    }

    /// Whether recovery applies to this filter: enabled, and sightings that name their
    /// landmarks (the search needs identities).
    fn can_recover(&self) -> bool {
        self.recovery.enabled && self.ekf.association().method == AssociationMethod::Known
    }

    /// Whether the filter is lost, its sightings gated out, and still searching at `now_ns`
    /// (for at most a window). Lost on the windowed NIS alone (a burst of outliers on one
    /// landmark while the others still fit) it goes on fusing what fits.
    fn searching(&self, now_ns: u64) -> bool {
        self.can_recover()
            && self.recovery.hold_fusion
            && self
                .recent
                .rejections_pile_up(self.recovery.rejected_fraction)
            && self.recent.lost_since_ns.is_some_and(|since| {
                now_ns.saturating_sub(since) as f64 * 1e-9 <= self.recovery.max_window_s
            })
    }

    /// An input while searching: a control is followed, a scan is not fused (its sightings
    /// count as gated out, with no NIS: the health window ignores them).
    fn hold(&mut self, input: &Input) -> Vec<Fate> {
        match input {
            Input::Control { control, .. } => {
                self.control = *control;
                Vec::new()
            }
            Input::Scan { observations, .. } => {
                vec![Fate::Rejected { nis: f64::NAN }; observations.len()]
            }
        }
    }

    /// Keeps the last inputs; while health says `lost`, searches them once a second for the
    /// pose against the map the filter has, and re-enters tracking at a fix.
    fn recover_if_lost(&mut self, input: &Input, control_before: Vector2<f64>) {
        if !self.can_recover() {
            return;
        }
        let config = self.recovery;
        self.recent.push(input, control_before, config.max_window_s);
        let now_ns = input.stamp_ns();
        let lost = self.health_now == Health::Lost;
        if !lost {
            self.recent.lost_since_ns = None;
            if !self.recent.rejections_pile_up(config.rejected_fraction) {
                return;
            }
        } else {
            self.recent.lost_since_ns.get_or_insert(now_ns);
        }
        if !matches!(input, Input::Scan { .. }) || !self.recent.due(now_ns, config.retry_s) {
            return;
        }
        let map = match self.ekf.mode() {
            Mode::Localization => self.ekf.fixed_map().clone(),
            Mode::Slam | Mode::PriorSlam => self.ekf.current_map(),
        };
        let found = self
            .recent
            .relocalize(self.ekf.motion(), &map, &config, now_ns);
        if let Some(pose) = found {
            // A fix the estimate already agrees with says the filter was not lost (a burst of
            // outliers): it keeps its pose and what it knows. Only a fix it cannot explain
            // moves it.
            let state = self.ekf.state();
            let agrees = crate::recovery::agrees(&state.pose(), &(config.pose_cov() * 2.0), &pose);
            if !agrees {
                self.ekf.reset_pose(pose, config.pose_cov());
                self.odometry_scale.forget_pose_correlation();
                self.recoveries += 1;
            }
            // Either way the pose is vouched for: the test judges what follows.
            self.health = HealthMonitor::new(*self.health.config());
            self.health_now = self.health.status().health;
            self.recent.lost_since_ns = None;
            self.recent.clear_rejections();
        }
    }

    fn apply(&mut self, input: &Input) -> Vec<Fate> {
        match input {
            Input::Control { control, .. } => {
                self.control = *control;
                Vec::new()
            }
            Input::Scan {
                stamp_ns,
                observations,
            } => {
                let prior = self
                    .odometry_scale
                    .active_for(&self.ekf)
                    .then(|| ScanPrior::of(self.ekf.state()));
                let fates = self.ekf.update_scan(observations);
                self.health.observe_scan(*stamp_ns, &fates);
                self.health_now = self.health.status().health;
                if let Some(prior) = prior.filter(|_| self.odometry_scale.active_for(&self.ekf)) {
                    let trusted = self.health_now == Health::Ok;
                    self.odometry_scale
                        .condition(&prior, self.ekf.state(), trusted);
                }

                let health = self.health.config();
                let inflation = health.lost_pose_inflation;
                let all_gated =
                    !fates.is_empty() && fates.iter().all(|f| matches!(f, Fate::Rejected { .. }));
                let below_caps = || {
                    let pose_cov = self.ekf.state().pose_cov();
                    (pose_cov[(0, 0)] + pose_cov[(1, 1)]).sqrt() < health.lost_position_sigma_max_m
                        && pose_cov[(2, 2)].sqrt() < health.lost_heading_sigma_max_rad
                };
                if inflation > 1.0 && all_gated && self.health.starved() && below_caps() {
                    self.ekf.inflate_pose_covariance(inflation);
                    self.pose_inflations += 1;
                }
                fates
            }
        }
    }
}
