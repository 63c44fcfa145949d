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
use super::first_estimates::{NullSpacePoint, project};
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
    /// Iterates the linearisation of `z` of `target`, with every Jacobian projected at
    /// `null_space` if given (OC-EKF); `None` when h is undefined on the way (zero range) or S
    /// is singular.
    pub(crate) fn iterate_observation(
        &self,
        z: &Vector2<f64>,
        target: Target,
        r: &Matrix2<f64>,
        iterations: u32,
        null_space: Option<NullSpacePoint>,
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
            if let Some(at) = &null_space {
                // OC-EKF: each iterate's Jacobian, projected.
                h = project(&h, at);
            }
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
                jac_pose: h.fixed_view::<2, 3>(0, 0).into_owned(),
                jac_landmark: h.fixed_view::<2, 2>(0, 3).into_owned(),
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

#[cfg(test)]
mod tests {
    use super::super::{FilterConfig, Linearisation, Observation};
    use crate::motion::{MotionModel, VelocityModel, VelocityNoise};
    use crate::observation::{RangeBearing, RangeBearingModel};
    use crate::{Ekf, Mode};
    use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

    const LANDMARKS: [(u32, [f64; 2]); 3] = [(1, [4.0, 1.0]), (2, [3.0, -2.0]), (3, [5.0, 3.0])];

    /// N (global translation and rotation) over the whole state at the points FEJ keeps: the
    /// predicted pose and each landmark's first estimate.
    fn null_space(ekf: &Ekf) -> DMatrix<f64> {
        let fe = &ekf.first_estimates;
        let pose = fe.predicted_pose.expect("predicted");
        let mut n = DMatrix::zeros(ekf.state.dim(), 3);
        let mut rows = |row: usize, p: Vector2<f64>| {
            n[(row, 0)] = 1.0;
            n[(row + 1, 1)] = 1.0;
            n[(row, 2)] = -p[1];
            n[(row + 1, 2)] = p[0];
        };
        rows(0, pose.fixed_rows::<2>(0).into_owned());
        for &id in ekf.state.landmark_ids() {
            let index = ekf.state.landmark_index(id).expect("in the state");
            rows(index, fe.landmarks[&id]);
        }
        n[(2, 2)] = 1.0;
        n
    }

    /// The information the filter holds on the unobservable directions, NᵀP⁻¹N.
    fn information(ekf: &Ekf) -> Matrix3<f64> {
        let n = null_space(ekf);
        let p_inv = ekf
            .state
            .cov
            .to_dense()
            .try_inverse()
            .expect("P invertible");
        let info = n.transpose() * p_inv * n;
        Matrix3::from_fn(|r, c| info[(r, c)])
    }

    /// The largest relative change of NᵀP⁻¹N over the updates of a slam run that starts 0.3
    /// rad off in heading (so the iterates move far from the prediction).
    fn largest_information_change(linearisation: Linearisation, iterations: u32) -> f64 {
        let config = FilterConfig {
            range_sigma_m: 0.1,
            range_sigma_per_m: 0.0,
            bearing_sigma_rad: 0.01,
            gate_probability: 1.0 - 1e-12,
            sensor: RangeBearingModel::new([0.0, 0.0]),
            update_iterations: iterations,
            linearisation,
            stamp_sigma_s: 0.0,
            cauchy_half_weight_nis: 0.0,
        };
        let model = VelocityModel::new(VelocityNoise {
            v_const: 1e-3,
            v_per_v2: 1e-2,
            v_per_w2: 1e-3,
            w_const: 1e-3,
            w_per_v2: 1e-3,
            w_per_w2: 1e-2,
            additive: [1e-6, 1e-6, 1e-6],
        });
        let initial_cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.09));
        let mut ekf = Ekf::new(config, Box::new(model), Vector3::zeros(), initial_cov);
        ekf.switch_mode(Mode::Slam, None, None).expect("slam");
        let mut truth = Vector3::new(0.0, 0.0, 0.3);
        let mut largest: f64 = 0.0;
        for step in 0..20 {
            ekf.predict(&Vector2::new(0.5, 0.1), 0.2);
            truth = model.step(&truth, &Vector2::new(0.5, 0.15), 0.2).pose;
            for (id, landmark) in LANDMARKS {
                let z = config
                    .sensor
                    .predict(&truth, &Vector2::from(landmark))
                    .expect("in range")
                    .z;
                let observation = Observation {
                    landmark_id: id,
                    z: RangeBearing {
                        range_m: z[0],
                        bearing_rad: z[1],
                    },
                };
                let known = ekf.state.contains(id);
                let before = (step > 0 && known).then(|| information(&ekf));
                ekf.update(&observation);
                if let Some(before) = before {
                    // Relative, entry by entry: the rotation's information is much smaller
                    // than the translations'.
                    let after = information(&ekf);
                    let change = (0..3)
                        .map(|k| ((after[(k, k)] - before[(k, k)]) / before[(k, k)]).abs())
                        .fold(0.0, f64::max);
                    largest = largest.max(change);
                }
            }
        }
        largest
    }

    /// The OC-EKF's point, kept through the iterations: no update gains information on the
    /// global translation or rotation. FEJ's iterated updates, whose Jacobians are the
    /// iterates', do gain it (that is the inconsistency the projection removes).
    #[test]
    fn iterated_oc_updates_gain_no_information_on_the_unobservable_directions() {
        let oc = largest_information_change(Linearisation::ObservabilityConstrained, 5);
        let oc_single = largest_information_change(Linearisation::ObservabilityConstrained, 1);
        let fej = largest_information_change(Linearisation::FirstEstimates, 5);
        eprintln!("largest relative change: OC {oc:e}, single {oc_single:e}, FEJ {fej:e}");
        assert!(oc < 1e-6, "OC, iterated: {oc}");
        assert!(oc_single < 1e-6, "OC, single updates: {oc_single}");
        assert!(fej > 1e-3, "FEJ, iterated: {fej}");
    }
}
