//! The simulator as a stream of estimator inputs, tick by tick, in the order the process
//! group delivers them: the tick's control, then its scan (same stamp).

use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::pipeline::Input;
use kalmap_sim::{RobotSim, Scenario, ScenarioError, SensorSim};
use nalgebra::Vector3;

/// Everything stamped at one control tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickInputs {
    pub stamp_ns: u64,
    pub truth: Vector3<f64>,
    pub inputs: Vec<Input>,
    /// For scoring association: the landmark behind each observation of the tick's scan
    /// (`None` for clutter), in scan order.
    pub scan_truth: Vec<Option<u32>>,
}

pub struct SimInputs {
    robot: RobotSim,
    sensor: SensorSim,
}

impl SimInputs {
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self, ScenarioError> {
        Ok(Self {
            robot: RobotSim::new(scenario, seed),
            sensor: SensorSim::new(scenario.world()?, scenario.sensor, scenario.epoch_ns, seed),
        })
    }
}

impl Iterator for SimInputs {
    type Item = TickInputs;

    fn next(&mut self) -> Option<TickInputs> {
        let tick = self.robot.next()?;
        let mut inputs = vec![Input::Control {
            stamp_ns: tick.stamp_ns,
            control: tick.odometry,
        }];
        let mut scan_truth = Vec::new();
        if let Some(scan) = self.sensor.observe(tick.stamp_ns, &tick.truth) {
            scan_truth = scan.iter().map(|o| o.true_id).collect();
            let observations = scan
                .iter()
                .map(|o| Observation {
                    landmark_id: o.landmark_id,
                    z: RangeBearing {
                        range_m: o.range_m,
                        bearing_rad: o.bearing_rad,
                    },
                })
                .collect();
            inputs.push(Input::Scan {
                stamp_ns: tick.stamp_ns,
                observations,
            });
        }
        Some(TickInputs {
            stamp_ns: tick.stamp_ns,
            truth: tick.truth,
            inputs,
            scan_truth,
        })
    }
}
