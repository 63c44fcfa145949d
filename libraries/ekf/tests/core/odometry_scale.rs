//! The odometry's scales estimated beside the filter must equal the textbook augmented EKF
//! SLAM over `[pose, s, landmarks]` (dense F, H and Joseph-form update; the scales sit after
//! the pose, so the update is the dense reference's), and must find a calibration error that
//! is there.

use super::common::{circle_inputs, new_ekf, noise, ring_landmarks};
use super::dense_reference::{TextbookFilter, TextbookPrediction, textbook_update};
use kalmap_ekf::chi2;
use kalmap_ekf::motion::VelocityModel;
use kalmap_ekf::{Estimator, Input, OdometryScaleConfig};
use nalgebra::{DMatrix, DVector, Vector2};
use std::collections::HashMap;

/// Where the scales sit in the reference's state.
const S: usize = 3;
/// Where the first landmark sits.
const L: usize = 5;

fn scale_config() -> OdometryScaleConfig {
    OdometryScaleConfig {
        enabled: true,
        prior_sigma: [0.1, 0.15],
        drift_sigma_per_sqrt_s: [0.002, 0.003],
    }
}

struct AugmentedEkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    index: HashMap<u32, usize>,
    last_ns: Option<u64>,
    control: Vector2<f64>,
    model: VelocityModel,
    gate: f64,
    drift: [f64; 2],
}

impl AugmentedEkf {
    fn new(config: OdometryScaleConfig) -> Self {
        let mut x = DVector::zeros(L);
        x[S] = 1.0;
        x[S + 1] = 1.0;
        let mut p = DMatrix::from_diagonal_element(L, L, 1e-4);
        p[(S, S)] = config.prior_sigma[0].powi(2);
        p[(S + 1, S + 1)] = config.prior_sigma[1].powi(2);
        Self {
            x,
            p,
            index: HashMap::new(),
            last_ns: None,
            control: Vector2::zeros(),
            model: VelocityModel::new(noise()),
            gate: chi2::quantile(0.999, 2.0),
            drift: config.drift_sigma_per_sqrt_s,
        }
    }

    /// The filter's part of the state (pose and landmarks, the scales left out).
    fn filter_part(&self) -> (DVector<f64>, DMatrix<f64>) {
        let keep: Vec<usize> = (0..self.x.len()).filter(|i| !(S..L).contains(i)).collect();
        (
            self.x.select_rows(&keep),
            self.p.select_rows(&keep).select_columns(&keep),
        )
    }
}

impl TextbookFilter for AugmentedEkf {
    fn predict(&mut self, dt: f64) {
        let scaled = self
            .control
            .component_mul(&Vector2::new(self.x[S], self.x[S + 1]));
        let mut prediction = TextbookPrediction::new(&self.model, &self.x, &scaled, dt);
        // The scales' columns of F (∂pose'/∂s = V·diag(u)) and their drift.
        let jac_scale =
            prediction.g.fixed_view::<3, 2>(0, 0) * nalgebra::Matrix2::from_diagonal(&self.control);
        for i in 0..3 {
            for j in 0..2 {
                prediction.f[(i, S + j)] = jac_scale[(i, j)];
            }
        }
        prediction.q[(S, S)] = self.drift[0].powi(2) * dt;
        prediction.q[(S + 1, S + 1)] = self.drift[1].powi(2) * dt;
        prediction.apply(&mut self.x, &mut self.p);
    }

    fn update(&mut self, id: u32, z: Vector2<f64>) {
        textbook_update(&mut self.x, &mut self.p, &mut self.index, self.gate, id, z);
    }

    fn clock(&mut self) -> (&mut Option<u64>, &mut Vector2<f64>) {
        (&mut self.last_ns, &mut self.control)
    }
}

/// The circle world's odometry as a wheel calibration `truth` off would report it.
fn miscalibrated(inputs: Vec<Input>, truth: Vector2<f64>) -> Vec<Input> {
    inputs
        .into_iter()
        .map(|input| match input {
            Input::Control { stamp_ns, control } => Input::Control {
                stamp_ns,
                control: control.component_div(&truth),
            },
            scan => scan,
        })
        .collect()
}

