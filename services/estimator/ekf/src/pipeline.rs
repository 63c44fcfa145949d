//! Time-ordered processing of inputs: the one code path shared by `kalmap eval` and the
//! estimator process, so both produce the same estimates bit for bit.
//!
//! A control stamped `t` holds from `t` until the next control. Each input first predicts the
//! state from the previous input's stamp to its own with the control in force, then applies
//! itself. Inputs older than the last processed stamp are refused (the process reorders within
//! a window before calling this).

use crate::association::Fate;
use crate::filter::{Ekf, Observation};
use crate::health::{HealthConfig, HealthMonitor, HealthStatus};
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
        }
    }

    /// Scans after which the pose covariance was inflated to re-acquire (see
    /// [`HealthConfig::lost_pose_inflation`]).
    pub fn pose_inflations(&self) -> u64 {
        self.pose_inflations
    }

    /// Replaces the health test's window and thresholds (and forgets its window).
    pub fn set_health_config(&mut self, config: HealthConfig) {
        self.health = HealthMonitor::new(config);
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
            self.ekf.predict(&self.control, dt_s);
        }
        self.last_stamp_ns = Some(stamp_ns);
        Ok(())
    }

    /// Processes one input; returns the outcome of each observation of a scan.
    pub fn process(&mut self, input: &Input) -> Result<Vec<Fate>, OutOfOrder> {
        self.advance_to(input.stamp_ns())?;
        self.inputs_processed += 1;
        Ok(match input {
            Input::Control { control, .. } => {
                self.control = *control;
                Vec::new()
            }
            Input::Scan {
                stamp_ns,
                observations,
            } => {
                let fates = self.ekf.update_scan(observations);
                self.health.observe_scan(*stamp_ns, &fates);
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
        })
    }
}
