//! The textbook dense EKF SLAM (full F, H and Joseph-form update) as a reference: the sparse
//! filter must agree with it to 1e-9 (relative) after 1,000 steps with 50 landmarks.

use super::common::{circle_inputs, config, new_ekf, noise, ring_landmarks};
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::chi2;
use kalmap_ekf::motion::{MotionModel, VelocityModel};
use kalmap_ekf::{Estimator, Input};
use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use std::collections::HashMap;

struct DenseEkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    index: HashMap<u32, usize>,
    last_ns: Option<u64>,
    control: Vector2<f64>,
    model: VelocityModel,
    gate: f64,
}

impl DenseEkf {
    fn new() -> Self {
        Self {
            x: DVector::zeros(3),
            p: DMatrix::from_diagonal_element(3, 3, 1e-4),
            index: HashMap::new(),
            last_ns: None,
            control: Vector2::zeros(),
            model: VelocityModel::new(noise()),
            gate: chi2::quantile(0.999, 2.0),
        }
    }
}

impl TextbookFilter for DenseEkf {
    fn predict(&mut self, dt: f64) {
        let prediction = TextbookPrediction::new(&self.model, &self.x, &self.control, dt);
        prediction.apply(&mut self.x, &mut self.p);
    }

    fn update(&mut self, id: u32, z: Vector2<f64>) {
        textbook_update(&mut self.x, &mut self.p, &mut self.index, self.gate, id, z);
    }

    fn clock(&mut self) -> (&mut Option<u64>, &mut Vector2<f64>) {
        (&mut self.last_ns, &mut self.control)
    }
}

/// A textbook reference filter: it predicts to each input's stamp, then takes a control or
/// the scan's sightings one by one, as the estimator does.
pub(super) trait TextbookFilter {
    fn predict(&mut self, dt: f64);
    fn update(&mut self, id: u32, z: Vector2<f64>);
    /// The last input's stamp and the control in force.
    fn clock(&mut self) -> (&mut Option<u64>, &mut Vector2<f64>);

    fn process(&mut self, input: &Input) {
        let stamp = input.stamp_ns();
        if let Some(last) = *self.clock().0 {
            let dt = (stamp - last) as f64 * 1e-9;
            if dt > 0.0 {
                self.predict(dt);
            }
        }
        *self.clock().0 = Some(stamp);
        match input {
            Input::Control { control, .. } => *self.clock().1 = *control,
            Input::Scan { observations, .. } => {
                for o in observations {
                    self.update(o.landmark_id, o.z.as_vector());
                }
            }
        }
    }
}

/// The textbook EKF SLAM prediction over a dense state whose first three elements are the
/// pose: `P ← F P Fᵀ + G M Gᵀ + Q`, F and G the motion model's Jacobians in the pose rows.
pub(super) struct TextbookPrediction {
    pub pose: Vector3<f64>,
    pub f: DMatrix<f64>,
    pub g: DMatrix<f64>,
    pub m: DMatrix<f64>,
    pub q: DMatrix<f64>,
}

impl TextbookPrediction {
    pub fn new(model: &VelocityModel, x: &DVector<f64>, control: &Vector2<f64>, dt: f64) -> Self {
        let n = x.len();
        let pose = Vector3::new(x[0], x[1], x[2]);
        let step = model.step(&pose, control, dt);
        let mut f = DMatrix::identity(n, n);
        let mut g = DMatrix::zeros(n, 2);
        let mut q = DMatrix::zeros(n, n);
        let qa = model.additive_noise(dt);
        for i in 0..3 {
            for j in 0..3 {
                f[(i, j)] = step.jac_pose[(i, j)];
                q[(i, j)] = qa[(i, j)];
            }
            for j in 0..2 {
                g[(i, j)] = step.jac_control[(i, j)];
            }
        }
        let m = model.control_covariance(control, dt);
        Self {
            pose: step.pose,
            f,
            g,
            m: DMatrix::from_fn(2, 2, |i, j| m[(i, j)]),
            q,
        }
    }

