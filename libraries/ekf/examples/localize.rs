//! Localize a simulated robot against a known map and print the error:
//! `cargo run -p kalmap-ekf --example localize`.
//!
//! A robot drives a circle inside a ring of 16 landmarks for 60 s. Its odometry and its
//! range-bearing sightings carry Gaussian noise (a fixed stream, so every run prints the same);
//! the filter predicts with the odometry and updates with each sighting, in localization
//! against the true map.

use kalmap_ekf::motion::{MotionModel, VelocityModel};
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Ekf, FilterConfig, LandmarkMap, MapLandmark, Mode, Observation};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

fn main() {
    // Standard normals: Box–Muller over a 64-bit linear congruential generator.
    let mut state = 7u64;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut normal =
        move || (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();

    let mut map = LandmarkMap::new();
    for id in 0..16 {
        let a = std::f64::consts::TAU * f64::from(id) / 16.0;
        let position_m = Vector2::new(12.0 * a.cos(), 8.0 + 12.0 * a.sin());
        let cov_m2 = Matrix2::identity() * 1e-4;
        map.insert(MapLandmark {
            id,
            position_m,
            cov_m2,
        })
        .expect("a valid landmark");
    }
    let model = VelocityModel::default();
    let config = FilterConfig::default();
    let (dt_s, control) = (0.1, Vector2::new(1.0, 0.125));
    let mut ekf = Ekf::new(
        config,
        Box::new(model),
        Vector3::zeros(),
        Matrix3::from_diagonal_element(1e-2),
    );
    ekf.switch_mode(Mode::Localization, Some(&map), None)
        .expect("a map to localize in");

    let mut truth = Vector3::zeros();
    let mut squared_errors_m2 = 0.0;
    let steps = 600;
    for _ in 0..steps {
        truth = model.step(&truth, &control, dt_s).pose;
        let m = model.control_covariance(&control, dt_s);
        let odometry =
            control + Vector2::new(m[(0, 0)].sqrt() * normal(), m[(1, 1)].sqrt() * normal());
        ekf.predict(&odometry, dt_s);
        for landmark in map.iter() {
            let Some(seen) = config.sensor.predict(&truth, &landmark.position_m) else {
                continue;
            };
            if seen.z[0] > 9.0 || seen.z[1].abs() > std::f64::consts::FRAC_PI_2 {
                continue;
            }
            let z = RangeBearing {
                range_m: seen.z[0] + config.range_sigma_m * normal(),
                bearing_rad: seen.z[1] + config.bearing_sigma_rad * normal(),
            };
            ekf.update(&Observation {
                landmark_id: landmark.id,
                z,
            });
        }
        squared_errors_m2 += (ekf.state().pose() - truth)
            .fixed_rows::<2>(0)
            .norm_squared();
    }
    let error = ekf.state().pose() - truth;
    println!(
        "after {:.0} s: position error {:.3} m, heading error {:.4} rad, position RMSE {:.3} m",
        steps as f64 * dt_s,
        error.fixed_rows::<2>(0).norm(),
        kalmap_ekf::angle::wrap_angle(error[2]),
        (squared_errors_m2 / f64::from(steps)).sqrt()
    );
}
