//! Global localization: the pose that best explains a window of sightings of a known map
//! (identified landmarks). It starts localization without a known start (MRCLAM Datasets 1
//! and 9) and re-localizes a filter that lost its pose ([`crate::recovery`]).
//!
//! Take the inputs from the first sighting of a map landmark until the sightings cover
//! `min_landmarks` distinct landmarks and `MIN_SIGHTINGS` sightings (within `max_window_s`).
//! Dead-reckon the controls from that first sighting, giving each sighting `i` a relative pose
//! `(d_i, δθ_i)`. For a heading θ at the first sighting each sighting then implies a position `p_i(θ) = l_i − R(θ) d_i − r_i u(θ + δθ_i + β_i)`; the heading is the one (searched on a
//! 0.5° grid, then refined) minimising the spread of the `p_i`, the position is their mean.
//! The sighted landmarks must also span `MIN_EXTENT_M` (one cluster is ambiguous).
//! Outlier sightings are trimmed once (residual > 3× the median) before the final fit.

use crate::angle::wrap_angle;
use crate::map::LandmarkMap;
use crate::motion::{MotionModel, VelocityModel};
use crate::pipeline::Input;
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

/// What a window's sightings of map landmarks cover: the distinct landmarks, their extent
/// (largest pairwise distance) and the number of sightings.
#[derive(Default)]
struct Coverage {
    seen: Vec<(u32, Vector2<f64>)>,
    extent_m: f64,
    sightings: usize,
}

impl Coverage {
    fn add(&mut self, id: u32, position_m: Vector2<f64>) {
        self.sightings += 1;
        if self.seen.iter().all(|(seen_id, _)| *seen_id != id) {
            for (_, p) in &self.seen {
                self.extent_m = self.extent_m.max((p - position_m).norm());
            }
            self.seen.push((id, position_m));
        }
    }

    /// Enough landmarks, far enough apart, to fix a pose.
    fn spans(&self, min_landmarks: usize) -> bool {
        self.seen.len() >= min_landmarks && self.extent_m >= MIN_EXTENT_M
    }

    /// That, and enough sightings to trim outliers.
    fn suffices(&self, min_landmarks: usize) -> bool {
        self.spans(min_landmarks) && self.sightings >= MIN_SIGHTINGS
    }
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

/// How many of the least-squares spread's best local minima over the heading are tried.
const HEADING_CANDIDATES: usize = 3;

/// The headings at the [`HEADING_CANDIDATES`] lowest local minima of the spread (on a 0.5°
/// grid), lowest first.
fn candidate_headings(sightings: &[&Sighting]) -> Vec<f64> {
    const STEPS: usize = 720;
    let theta = |k: usize| wrap_angle(k as f64 * std::f64::consts::PI / 360.0);
    let spreads: Vec<f64> = (0..STEPS).map(|k| fit(sightings, theta(k)).1).collect();
    let mut minima: Vec<(f64, f64)> = (0..STEPS)
        .filter(|&k| {
            let (before, after) = ((k + STEPS - 1) % STEPS, (k + 1) % STEPS);
            spreads[k] <= spreads[before] && spreads[k] < spreads[after]
        })
        .map(|k| (spreads[k], theta(k)))
        .collect();
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    minima
        .into_iter()
        .take(HEADING_CANDIDATES)
        .map(|(_, t)| t)
        .collect()
}

/// The heading near `theta` that minimises the spread: a bracket shrunk around it, starting
/// at the grid's 0.5°.
fn refine_heading(sightings: &[&Sighting], mut theta: f64) -> f64 {
    let mut step = std::f64::consts::PI / 360.0;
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

/// From `theta`: the sightings within 3× the median residual of the fit there (at least
/// 0.05 m), the heading refined on them, and those.
fn trimmed_fit<'a>(all: &[&'a Sighting], theta: f64) -> (f64, Vec<&'a Sighting>) {
    let theta = refine_heading(all, theta);
    let (mean, _) = fit(all, theta);
    let residuals: Vec<f64> = all
        .iter()
        .map(|s| (implied(s, theta) - mean).norm())
        .collect();
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2].max(0.05);
    let kept: Vec<&Sighting> = all
        .iter()
        .zip(&residuals)
        .filter(|(_, r)| **r <= 3.0 * median)
        .map(|(s, _)| *s)
        .collect();
    (refine_heading(&kept, theta), kept)
}

/// The pose at the first sighting of a map landmark from which the sightings of the following
/// `max_window_s` cover `min_landmarks` (and `MIN_EXTENT_M`); `None` if no sighting does.
/// Dead reckoning starts at that sighting, so time spent seeing nothing costs nothing, and a
/// window that fails moves on to the next sighting at least a second later.
pub fn locate(
    inputs: &[Input],
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    locate_with(
        &VelocityModel::default(),
        inputs,
        map,
        min_landmarks,
        max_window_s,
    )
}

/// [`locate`], dead-reckoning with `model`'s mean motion.
pub fn locate_with(
    model: &dyn MotionModel,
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
                    let fix = locate_from(
                        model,
                        &inputs[k..],
                        control,
                        map,
                        min_landmarks,
                        max_window_s,
                    );
                    if fix.is_some() {
                        return fix;
                    }
                }
            }
        }
    }
    None
}

