//! The odometry's scales, estimated online: each control component is multiplied by a factor
//! `s` (`s = 1`: the calibration is right), and `s` is estimated from what the sightings say
//! the robot really did.
//!
//! The estimate is the augmented EKF over `[x, s]` (`x` the filter's state: pose and map),
//! kept beside the filter instead of in its state: the filter carries `x` as before, this
//! carries `s`, its covariance `P_s` and the cross-covariance `C = cov(x, s)` (the pose's
//! three rows and two per landmark). With the control `diag(s)·u` and `G = ∂pose'/∂s =
//! V·diag(u)`, a prediction is the augmented one,
//!
//! ```text
//! P_rr' = F P_rr Fᵀ + Q + G P_s Gᵀ + F C_r Gᵀ + G C_rᵀ Fᵀ,   P_lr' = P_lr Fᵀ + C_l Gᵀ
//! C_r' = F C_r + G P_s,   C_l' = C_l,   P_s' = P_s + Q_s dt     (Q_s: the scales' drift)
//! ```
//!
//! and a scan, which informs `s` only through `x`, conditions it on the state's correction
//! `δ = x⁺ − x⁻`: with `A = P⁻⁻¹ C` (a Cholesky solve over the state),
//!
//! ```text
//! s⁺ = s + Aᵀ δ,    P_s⁺ = P_s − Aᵀ (P⁻ − P⁺) A,    C⁺ = P⁺ A
//! ```
//!
//! (a landmark started in the scan gets its row of `C⁺ = P⁺ A` too: it depends on `s` only
//! through the state it was placed from). That is exact for the linearised filter, and costs
//! a factorisation of P per scan: it runs while the state is at most [`MAX_STATE_DIM`] and P
//! is dense (MRCLAM's maps, not Victoria Park's), else the scales are held where they are.

use crate::filter::{Ekf, Mode};
use crate::state::{EkfState, POSE_DIM};
use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Matrix3x2, Vector2};

/// Whether and how freely the odometry's scales are estimated.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometryScaleConfig {
    pub enabled: bool,
    /// σ of each component's factor before any sighting, on top of a calibration already
    /// fitted. Wider lets the first minutes' sparse sightings pull the heading around (on a
    /// fast-turning robot, `σ·|ω|·t` of heading per gap); the drift still carries the factor
    /// as far as the data says.
    pub prior_sigma: [f64; 2],
    /// How fast each scale may drift (tyre wear, load, floor), σ per √s.
    pub drift_sigma_per_sqrt_s: [f64; 2],
}

impl Default for OdometryScaleConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            prior_sigma: [0.03, 0.03],
            drift_sigma_per_sqrt_s: [0.001, 0.001],
        }
    }
}

/// Scales further from 1 than this factor are not a calibration error but a fault (a wheel
/// slipping, a stuck encoder): the estimate stays inside `[1/LIMIT, LIMIT]`.
const SCALE_LIMIT: f64 = 2.0;

/// The gate on one scan's step of the scales.
const STEP_GATE_PROBABILITY: f64 = 0.999;

/// Largest state the scales are conditioned over (a Cholesky factorisation per scan).
pub const MAX_STATE_DIM: usize = 203;

/// The state before a scan: what the scales are conditioned against.
#[derive(Debug, Clone)]
pub struct ScanPrior {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    ids: Vec<u32>,
}

impl ScanPrior {
    pub fn of(state: &EkfState) -> Self {
        Self {
            mean: state.mean().clone(),
            cov: state.cov().to_dense(),
            ids: state.landmark_ids().to_vec(),
        }
    }
}

/// The scales' estimate: mean, covariance and cross-covariance with the filter's state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OdometryScale {
    pub config: OdometryScaleConfig,
    /// The factors on the two control components.
    scale: [f64; 2],
    /// `P_s`, row-major.
    cov: [f64; 4],
    /// `C`'s pose rows, row-major 3 × 2.
    cross: [f64; 6],
    /// `C`'s landmark rows, row-major 2 × 2, by landmark id (slot order).
    landmark_cross: Vec<(u32, [f64; 4])>,
    /// The filter's mode at the last step: a switch rebuilds the state, and `C` with it.
    mode: Option<Mode>,
}

impl Default for OdometryScale {
    fn default() -> Self {
        Self::new(OdometryScaleConfig::default())
    }
}

impl OdometryScale {
    /// The scales at 1, with the configured prior and no correlation with the state.
    pub fn new(config: OdometryScaleConfig) -> Self {
        let [a, b] = config.prior_sigma;
        Self {
            config,
            scale: [1.0, 1.0],
            cov: [a * a, 0.0, 0.0, b * b],
            cross: [0.0; 6],
            landmark_cross: Vec::new(),
            mode: None,
        }
    }

    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// Whether the scales follow the sightings now (else they are held).
    pub fn active_for(&self, ekf: &Ekf) -> bool {
        self.enabled() && !ekf.compressed() && ekf.state().dim() <= MAX_STATE_DIM
    }

