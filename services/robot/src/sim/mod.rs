//! Simulation: world, scenario, waypoint controller, robot and sensor.

mod controller;
mod filter_setup;
mod rng;
mod robot;
mod scenario;
mod scenario_builtins;
mod sensor;
mod world;

pub use controller::WaypointController;
pub use filter_setup::SetupError;
pub use rng::{Stream, stream_rng};
pub use robot::{RobotSim, RobotTick};
pub use scenario::{
    KidnapConfig, PathConfig, PriorConfig, RangeBias, Scenario, ScenarioError, SensorConfig,
    WorldConfig,
};
pub use sensor::{SensorSim, TrueObservation};
pub use world::World;