/// The pose at the latest sighting from which the sightings up to the end of `inputs` cover
/// `min_landmarks` (and 20 sightings spanning 1 m, as [`locate`]) within `max_window_s`: the fix
/// a lost filter needs, from the newest evidence only, so that a jump in the true pose
/// (a kidnap) a few seconds ago is not averaged into it. `None` if the whole window does not
/// cover them.
pub fn locate_latest(
    model: &dyn MotionModel,
    inputs: &[Input],
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    let end_ns = inputs.last()?.stamp_ns();
    let mut coverage = Coverage::default();
    for k in (0..inputs.len()).rev() {
        let Input::Scan {
            stamp_ns,
            observations,
        } = &inputs[k]
        else {
            continue;
        };
        if end_ns.saturating_sub(*stamp_ns) as f64 * 1e-9 > max_window_s {
            return None;
        }
        for o in observations {
            if let Some(l) = map.get(o.landmark_id) {
                coverage.add(o.landmark_id, l.position_m);
            }
        }
        if coverage.suffices(min_landmarks) {
            let control = control_in_force(&inputs[..k]);
            return locate_from(
                model,
                &inputs[k..],
                control,
                map,
                min_landmarks,
                max_window_s,
            );
        }
    }
    None
}

/// The control the last control input of `inputs` set (zero if none).
pub(crate) fn control_in_force(inputs: &[Input]) -> Vector2<f64> {
    inputs
        .iter()
        .rev()
        .find_map(|i| match i {
            Input::Control { control, .. } => Some(*control),
            Input::Scan { .. } => None,
        })
        .unwrap_or_else(Vector2::zeros)
}

/// [`locate`] with the window anchored at the first sighting of `inputs`; `control` is the one
/// in effect when `inputs` begin.
fn locate_from(
    model: &dyn MotionModel,
    inputs: &[Input],
    mut control: Vector2<f64>,
    map: &LandmarkMap,
    min_landmarks: usize,
    max_window_s: f64,
) -> Option<GlobalFix> {
    let mut rel = Vector3::zeros();
    // Stamp of the first sighting (the fix's stamp) and of the last dead-reckoning step.
    let mut anchor: Option<(u64, u64)> = None;
    let mut sightings = Vec::new();
    let mut coverage = Coverage::default();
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
                        coverage.add(o.landmark_id, l.position_m);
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
        if coverage.suffices(min_landmarks) {
            break;
        }
    }
    if !coverage.spans(min_landmarks) {
        return None;
    }
    let all: Vec<&Sighting> = sightings.iter().collect();
    // The lowest spread over every sighting can belong to a wrong heading when a few gross
    // outliers sit far out at the right one: of the few best candidates, keep the one whose
    // trimmed fit explains the most sightings (then the smaller spread).
    let (theta, kept, (position, spread_m)) = candidate_headings(&all)
        .into_iter()
        .map(|theta| {
            let (theta, kept) = trimmed_fit(&all, theta);
            let position_and_spread = fit(&kept, theta);
            (theta, kept, position_and_spread)
        })
        .max_by(|a, b| a.1.len().cmp(&b.1.len()).then(b.2.1.total_cmp(&a.2.1)))?;
    Some(GlobalFix {
        stamp_ns: anchor?.0,
        pose: Vector3::new(position[0], position[1], theta),
        spread_m,
        sightings: kept.len(),
        window_sightings: all.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Observation;
    use crate::map::MapLandmark;
    use crate::observation::RangeBearing;
    use nalgebra::Matrix2;

    #[test]
    fn a_still_robot_is_found_exactly_despite_sightings_with_the_bearing_off_by_pi() {
        let truth = Vector3::new(1.0, 2.0, 0.5);
        let landmarks = [(6, 3.0, 2.5), (7, 2.5, 4.0), (8, 0.0, 4.0), (9, 3.5, 0.5)];
        let mut map = LandmarkMap::new();
        for (id, x, y) in landmarks {
            let position_m = Vector2::new(x, y);
            let cov_m2 = Matrix2::identity() * 1e-6;
            map.insert(MapLandmark {
                id,
                position_m,
                cov_m2,
            })
            .expect("distinct ids");
        }
        let sighting = |id: u32, x: f64, y: f64, off_rad: f64| {
            let (dx, dy) = (x - truth[0], y - truth[1]);
            let bearing_rad = wrap_angle(dy.atan2(dx) - truth[2] + off_rad);
            let z = RangeBearing {
                range_m: dx.hypot(dy),
                bearing_rad,
            };
            Observation { landmark_id: id, z }
        };
        let mut inputs = vec![Input::Control {
            stamp_ns: 0,
            control: Vector2::zeros(),
        }];
        for k in 0..5u64 {
            let mut observations: Vec<Observation> = landmarks
                .iter()
                .map(|&(id, x, y)| sighting(id, x, y, 0.0))
                .collect();
            if k < 3 {
                // MRCLAM's bursts of gross outliers: the bearing off by about π.
                observations.push(sighting(8, 0.0, 4.0, std::f64::consts::PI));
            }
            inputs.push(Input::Scan {
                stamp_ns: (k + 1) * 100_000_000,
                observations,
            });
        }
        let fix = locate(&inputs, &map, 4, 60.0).expect("found");
        assert!((fix.pose - truth).norm() < 1e-4, "{:?}", fix.pose);
        assert_eq!((fix.sightings, fix.window_sightings), (20, 23));
    }
}
