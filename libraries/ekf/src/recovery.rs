//! Recovery: a filter whose health says `lost` re-localizes against the map it has (slam and
//! prior-slam: its own landmarks; localization: the given map) by the global fix's search
//! ([`crate::global_fix`]) over the last window of inputs, and re-enters tracking at the pose
//! found, with a covariance that covers the fix and no correlation with the map.
//!
//! While lost and searching the filter fuses nothing: a sighting that passes the gate of a
//! lost pose would pull a landmark with it. Nothing of the lost stretch is fused after the
//! fact either: the fix only places the robot. A stretch that finds no fix within a window
//! gives up searching and fuses again (with the pose inflation of [`crate::health`]), so a
//! map too sparse to search is no worse off than without recovery.
//! The search needs identified sightings (known association); with nn or jcbb the filter's
//! own landmark ids are not the sensor's, so it never finds a fix there.

use crate::global_fix::{GlobalFix, control_in_force, locate_latest};
use crate::map::LandmarkMap;
use crate::motion::MotionModel;
use crate::pipeline::Input;
use nalgebra::{Matrix3, Vector2, Vector3};

/// When and how a lost filter re-localizes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecoveryConfig {
    pub enabled: bool,
    /// Distinct landmarks the fix's window must cover (3 is ambiguous where landmark layouts
    /// repeat, as MRCLAM's clusters do).
    pub min_landmarks: usize,
    /// Longest window of dead reckoning the search fits, s (the search fits the newest
    /// stretch of it that covers `min_landmarks`).
    pub max_window_s: f64,
    /// Sim time between two searches while lost, s (a search costs milliseconds).
    pub retry_s: f64,
    /// Fraction of the window's sightings the fix must explain (the rest are trimmed as
    /// outliers): a fix that leaves many unexplained is a wrong one.
    pub min_explained: f64,
    /// σ of the pose after a recovery (x_m, y_m, θ_rad): what the fix's spread over a window
    /// of dead reckoning leaves.
    pub pose_sigma: [f64; 3],
    /// The search also runs (without holding fusion) when at least this fraction of the last
    /// [`RECENT_SIGHTINGS`] sightings was gated out, before the health test has gathered
    /// enough to say `lost` (0: only on `lost`).
    #[serde(default = "default_rejected_fraction")]
    pub rejected_fraction: f64,
    /// While lost and searching, fuse nothing (for at most a window).
    #[serde(default = "default_hold_fusion")]
    pub hold_fusion: bool,
}

fn default_hold_fusion() -> bool {
    true
}

/// Sightings the rejected fraction is taken over.
pub const RECENT_SIGHTINGS: usize = 10;

fn default_rejected_fraction() -> f64 {
    0.8
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_landmarks: 4,
            max_window_s: 30.0,
            retry_s: 1.0,
            min_explained: 0.8,
            pose_sigma: [0.3, 0.3, 0.1],
            rejected_fraction: default_rejected_fraction(),
            hold_fusion: default_hold_fusion(),
        }
    }
}

impl RecoveryConfig {
    pub fn pose_cov(&self) -> Matrix3<f64> {
        let s = self.pose_sigma;
        Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]))
    }
}

/// The last two windows of inputs, led by the control in force before them: a loss is often
/// declared seconds after it began, and the sightings of those seconds place the robot too.
#[derive(Debug, Clone, Default)]
pub(crate) struct RecentInputs {
    inputs: Vec<Input>,
    last_try_ns: Option<u64>,
    /// When the current lost stretch began (`None`: not lost).
    pub(crate) lost_since_ns: Option<u64>,
    /// Whether each of the last [`RECENT_SIGHTINGS`] sightings was gated out.
    rejected: std::collections::VecDeque<bool>,
    /// The first scan with a gated-out sighting since the last scan that fitted entirely: the
    /// trouble began after the scan before it, so a fix looks no further back.
    trouble_since_ns: Option<u64>,
}