    pub fn apply(&self, x: &mut DVector<f64>, p: &mut DMatrix<f64>) {
        *p = &self.f * &*p * self.f.transpose() + &self.g * &self.m * self.g.transpose() + &self.q;
        for i in 0..3 {
            x[i] = self.pose[i];
        }
    }
}

/// The textbook EKF SLAM update of one range-bearing sighting over a dense state whose first
/// three elements are the pose: a landmark in `index` is updated (full H, Joseph form) unless
/// its NIS is beyond `gate`; an unknown id is appended (full G_x, G_z).
pub(super) fn textbook_update(
    x: &mut DVector<f64>,
    p: &mut DMatrix<f64>,
    index: &mut HashMap<u32, usize>,
    gate: f64,
    id: u32,
    z: Vector2<f64>,
) {
    let sensor = config().sensor;
    let r = config().measurement_cov_at(1.0);
    let r = DMatrix::from_fn(2, 2, |i, j| r[(i, j)]);
    let n = x.len();
    let pose = Vector3::new(x[0], x[1], x[2]);
    match index.get(&id) {
        Some(&k) => {
            let l = Vector2::new(x[k], x[k + 1]);
            let pred = sensor.predict(&pose, &l).expect("valid geometry");
            let mut h = DMatrix::zeros(2, n);
            for i in 0..2 {
                for j in 0..3 {
                    h[(i, j)] = pred.jac_pose[(i, j)];
                }
                for j in 0..2 {
                    h[(i, k + j)] = pred.jac_landmark[(i, j)];
                }
            }
            let nu = DVector::from_vec(vec![z[0] - pred.z[0], wrap_angle(z[1] - pred.z[1])]);
            let s = &h * &*p * h.transpose() + &r;
            let s_inv = s.clone().try_inverse().expect("S invertible");
            if (nu.transpose() * &s_inv * &nu)[(0, 0)] > gate {
                return;
            }
            let k_gain = &*p * h.transpose() * s_inv;
            *x += &k_gain * nu;
            x[2] = wrap_angle(x[2]);
            let i_kh = DMatrix::identity(n, n) - &k_gain * &h;
            *p = &i_kh * &*p * i_kh.transpose() + &k_gain * r * k_gain.transpose();
        }
        None => {
            let init = sensor.initialise(
                &pose,
                &kalmap_ekf::observation::RangeBearing {
                    range_m: z[0],
                    bearing_rad: z[1],
                },
            );
            let mut gx = DMatrix::zeros(n + 2, n);
            for i in 0..n {
                gx[(i, i)] = 1.0;
            }
            let mut gz = DMatrix::zeros(n + 2, 2);
            for i in 0..2 {
                for j in 0..3 {
                    gx[(n + i, j)] = init.jac_pose[(i, j)];
                }
                for j in 0..2 {
                    gz[(n + i, j)] = init.jac_measurement[(i, j)];
                }
            }
            *p = &gx * &*p * gx.transpose() + &gz * r * gz.transpose();
            *x = x.clone().insert_rows(n, 2, 0.0);
            x[n] = init.position[0];
            x[n + 1] = init.position[1];
            index.insert(id, n);
        }
    }
}

#[test]
fn sparse_filter_equals_dense_reference() {
    let landmarks = ring_landmarks(50);
    let inputs = circle_inputs(1000, &landmarks, 6, 7);
    let mut sparse = Estimator::new(new_ekf());
    let mut dense = DenseEkf::new();
    for input in &inputs {
        sparse.process(input).expect("inputs are in order");
        dense.process(input);
    }
    let state = sparse.ekf().state();
    assert_eq!(state.landmark_count(), 50, "every landmark seen");
    assert!(sparse.ekf().counters().observations_used > 500);
    // Dense slots follow the same first-seen order, so the layouts coincide.
    let x_err = (state.mean() - &dense.x).norm() / dense.x.norm();
    let p_err = (state.cov().to_dense() - &dense.p).norm() / dense.p.norm();
    assert!(x_err < 1e-9, "mean differs: {x_err:e}");
    assert!(p_err < 1e-9, "covariance differs: {p_err:e}");
}
