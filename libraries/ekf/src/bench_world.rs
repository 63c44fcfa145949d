//! The map the benchmarks time the filter on (`kalmap bench ekf` and the crate's divan
//! benches): landmarks on a grid within sensor reach, a SLAM filter holding them with a dense,
//! correlated covariance.

use crate::filter::Observation;
use crate::motion::VelocityModel;
use crate::observation::RangeBearing;
use crate::{Ekf, FilterConfig, LandmarkMap, MapLandmark, Mode};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Landmarks on a grid around the robot, every one within sensor reach of the origin.
pub fn grid(n: usize) -> Vec<(u32, Vector2<f64>)> {
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|k| {
            let (i, j) = ((k % side) as f64, (k / side) as f64);
            (
                k as u32 + 1,
                Vector2::new(2.0 + 1.5 * i, -0.75 * side as f64 + 1.5 * j),
            )
        })
        .collect()
}

/// A SLAM filter holding `n` landmarks with a dense, correlated covariance.
pub fn filter_with(n: usize) -> Ekf {
    let mut ekf = Ekf::new(
        FilterConfig::default(),
        Box::new(VelocityModel::default()),
        Vector3::zeros(),
        Matrix3::from_diagonal_element(1e-2),
    );
    let mut map = LandmarkMap::new();
    for (id, p) in grid(n) {
        let _ = map.insert(MapLandmark {
            id,
            position_m: p,
            cov_m2: Matrix2::identity() * 0.04,
        });
    }
    let _ = ekf.switch_mode(Mode::Localization, Some(&map), None);
    let _ = ekf.switch_mode(Mode::Slam, None, None);
    // A few moves and updates correlate everything with the robot.
    for k in 0..5 {
        ekf.predict(&Vector2::new(0.5, 0.05), 0.1);
        let (id, p) = grid(n)[k % n];
        if let Some(pred) = ekf.config().sensor.predict(&ekf.state().pose(), &p) {
            ekf.update(&Observation {
                landmark_id: id,
                z: RangeBearing {
                    range_m: pred.z[0],
                    bearing_rad: pred.z[1],
                },
            });
        }
    }
    ekf
}