    /// The factors on the two control components.
    pub fn scale(&self) -> Vector2<f64> {
        Vector2::from(self.scale)
    }

    /// σ of each factor.
    pub fn sigma(&self) -> Vector2<f64> {
        Vector2::new(self.cov[0].sqrt(), self.cov[3].sqrt())
    }

    /// `P_s`, the factors' covariance.
    pub fn covariance(&self) -> Matrix2<f64> {
        Matrix2::from_row_slice(&self.cov)
    }

    fn cross(&self) -> Matrix3x2<f64> {
        Matrix3x2::from_row_slice(&self.cross)
    }

    fn store_cov(&mut self, cov: Matrix2<f64>) {
        let sym = 0.5 * (cov + cov.transpose());
        self.cov = [sym[(0, 0)], sym[(0, 1)], sym[(1, 0)], sym[(1, 1)]];
    }

    fn store_cross(&mut self, cross: &Matrix3x2<f64>) {
        for r in 0..3 {
            for c in 0..2 {
                self.cross[2 * r + c] = cross[(r, c)];
            }
        }
    }

    /// The control the filter predicts with: `diag(s)·raw`.
    pub fn apply(&self, raw: &Vector2<f64>) -> Vector2<f64> {
        if self.enabled() {
            raw.component_mul(&self.scale())
        } else {
            *raw
        }
    }

    /// Forgets the pose's correlation with the scales: the pose was placed anew (a
    /// re-localization), and what the old one owed to them no longer holds.
    pub fn forget_pose_correlation(&mut self) {
        self.cross = [0.0; 6];
    }

    /// Forgets every correlation with the state (a mode switch rebuilt it, or the scales are
    /// held and the state goes on without them).
    pub fn forget_correlation(&mut self) {
        self.cross = [0.0; 6];
        self.landmark_cross.clear();
    }

    /// Before a prediction: a mode switch since the last one rebuilt the state.
    pub fn follow_mode(&mut self, mode: Mode) {
        if self.mode != Some(mode) {
            self.forget_correlation();
            self.mode = Some(mode);
        }
    }

    /// One prediction over `dt_s` with the raw control `raw`, `f` the pose Jacobian the filter
    /// propagates P with and `v` the control Jacobian at the scaled control: moves `C` and
    /// `P_s` on and returns the pose noise the scales add, and `G` (for
    /// [`Self::landmark_cross_terms`]).
    pub fn predict(
        &mut self,
        f: &Matrix3<f64>,
        v: &Matrix3x2<f64>,
        raw: &Vector2<f64>,
        dt_s: f64,
    ) -> (Matrix3<f64>, Matrix3x2<f64>) {
        let g = v * Matrix2::from_diagonal(raw);
        let (p_s, c) = (self.covariance(), self.cross());
        let f_c_gt = f * c * g.transpose();
        let extra = g * p_s * g.transpose() + f_c_gt + f_c_gt.transpose();
        let [d0, d1] = self.config.drift_sigma_per_sqrt_s;
        let drift = Matrix2::from_diagonal(&Vector2::new(d0 * d0, d1 * d1)) * dt_s;
        self.store_cov(p_s + drift);
        self.store_cross(&(f * c + g * p_s));
        (extra, g)
    }

    /// What a prediction with `g` adds to each landmark's cross-covariance with the pose:
    /// `C_l Gᵀ` (2 × 3), by landmark id.
    pub fn landmark_cross_terms(&self, g: &Matrix3x2<f64>) -> Vec<(u32, Matrix2x3<f64>)> {
        self.landmark_cross
            .iter()
            .map(|(id, c)| (*id, Matrix2::from_row_slice(c) * g.transpose()))
            .collect()
    }

