//! The simulated robot: a waypoint controller drives the true pose with exact arc motion; the
//! odometry reports the true control plus white noise of the scenario's density. A kidnap
//! carries the true pose elsewhere between two ticks.

use super::controller::WaypointController;
use super::rng::{Stream, stream_rng};
use super::scenario::Scenario;
use super::sensor::gaussian;
use kalmap_ekf::motion::{MotionModel, VelocityModel};
use nalgebra::{Vector2, Vector3};
use rand_chacha::ChaCha8Rng;

/// One control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotTick {
    pub index: u64,
    pub stamp_ns: u64,
    /// True pose at `stamp_ns`.
    pub truth: Vector3<f64>,
    /// The control actually applied from `stamp_ns` on.
    pub true_control: Vector2<f64>,
    /// What odometry reports for it (held until the next tick).
    pub odometry: Vector2<f64>,
}

#[derive(Debug, Clone)]
pub struct RobotSim {
    controller: WaypointController,
    model: VelocityModel,
    pose: Vector3<f64>,
    index: u64,
    max_ticks: u64,
    epoch_ns: u64,
    period_ns: u64,
    dt_s: f64,
    rng: ChaCha8Rng,
    /// The tick at which the robot is carried, and by how much (map frame).
    kidnap: Option<(u64, Vector3<f64>)>,
}

impl RobotSim {
    pub fn new(scenario: &Scenario, seed: u64) -> Self {
        let mut rng = stream_rng(seed, Stream::Robot);
        let sigma = scenario.initial_pose_sigma;
        let nominal = scenario.initial_pose();
        let pose = Vector3::new(
            nominal[0] + sigma[0] * gaussian(&mut rng),
            nominal[1] + sigma[1] * gaussian(&mut rng),
            kalmap_ekf::angle::wrap_angle(nominal[2] + sigma[2] * gaussian(&mut rng)),
        );
        let period_ns = scenario.control_period_ns();
        Self {
            controller: WaypointController::new(
                scenario.waypoints(),
                scenario.path.speed_mps,
                scenario.path.max_turn_rate_radps,
                scenario.path.reach_radius_m,
            ),
            model: VelocityModel::new(scenario.noise),
            pose,
            index: 0,
            max_ticks: (scenario.max_duration_s / scenario.control_period_s).ceil() as u64,
            epoch_ns: scenario.epoch_ns,
            period_ns,
            dt_s: period_ns as f64 * 1e-9,
            rng,
            kidnap: scenario.kidnap.map(|k| {
                let tick = (k.at_s / scenario.control_period_s).round() as u64;
                (tick, Vector3::new(k.dx_m, k.dy_m, k.dtheta_rad))
            }),
        }
    }
}

impl Iterator for RobotSim {
    type Item = RobotTick;

    fn next(&mut self) -> Option<RobotTick> {
        if self.index >= self.max_ticks {
            return None;
        }
        if let Some((tick, jump)) = self.kidnap
            && tick == self.index
        {
            self.pose += jump;
            self.pose[2] = kalmap_ekf::angle::wrap_angle(self.pose[2]);
        }
        let control = self.controller.control(&self.pose)?;
        let m = self.model.control_covariance(&control, self.dt_s);
        let odometry = Vector2::new(
            control[0] + m[(0, 0)].sqrt() * gaussian(&mut self.rng),
            control[1] + m[(1, 1)].sqrt() * gaussian(&mut self.rng),
        );
        let tick = RobotTick {
            index: self.index,
            stamp_ns: self.epoch_ns + self.index * self.period_ns,
            truth: self.pose,
            true_control: control,
            odometry,
        };
        self.pose = self.model.step(&self.pose, &control, self.dt_s).pose;
        self.index += 1;
        Some(tick)
    }
}
