//! The simulated world: scenarios, a waypoint controller, the robot and the range-bearing
//! sensor, used by `kalmap-robot`, `kalmap-sensor`, the logger and `kalmap eval`. Seeded
//! (ChaCha8) and deterministic; the robot and the sensor draw noise from separate streams
//! derived from one seed, so each process can reproduce its part alone.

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