impl RecentInputs {
    /// Notes which sightings of a scan at `stamp_ns` (its `fates`, as fused) were gated out.
    pub(crate) fn observe(&mut self, stamp_ns: u64, fates: &[crate::association::Fate]) {
        use crate::association::Fate;
        let (mut any_rejected, mut any_matched) = (false, false);
        for fate in fates {
            let rejected = match fate {
                Fate::Rejected { .. } => true,
                Fate::Matched { .. } => false,
                _ => continue,
            };
            any_rejected |= rejected;
            any_matched |= !rejected;
            if self.rejected.len() == RECENT_SIGHTINGS {
                self.rejected.pop_front();
            }
            self.rejected.push_back(rejected);
        }
        if any_rejected {
            self.trouble_since_ns.get_or_insert(stamp_ns);
        } else if any_matched {
            self.trouble_since_ns = None;
        }
    }

    /// Whether at least `fraction` of the last sightings (a full window of them) was gated out.
    pub(crate) fn rejections_pile_up(&self, fraction: f64) -> bool {
        let n = self.rejected.len();
        fraction > 0.0
            && n == RECENT_SIGHTINGS
            && self.rejected.iter().filter(|r| **r).count() as f64 >= fraction * n as f64
    }

    /// Forgets the rejections (after a search placed the robot).
    pub(crate) fn clear_rejections(&mut self) {
        self.rejected.clear();
        self.trouble_since_ns = None;
    }

    /// Adds `input` (processed with `control_before` in force), keeping at most two windows.
    pub(crate) fn push(&mut self, input: &Input, control_before: Vector2<f64>, window_s: f64) {
        if self.inputs.is_empty() {
            self.inputs.push(Input::Control {
                stamp_ns: input.stamp_ns(),
                control: control_before,
            });
        }
        self.inputs.push(input.clone());
        let newest = input.stamp_ns();
        if span_s(self.inputs[0].stamp_ns(), newest) > 2.0 * window_s {
            let window = self.last_window(newest, window_s);
            self.inputs = window;
        }
    }

    /// The inputs of the last `window_s` before `now_ns`, led by the control in force then.
    fn last_window(&self, now_ns: u64, window_s: f64) -> Vec<Input> {
        let from = self
            .inputs
            .iter()
            .position(|i| span_s(i.stamp_ns(), now_ns) <= window_s)
            .unwrap_or(self.inputs.len());
        let mut window = Vec::with_capacity(self.inputs.len() - from + 1);
        if let Some(first) = self.inputs.get(from) {
            window.push(Input::Control {
                stamp_ns: first.stamp_ns(),
                control: control_in_force(&self.inputs[..from]),
            });
        }
        window.extend_from_slice(&self.inputs[from..]);
        window
    }

    /// Whether a search is due at `now_ns`.
    pub(crate) fn due(&self, now_ns: u64, retry_s: f64) -> bool {
        self.last_try_ns
            .is_none_or(|t| span_s(t, now_ns) >= retry_s)
    }

    /// Searches the last window for the pose at `now_ns` against `map`.
    pub(crate) fn relocalize(
        &mut self,
        model: &dyn MotionModel,
        map: &LandmarkMap,
        config: &RecoveryConfig,
        now_ns: u64,
    ) -> Option<Vector3<f64>> {
        self.last_try_ns = Some(now_ns);
        // The newest stretch that covers enough landmarks: dead reckoning drifts (most in fast
        // turns), and the pose may have jumped (a kidnap), so the fewer and later the seconds
        // it spans, the truer the fix.
        let window = self.last_window(now_ns, config.max_window_s);
        let fix = locate_latest(
            model,
            &window,
            map,
            config.min_landmarks,
            config.max_window_s,
        )?;
        let explained = fix.sightings as f64 >= config.min_explained * fix.window_sightings as f64;
        // A fix anchored before the trouble began must explain the sightings since as well as
        // dead reckoning allows: if the robot itself was carried (a kidnap), dead reckoning
        // across the jump is wrong, and such a fix waits for a window after the jump.
        let explains_trouble = self.trouble_since_ns.is_none_or(|since| {
            since <= fix.stamp_ns || explains_since(model, &window, &fix, map, since, config)
        });
        (explained && explains_trouble).then(|| dead_reckon(model, &window, &fix, now_ns))
    }
}

/// Sighting residuals no test calls wrong: the sensor's own scatter, m.
const RESIDUAL_FLOOR_M: f64 = 0.15;

