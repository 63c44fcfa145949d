//! A small synthetic world for tests that need no simulator: landmarks on a ring, a robot
//! circling inside it, noise from a fixed linear congruential stream (reproducible, no deps).

use kalmap_ekf::filter::{FilterConfig, Observation};
use kalmap_ekf::motion::{MotionModel, VelocityModel, VelocityNoise};
use kalmap_ekf::observation::{RangeBearing, RangeBearingModel};
use kalmap_ekf::{Ekf, Input, LandmarkMap, MapLandmark, Mode};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Deterministic standard normals (Box–Muller over a 64-bit LCG).
pub struct Normals(u64);

impl Normals {
    pub fn new(seed: u64) -> Self {
        Self(
            seed.wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407),
        )
    }
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

pub fn config() -> FilterConfig {
    FilterConfig {
        range_sigma_m: 0.1,
        range_sigma_per_m: 0.0,
        bearing_sigma_rad: 0.01,
        gate_probability: 0.999,
        sensor: RangeBearingModel::new([0.2, 0.05]),
        update_iterations: 1,
        linearisation: kalmap_ekf::Linearisation::Current,
        stamp_sigma_s: 0.0,
        cauchy_half_weight_nis: 0.0,
    }
}

pub fn noise() -> VelocityNoise {
    VelocityNoise {
        v_const: 1e-4,
        v_per_v2: 1e-3,
        v_per_w2: 1e-4,
        w_const: 1e-4,
        w_per_v2: 1e-4,
        w_per_w2: 1e-3,
        additive: [1e-6, 1e-6, 1e-7],
    }
}

pub fn new_ekf() -> Ekf {
    new_ekf_with(config())
}

/// [`new_ekf`] with another filter configuration.
pub fn new_ekf_with(config: FilterConfig) -> Ekf {
    Ekf::new(
        config,
        Box::new(VelocityModel::new(noise())),
        Vector3::zeros(),
        Matrix3::from_diagonal_element(1e-4),
    )
}

/// `n` landmarks on a ring of radius 12 m around (0, 8).
pub fn ring_landmarks(n: usize) -> Vec<(u32, Vector2<f64>)> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            (
                k as u32 + 1,
                Vector2::new(12.0 * a.cos(), 8.0 + 12.0 * a.sin()),
            )
        })
        .collect()
}

/// Inputs of a robot circling at (v, ω) = (1, 0.125), scanning every 5th step of 0.1 s:
/// landmarks within 9 m and ±90° are seen, at most `per_scan` per scan.
pub fn circle_inputs(
    steps: usize,
    landmarks: &[(u32, Vector2<f64>)],
    per_scan: usize,
    seed: u64,
) -> Vec<Input> {
    let model = VelocityModel::new(noise());
    let sensor = config().sensor;
    let mut rng = Normals::new(seed);
    let mut truth = Vector3::zeros();
    let dt_ns = 100_000_000u64;
    let mut inputs = Vec::new();
    for k in 0..steps {
        let stamp_ns = k as u64 * dt_ns;
        let control = Vector2::new(1.0, 0.125);
        let m = model.control_covariance(&control, 0.1);
        let odometry =
            control + Vector2::new(m[(0, 0)].sqrt() * rng.next(), m[(1, 1)].sqrt() * rng.next());
        inputs.push(Input::Control {
            stamp_ns,
            control: odometry,
        });
        if k % 5 == 0 {
            let mut observations = Vec::new();
            for (id, l) in landmarks {
                let Some(p) = sensor.predict(&truth, l) else {
                    continue;
                };
                if p.z[0] < 9.0
                    && p.z[1].abs() < std::f64::consts::FRAC_PI_2
                    && observations.len() < per_scan
                {
                    let z = RangeBearing {
                        range_m: p.z[0] + 0.1 * rng.next(),
                        bearing_rad: p.z[1] + 0.01 * rng.next(),
                    };
                    observations.push(Observation {
                        landmark_id: *id,
                        z,
                    });
                }
            }
            inputs.push(Input::Scan {
                stamp_ns,
                observations,
            });
        }
        truth = model.step(&truth, &control, 0.1).pose;
    }
    inputs
}

/// A filter at the origin with pose covariance `pose_cov` and one landmark, id 7 at `landmark`
/// with covariance `landmark_cov` × I: in its map in localization, as a prior in its state
/// otherwise (prior-slam).
pub fn one_landmark_filter(
    config: FilterConfig,
    pose_cov: Matrix3<f64>,
    landmark: [f64; 2],
    landmark_cov: f64,
    mode: Mode,
) -> Ekf {
    let mut ekf = Ekf::new(
        config,
        Box::new(VelocityModel::new(noise())),
        Vector3::zeros(),
        pose_cov,
    );
    let mut map = LandmarkMap::new();
    map.insert(MapLandmark {
        id: 7,
        position_m: Vector2::from(landmark),
        cov_m2: Matrix2::identity() * landmark_cov,
    })
    .expect("valid landmark");
    match mode {
        Mode::Localization => ekf.switch_mode(Mode::Localization, Some(&map), None),
        _ => ekf.switch_mode(Mode::PriorSlam, None, Some(&map)),
    }
    .expect("switches");
    ekf
}

/// What [`config`]'s sensor sees of landmark 7 at `landmark` from `pose`, with
/// `bearing_error_rad` added.
pub fn sighting_of_7(landmark: [f64; 2], pose: [f64; 3], bearing_error_rad: f64) -> Observation {
    let z = config()
        .sensor
        .predict(&Vector3::from(pose), &Vector2::from(landmark))
        .expect("in range")
        .z;
    Observation {
        landmark_id: 7,
        z: RangeBearing {
            range_m: z[0],
            bearing_rad: z[1] + bearing_error_rad,
        },
    }
}