#[test]
fn scales_beside_the_filter_equal_the_augmented_reference() {
    let landmarks = ring_landmarks(30);
    let inputs = miscalibrated(
        circle_inputs(600, &landmarks, 5, 11),
        Vector2::new(0.95, 1.08),
    );
    let mut estimator = Estimator::new(new_ekf());
    estimator.set_odometry_scale_config(scale_config());
    let mut reference = AugmentedEkf::new(scale_config());
    for input in &inputs {
        estimator.process(input).expect("inputs are in order");
        reference.process(input);
    }
    let state = estimator.ekf().state();
    assert_eq!(state.landmark_count(), 30, "every landmark seen");
    let (x, p) = reference.filter_part();
    let x_err = (state.mean() - &x).norm() / x.norm();
    let p_err = (state.cov().to_dense() - &p).norm() / p.norm();
    assert!(x_err < 1e-9, "mean differs: {x_err:e}");
    assert!(p_err < 1e-9, "covariance differs: {p_err:e}");
    let scale = estimator.odometry_scale();
    let s_ref = Vector2::new(reference.x[S], reference.x[S + 1]);
    assert!(
        (scale.scale() - s_ref).norm() < 1e-9,
        "scales differ: {} against {s_ref}",
        scale.scale()
    );
    let p_s_ref = reference.p.fixed_view::<2, 2>(S, S).into_owned();
    let p_s_err = (scale.covariance() - p_s_ref).norm() / p_s_ref.norm();
    assert!(p_s_err < 1e-9, "scale covariance differs: {p_s_err:e}");
}

#[test]
fn a_miscalibrated_odometry_is_found_and_corrected() {
    let truth = Vector2::new(0.92, 1.1);
    let landmarks = ring_landmarks(30);
    let inputs = miscalibrated(circle_inputs(1500, &landmarks, 5, 3), truth);
    let mut estimator = Estimator::new(new_ekf());
    estimator.set_odometry_scale_config(scale_config());
    let mut uncorrected = Estimator::new(new_ekf());
    for input in &inputs {
        estimator.process(input).expect("inputs are in order");
        uncorrected.process(input).expect("inputs are in order");
    }
    let scale = estimator.odometry_scale();
    let (s, sigma) = (scale.scale(), scale.sigma());
    for k in 0..2 {
        let z = (s[k] - truth[k]) / sigma[k];
        assert!(
            z.abs() < 3.0,
            "scale {k}: {:.4} ± {:.4} against {}",
            s[k],
            sigma[k],
            truth[k]
        );
        assert!(
            sigma[k] < 0.02,
            "scale {k} still uncertain: σ {:.4}",
            sigma[k]
        );
    }
    // The corrected filter's landmarks sit on the ring; the uncorrected one's map bends with
    // the odometry.
    let spread = |e: &Estimator| {
        let state = e.ekf().state();
        landmarks
            .iter()
            .filter_map(|(id, truth)| state.landmark(*id).map(|(l, _)| (l - truth).norm()))
            .fold(0.0_f64, f64::max)
    };
    assert!(
        spread(&estimator) < spread(&uncorrected),
        "corrected worst landmark error {:.3} m, uncorrected {:.3} m",
        spread(&estimator),
        spread(&uncorrected)
    );
}

#[test]
fn switched_off_the_filter_is_untouched() {
    let landmarks = ring_landmarks(20);
    let inputs = miscalibrated(circle_inputs(300, &landmarks, 5, 5), Vector2::new(0.9, 1.1));
    let mut plain = Estimator::new(new_ekf());
    let mut off = Estimator::new(new_ekf());
    off.set_odometry_scale_config(OdometryScaleConfig {
        enabled: false,
        ..scale_config()
    });
    for input in &inputs {
        plain.process(input).expect("in order");
        off.process(input).expect("in order");
    }
    assert_eq!(plain.ekf().state().mean(), off.ekf().state().mean());
    assert_eq!(off.odometry_scale().scale(), Vector2::new(1.0, 1.0));
}