/// Whether the fix, carried forward by dead reckoning, is as good as dead reckoning allows: its
/// scatter within three times the spread dead reckoning's own noise predicts over the window,
/// and at least `min_explained` of the sightings from `since_ns` on within three of their
/// predicted σ of their map landmarks. A window fitted across a jump of the true pose fails
/// both: it compromises between the two sides, or fits the side before the jump only.
fn explains_since(
    model: &dyn MotionModel,
    inputs: &[Input],
    fix: &GlobalFix,
    map: &LandmarkMap,
    since_ns: u64,
    config: &RecoveryConfig,
) -> bool {
    let (mut expected_m2, mut count) = (0.0, 0usize);
    let (mut after, mut near) = (0usize, 0usize);
    walk(model, inputs, fix, |stamp_ns, pose, cov, input| {
        let Input::Scan { observations, .. } = input else {
            return;
        };
        for o in observations {
            let Some(l) = map.get(o.landmark_id) else {
                continue;
            };
            let r = o.z.range_m;
            // Dead reckoning's position and heading error, as seen at the landmark.
            let sigma2 = cov[(0, 0)] + cov[(1, 1)] + r * r * cov[(2, 2)];
            expected_m2 += sigma2;
            count += 1;
            if stamp_ns >= since_ns {
                let a = pose[2] + o.z.bearing_rad;
                let seen = pose.xy() + r * Vector2::new(a.cos(), a.sin());
                after += 1;
                if (seen - l.position_m).norm() <= 3.0 * sigma2.sqrt() + RESIDUAL_FLOOR_M {
                    near += 1;
                }
            }
        }
    });
    let expected_spread_m = (expected_m2 / count.max(1) as f64).sqrt();
    after > 0
        && fix.spread_m <= 3.0 * expected_spread_m + RESIDUAL_FLOOR_M
        && near as f64 >= config.min_explained * after as f64
}

/// Whether `fix` lies inside the 99.99 % region of `cov` about `pose` (χ²(3) < 21.1). `cov`
/// is the fix's own twice (an estimate at least as sure as the fix): a filter that inflated
/// its covariance to re-acquire would otherwise agree with any fix.
pub(crate) fn agrees(pose: &Vector3<f64>, cov: &Matrix3<f64>, fix: &Vector3<f64>) -> bool {
    let mut d = fix - pose;
    d[2] = crate::angle::wrap_angle(d[2]);
    cov.cholesky()
        .is_some_and(|ch| d.dot(&ch.solve(&d)) < crate::chi2::quantile(0.9999, 3.0))
}

fn span_s(from_ns: u64, to_ns: u64) -> f64 {
    to_ns.saturating_sub(from_ns) as f64 * 1e-9
}

/// Calls `visit` with each input from the fix's stamp on, the fix's pose carried forward to
/// it with `model`'s mean motion, and that dead reckoning's covariance (zero at the fix);
/// returns the pose, stamp and control at the last input.
fn walk(
    model: &dyn MotionModel,
    inputs: &[Input],
    fix: &GlobalFix,
    mut visit: impl FnMut(u64, &Vector3<f64>, &Matrix3<f64>, &Input),
) -> (Vector3<f64>, u64, Vector2<f64>) {
    let before = inputs.partition_point(|i| i.stamp_ns() < fix.stamp_ns);
    let mut control = control_in_force(&inputs[..before]);
    let (mut pose, mut last_ns) = (fix.pose, fix.stamp_ns);
    let mut cov = Matrix3::zeros();
    for input in &inputs[before..] {
        let t = input.stamp_ns();
        if t > last_ns {
            let dt_s = (t - last_ns) as f64 * 1e-9;
            let step = model.step(&pose, &control, dt_s);
            cov = step.jac_pose * cov * step.jac_pose.transpose()
                + model.process_noise(&step, &control, dt_s);
            pose = step.pose;
            last_ns = t;
        }
        visit(t, &pose, &cov, input);
        if let Input::Control { control: c, .. } = input {
            control = *c;
        }
    }
    (pose, last_ns, control)
}

/// The fix's pose carried forward with `model`'s mean motion to `now_ns`.
fn dead_reckon(
    model: &dyn MotionModel,
    inputs: &[Input],
    fix: &GlobalFix,
    now_ns: u64,
) -> Vector3<f64> {
    let (mut pose, last_ns, control) = walk(model, inputs, fix, |_, _, _, _| {});
    if now_ns > last_ns {
        pose = model
            .step(&pose, &control, (now_ns - last_ns) as f64 * 1e-9)
            .pose;
    }
    pose[2] = crate::angle::wrap_angle(pose[2]);
    pose
}
