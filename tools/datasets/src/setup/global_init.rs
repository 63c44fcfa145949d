//! Global initialisation for localization without a known start (MRCLAM Datasets 1 and 9):
//! the pose that best explains the first sightings of the known map.
//!
//! Take the inputs from the start until the sightings cover `min_landmarks` distinct landmarks
//! (within `max_window_s`). Dead-reckon the controls from the window start, giving each sighting
//! `i` a relative pose `(d_i, δθ_i)`. For a start heading θ each sighting then implies a start
//! position `p_i(θ) = l_i − R(θ) d_i − r_i u(θ + δθ_i + β_i)`; the heading is the one (searched on a
//! 0.5° grid, then refined) minimising the spread of the `p_i`, the position is their mean.
//! Outlier sightings are trimmed once (residual > 3× the median) before the final fit.

use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::motion::{MotionModel, VelocityModel};
use kalmap_ekf::{Input, LandmarkMap};
use nalgebra::{Vector2, Vector3};

/// What was found, and from how many sightings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalFix {
    pub stamp_ns: u64,
    pub pose: Vector3<f64>,
    /// RMS spread of the implied start positions, m.
    pub spread_m: f64,
    pub sightings: usize,
}

struct Sighting {
    landmark: Vector2<f64>,
    rel: Vector3<f64>,
    range_m: f64,
    bearing_rad: f64,
}

fn implied(s: &Sighting, theta: f64) -> Vector2<f64> {
    let (sn, cs) = theta.sin_cos();
    let d = Vector2::new(cs * s.rel[0] - sn * s.rel[1], sn * s.rel[0] + cs * s.rel[1]);
    let a = theta + s.rel[2] + s.bearing_rad;
    s.landmark - d - s.range_m * Vector2::new(a.cos(), a.sin())
}

fn fit(sightings: &[&Sighting], theta: f64) -> (Vector2<f64>, f64) {
    let points: Vec<Vector2<f64>> = sightings.iter().map(|s| implied(s, theta)).collect();
    let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let spread = (points
        .iter()
        .map(|p| (p - mean).norm_squared())
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    (mean, spread)
}

fn best_heading(sightings: &[&Sighting]) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for k in 0..720 {
        let theta = wrap_angle(k as f64 * std::f64::consts::PI / 360.0);
        let (_, spread) = fit(sightings, theta);
        if spread < best.0 {
            best = (spread, theta);
        }
    }
    // Golden-section-free refinement: shrink a bracket around the grid optimum.
    let (mut theta, mut step) = (best.1, std::f64::consts::PI / 360.0);
    for _ in 0..40 {
        let here = fit(sightings, theta).1;
        let (lo, hi) = (
            fit(sightings, theta - step).1,
            fit(sightings, theta + step).1,
        );
        if lo < here && lo <= hi {
            theta -= step;
        } else if hi < here {
            theta += step;
        } else {
            step *= 0.5;
        }
    }
    wrap_angle(theta)
}

/// The start pose from the first sightings, or `None` if they never cover `min_landmarks`.
pub fn locate(
    inputs: &[Input],
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    let start_ns = inputs.first()?.stamp_ns();
    let model = VelocityModel::default();
    let mut rel = Vector3::zeros();
    let (mut last_ns, mut control) = (start_ns, Vector2::zeros());
    let mut sightings = Vec::new();
    let mut ids = std::collections::BTreeSet::new();
    for input in inputs {
        let t = input.stamp_ns();
        if (t - start_ns) as f64 * 1e-9 > max_window_s {
            break;
        }
        rel = model.step(&rel, &control, (t - last_ns) as f64 * 1e-9).pose;
        last_ns = t;
        match input {
            Input::Control { control: c, .. } => control = *c,
            Input::Scan { observations, .. } => {
                for o in observations {
                    if let Some(l) = map.get(o.landmark_id) {
                        ids.insert(o.landmark_id);
                        sightings.push(Sighting {
                            landmark: l.position_m,
                            rel,
                            range_m: o.z.range_m,
                            bearing_rad: o.z.bearing_rad,
                        });
                    }
                }
            }
        }
        if ids.len() >= min_landmarks && sightings.len() >= 2 * min_landmarks {
            break;
        }
    }
    if ids.len() < min_landmarks {
        return None;
    }
    let all: Vec<&Sighting> = sightings.iter().collect();
    let theta = best_heading(&all);
    let (mean, _) = fit(&all, theta);
    let mut residuals: Vec<f64> = all
        .iter()
        .map(|s| (implied(s, theta) - mean).norm())
        .collect();
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2].max(0.05);
    let kept: Vec<&Sighting> = all
        .iter()
        .zip(residuals.drain(..))
        .filter(|(_, r)| *r <= 3.0 * median)
        .map(|(s, _)| *s)
        .collect();
    let theta = best_heading(&kept);
    let (position, spread_m) = fit(&kept, theta);
    Some(GlobalFix {
        stamp_ns: start_ns,
        pose: Vector3::new(position[0], position[1], theta),
        spread_m,
        sightings: kept.len(),
    })
}