    /// Conditions the scales on a scan: `prior` the state before its updates, `posterior` the
    /// filter's state after them. `trusted`: the health test accepts the scan (a correction
    /// from a lost pose or an outlier burst says nothing of the odometry); otherwise `s` is
    /// held and only `C` follows the state.
    pub fn condition(&mut self, prior: &ScanPrior, posterior: &EkfState, trusted: bool) {
        // The old state's elements still in the posterior (a landmark removed in the scan is
        // marginalised out of both).
        let mut kept: Vec<usize> = vec![0, 1, 2];
        let mut kept_post: Vec<usize> = vec![0, 1, 2];
        for (slot, id) in prior.ids.iter().enumerate() {
            if let Some(i) = posterior.landmark_index(*id) {
                kept.extend([POSE_DIM + 2 * slot, POSE_DIM + 2 * slot + 1]);
                kept_post.extend([i, i + 1]);
            }
        }
        let n = kept.len();
        let mut c = DMatrix::zeros(n, 2);
        let rows: std::collections::HashMap<u32, [f64; 4]> =
            self.landmark_cross.iter().copied().collect();
        let pose_cross = self.cross();
        for (k, &i) in kept.iter().enumerate() {
            let value = |col: usize| {
                if i < POSE_DIM {
                    pose_cross[(i, col)]
                } else {
                    let id = prior.ids[(i - POSE_DIM) / 2];
                    let r = (i - POSE_DIM) % 2;
                    rows.get(&id).map_or(0.0, |m| m[2 * r + col])
                }
            };
            c[(k, 0)] = value(0);
            c[(k, 1)] = value(1);
        }
        let p0 = prior.cov.select_rows(&kept).select_columns(&kept);
        let Some(chol) = p0.clone().cholesky() else {
            self.forget_correlation();
            return;
        };
        let a = chol.solve(&c);
        let post_cov = posterior.cov();
        let dim = posterior.dim();
        // C⁺ = P⁺[:, kept] A, over every element of the posterior (new landmarks included).
        let mut c_next = DMatrix::zeros(dim, 2);
        for row in 0..dim {
            for (k, &j) in kept_post.iter().enumerate() {
                let p = post_cov.get(row, j);
                c_next[(row, 0)] += p * a[(k, 0)];
                c_next[(row, 1)] += p * a[(k, 1)];
            }
        }
        if trusted {
            let mut delta = DVector::zeros(n);
            for (k, (&i, &j)) in kept.iter().zip(&kept_post).enumerate() {
                delta[k] = posterior.mean()[j] - prior.mean[i];
            }
            delta[2] = crate::angle::wrap_angle(delta[2]);
            let mut p1 = DMatrix::zeros(n, n);
            for (r, &i) in kept_post.iter().enumerate() {
                for (q, &j) in kept_post.iter().enumerate() {
                    p1[(r, q)] = post_cov.get(i, j);
                }
            }
            let step: Vector2<f64> = (a.transpose() * delta).fixed_rows::<2>(0).into_owned();
            // The step's own covariance is what it takes off P_s: a step far outside it is
            // the state's correction saying something the odometry cannot have done (a
            // kidnap, a burst of bad sightings the health test has not caught yet).
            let shrink: Matrix2<f64> = (a.transpose() * (p0 - p1) * &a)
                .fixed_view::<2, 2>(0, 0)
                .into_owned();
            let p_s = self.covariance() - shrink;
            let moved = self.scale() + step;
            if p_s[(0, 0)] > 0.0
                && p_s[(1, 1)] > 0.0
                && moved.iter().all(|s| s.is_finite())
                && plausible_step(&step, &shrink)
            {
                self.scale = [
                    moved[0].clamp(1.0 / SCALE_LIMIT, SCALE_LIMIT),
                    moved[1].clamp(1.0 / SCALE_LIMIT, SCALE_LIMIT),
                ];
                self.store_cov(p_s);
            }
        }
        self.store_cross(&c_next.fixed_view::<3, 2>(0, 0).into_owned());
        self.landmark_cross = posterior
            .landmark_ids()
            .iter()
            .enumerate()
            .map(|(slot, &id)| {
                let i = POSE_DIM + 2 * slot;
                (
                    id,
                    [
                        c_next[(i, 0)],
                        c_next[(i, 1)],
                        c_next[(i + 1, 0)],
                        c_next[(i + 1, 1)],
                    ],
                )
            })
            .collect();
    }
}

/// Whether a step of the scales is within the gate of its own covariance (χ², 2 degrees of
/// freedom, 0.999). Held instead, `s` and `P_s` stay; `C⁺ = P⁺ A` is then still exact
/// (`(I − KH) C`).
fn plausible_step(step: &Vector2<f64>, cov: &Matrix2<f64>) -> bool {
    // A scan that informs one direction only (driving straight: not the turn rate) leaves
    // `cov` singular, and the step lies in its range: the pseudo-inverse measures it there.
    let tolerance = 1e-9 * cov.trace().abs().max(f64::MIN_POSITIVE);
    let Ok(info) = cov.pseudo_inverse(tolerance) else {
        return false;
    };
    let nis = (step.transpose() * info * step)[(0, 0)];
    nis.is_finite() && nis <= crate::chi2::quantile(STEP_GATE_PROBABILITY, 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_judged_against_its_own_covariance() {
        let cov = Matrix2::new(1e-4, 0.0, 0.0, 4e-4);
        assert!(plausible_step(&Vector2::new(0.02, -0.03), &cov));
        assert!(!plausible_step(&Vector2::new(0.1, 0.0), &cov), "10 σ");
        // Driving straight informs the speed's factor only: the step lies along it.
        let straight = Matrix2::new(1e-4, 0.0, 0.0, 0.0);
        assert!(plausible_step(&Vector2::new(0.02, 0.0), &straight));
        assert!(!plausible_step(&Vector2::new(0.5, 0.0), &straight));
        assert!(!plausible_step(&Vector2::new(f64::NAN, 0.0), &cov));
    }
}
