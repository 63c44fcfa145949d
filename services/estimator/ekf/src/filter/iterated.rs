//! The iterated EKF update (IEKF): Gauss–Newton on one observation. The measurement function is
//! relinearised about the updated estimate until the step settles, then the ordinary update is
//! applied once with the last Jacobian and the matching innovation
//! `ν = z − h(xᵢ) − H(xᵢ)(x₀ − xᵢ)`, so the mean is the maximum a posteriori of the prior and
//! this one observation, and P gets the usual single downdate.
//!
//! h depends only on the robot pose and the observed landmark, so the iterations work on that
//! 5×5 block (localization: the pose, with the map landmark's error in R) and cost O(1); the
//! final step is the usual O(N) gain and O(N²) downdate. One iteration is the plain EKF.
//!
//! It matters where the prior is far from the truth compared to the curvature of h: a landmark
//! re-observed after a long excursion with a heading error of tens of degrees.

use super::Ekf;
use super::update::{cauchy_r_scale, innovation};
use crate::angle::wrap_angle;
use nalgebra::{Matrix2, Matrix2x3, SMatrix, SVector, Vector2, Vector3};

type Vector5 = SVector<f64, 5>;
type Matrix5 = SMatrix<f64, 5, 5>;
type Matrix2x5 = SMatrix<f64, 2, 5>;

/// Iterations stop early once the step is below this (metres / radians).
const STEP_TOLERANCE: f64 = 1e-10;

/// The linearisation to fuse.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Linearisation {
    pub jac_pose: Matrix2x3<f64>,
    pub jac_landmark: Matrix2<f64>,
    /// The innovation to apply at the current mean.
    pub nu: Vector2<f64>,
    /// The measurement covariance (with a fixed map landmark's error mapped in, and scaled by
    /// the Cauchy loss's weight).
    pub r: Matrix2<f64>,
    /// NIS of the first (prior) linearisation, which the gate tests.
    pub prior_nis: f64,
}

/// Where the observed landmark is.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Target {
    /// In the state at this index.
    State(usize),
    /// A fixed map landmark with its covariance (localization).
    Fixed(Vector2<f64>, Matrix2<f64>),
}

impl Ekf {
    /// Iterates the linearisation of `z` of `target`; `None` when h is undefined on the way
    /// (zero range) or S is singular.
    pub(crate) fn iterate_observation(
        &self,
        z: &Vector2<f64>,
        target: Target,
        r: &Matrix2<f64>,
        iterations: u32,
    ) -> Option<Linearisation> {
        let mut x0 = Vector5::zeros();
        x0.fixed_rows_mut::<3>(0).copy_from(&self.state.pose());
        // The robot's and the landmark's rows of P now, through a compressed interval or
        // held-back downdates (neither needs settling for this).
        // A fixed map landmark has no rows (its error is in R).
        let (rows, in_state) = match target {
            Target::State(k) => {
                x0.fixed_rows_mut::<2>(3)
                    .copy_from(&self.state.mean.fixed_rows::<2>(k));
                ([0, 1, 2, k, k + 1], 5)
            }
            Target::Fixed(position, _) => {
                x0.fixed_rows_mut::<2>(3).copy_from(&position);
                ([0, 1, 2, 0, 0], 3)
            }
        };
        let p0 = Matrix5::from_fn(|r, c| {
            if r < in_state && c < in_state {
                self.cov_entry(rows[r], rows[c])
            } else {
                0.0
            }
        });
        let mut xi = x0;
        let mut prior_nis = f64::NAN;
        let mut r_scale = 1.0;
        for iteration in 0..iterations.max(1) {
            let pose = Vector3::new(xi[0], xi[1], xi[2]);
            let landmark = Vector2::new(xi[3], xi[4]);
            let pred = self.config.sensor.predict(&pose, &landmark)?;
            let mut h = Matrix2x5::zeros();
            h.fixed_view_mut::<2, 3>(0, 0).copy_from(&pred.jac_pose);
            let r_eff = match target {
                Target::State(_) => {
                    h.fixed_view_mut::<2, 2>(0, 3).copy_from(&pred.jac_landmark);
                    *r
                }
                Target::Fixed(_, map_cov) => {
                    r + pred.jac_landmark * map_cov * pred.jac_landmark.transpose()
                }
            };
            let mut dx = x0 - xi;
            dx[2] = wrap_angle(dx[2]);
            let nu = innovation(z, &pred.z) - h * dx;
            let mut s = h * p0 * h.transpose() + r_eff * r_scale;
            let mut s_inv = s.try_inverse()?;
            if iteration == 0 {
                prior_nis = nu.dot(&(s_inv * nu));
                // The Cauchy loss weighs the observation at the prior NIS, for every iteration.
                r_scale = cauchy_r_scale(prior_nis, self.config.cauchy_half_weight_nis);
                s += r_eff * (r_scale - 1.0);
                s_inv = s.try_inverse()?;
            }
            let linearisation = Linearisation {
                jac_pose: pred.jac_pose,
                jac_landmark: pred.jac_landmark,
                nu,
                r: r_eff * r_scale,
                prior_nis,
            };
            if iteration + 1 >= iterations {
                return Some(linearisation);
            }
            let mut next = x0 + p0 * h.transpose() * (s_inv * nu);
            next[2] = wrap_angle(next[2]);
            let mut step = next - xi;
            step[2] = wrap_angle(step[2]);
            if step.amax() < STEP_TOLERANCE {
                return Some(linearisation);
            }
            xi = next;
        }
        None
    }
}
