//! Global initialisation for localization without a known start (MRCLAM Datasets 1 and 9):
//! the pose that best explains the first sightings of the known map.
//!
//! Take the inputs from the first sighting of a map landmark until the sightings cover
//! `min_landmarks` distinct landmarks and [`MIN_SIGHTINGS`] sightings (within `max_window_s`).
//! Dead-reckon the controls from that first sighting, giving each sighting `i` a relative pose
//! `(d_i, δθ_i)`. For a heading θ at the first sighting each sighting then implies a position `p_i(θ) = l_i − R(θ) d_i − r_i u(θ + δθ_i + β_i)`; the heading is the one (searched on a
//! 0.5° grid, then refined) minimising the spread of the `p_i`, the position is their mean.
//! The sighted landmarks must also span [`MIN_EXTENT_M`] (one cluster is ambiguous).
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
    /// Sightings the fix explains (within 3× the median residual) ...
    pub sightings: usize,
    /// ... of the window's.
    pub window_sightings: usize,
}

/// The sighted landmarks must span at least this much (largest pairwise distance): a few
/// landmarks close together fix the heading poorly, and a layout that repeats (MRCLAM's clusters
/// of two or three landmarks 0.18 m apart) fits two different poses equally well.
const MIN_EXTENT_M: f64 = 1.0;

/// Enough sightings that a few outliers are trimmed rather than fitted.
const MIN_SIGHTINGS: usize = 20;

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

/// The pose at the first sighting of a map landmark from which the sightings of the following
/// `max_window_s` cover `min_landmarks` (and [`MIN_EXTENT_M`]); `None` if no sighting does.
/// Dead reckoning starts at that sighting, so time spent seeing nothing costs nothing, and a
/// window that fails moves on to the next sighting at least a second later.
pub fn locate(
    inputs: &[Input],
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    let mut control = Vector2::zeros();
    let mut last_tried_ns: Option<u64> = None;
    for (k, input) in inputs.iter().enumerate() {
        match input {
            Input::Control { control: c, .. } => control = *c,
            Input::Scan {
                stamp_ns,
                observations,
            } => {
                let sees_map = observations
                    .iter()
                    .any(|o| map.get(o.landmark_id).is_some());
                let tried_recently =
                    last_tried_ns.is_some_and(|t| stamp_ns.saturating_sub(t) < 1_000_000_000);
                if sees_map && !tried_recently {
                    last_tried_ns = Some(*stamp_ns);
                    let fix = locate_from(&inputs[k..], control, map, min_landmarks, max_window_s);
                    if fix.is_some() {
                        return fix;
                    }
                }
            }
        }
    }
    None
}

/// [`locate`] with the window anchored at the first sighting of `inputs`; `control` is the one
/// in effect when `inputs` begin.
fn locate_from(
    inputs: &[Input],
    mut control: Vector2<f64>,
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    let model = VelocityModel::default();
    let mut rel = Vector3::zeros();
    // Stamp of the first sighting (the fix's stamp) and of the last dead-reckoning step.
    let mut anchor: Option<(u64, u64)> = None;
    let mut sightings = Vec::new();
    // Distinct landmarks seen, and their extent (largest pairwise distance).
    let mut seen: Vec<(u32, Vector2<f64>)> = Vec::new();
    let mut extent_m: f64 = 0.0;
    for input in inputs {
        let t = input.stamp_ns();
        if let Some((start_ns, last_ns)) = anchor.as_mut() {
            if (t - *start_ns) as f64 * 1e-9 > max_window_s {
                break;
            }
            rel = model
                .step(&rel, &control, (t - *last_ns) as f64 * 1e-9)
                .pose;
            *last_ns = t;
        }
        match input {
            Input::Control { control: c, .. } => control = *c,
            Input::Scan { observations, .. } => {
                for o in observations {
                    if let Some(l) = map.get(o.landmark_id) {
                        anchor.get_or_insert((t, t));
                        if seen.iter().all(|(id, _)| *id != o.landmark_id) {
                            for (_, p) in &seen {
                                extent_m = extent_m.max((p - l.position_m).norm());
                            }
                            seen.push((o.landmark_id, l.position_m));
                        }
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
        if seen.len() >= min_landmarks
            && sightings.len() >= MIN_SIGHTINGS
            && extent_m >= MIN_EXTENT_M
        {
            break;
        }
    }
    if seen.len() < min_landmarks || extent_m < MIN_EXTENT_M {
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
        stamp_ns: anchor?.0,
        pose: Vector3::new(position[0], position[1], theta),
        spread_m,
        sightings: kept.len(),
        window_sightings: all.len(),
    })
}
