//! The batch update (a scan folded into one pass) against sequential updates: equal where the
//! maths says so (one linearisation point), different only at second order where sequential
//! updates relinearise.

use super::common::{Normals, circle_inputs, config, new_ekf, new_ekf_with, ring_landmarks};
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Ekf, Estimator, Fate, Input, ScanUpdate, UpdateOutcome};
use nalgebra::{DMatrix, DVector, Vector2};

/// A SLAM filter after 300 steps around the ring (40 landmarks, dense correlations).
fn warm_filter() -> Ekf {
    warm_filter_with(new_ekf())
}

/// [`warm_filter`] from `ekf`.
fn warm_filter_with(ekf: Ekf) -> Ekf {
    let landmarks = ring_landmarks(40);
    let mut estimator = Estimator::new(ekf);
    for input in &circle_inputs(300, &landmarks, 6, 5) {
        estimator.process(input).expect("in order");
    }
    let mut ekf = new_ekf();
    std::mem::swap(&mut ekf, estimator.ekf_mut());
    ekf
}

/// Observations of up to `count` mapped landmarks in view: the prediction at the current mean
/// plus `scale` standard deviations of deterministic noise.
fn scan(ekf: &Ekf, count: usize, scale: f64) -> Vec<Observation> {
    let sensor = ekf.config().sensor;
    let pose = ekf.state().pose();
    let mut rng = Normals::new(17);
    ekf.state()
        .landmarks()
        .filter_map(|(id, l, _)| {
            let p = sensor.predict(&pose, &l)?;
            (p.z[0] < 9.0 && p.z[1].abs() < 1.4).then(|| Observation {
                landmark_id: id,
                z: RangeBearing {
                    range_m: p.z[0] + scale * 0.1 * rng.next(),
                    bearing_rad: p.z[1] + scale * 0.01 * rng.next(),
                },
            })
        })
        .take(count)
        .collect()
}

/// Sequential textbook (Joseph-form) updates with every H and predicted measurement held at
/// the prior mean: the linear model `z = h(x₀) + H (x − x₀)`; observation k's R scaled by
/// `r_scales[k]`.
fn dense_sequential_at_prior(
    ekf: &Ekf,
    observations: &[Observation],
    r_scales: &[f64],
) -> (DVector<f64>, DMatrix<f64>) {
    let state = ekf.state();
    let (x0, mut p) = (state.mean().clone(), state.cov().to_dense());
    let mut x = x0.clone();
    let n = x.len();
    let r = config().measurement_cov_at(1.0);
    let r1 = DMatrix::from_fn(2, 2, |i, j| r[(i, j)]);
    let pose0 = state.pose();
    for (o, scale) in observations.iter().zip(r_scales) {
        let r = &r1 * *scale;
        let k = state.landmark_index(o.landmark_id).expect("mapped");
        let pred = ekf
            .config()
            .sensor
            .predict(&pose0, &Vector2::new(x0[k], x0[k + 1]))
            .expect("valid geometry");
        let mut h = DMatrix::zeros(2, n);
        for i in 0..2 {
            for j in 0..3 {
                h[(i, j)] = pred.jac_pose[(i, j)];
            }
            for j in 0..2 {
                h[(i, k + j)] = pred.jac_landmark[(i, j)];
            }
        }
        let z = o.z.as_vector();
        let nu0 = DVector::from_vec(vec![z[0] - pred.z[0], wrap_angle(z[1] - pred.z[1])]);
        let nu = nu0 - &h * (&x - &x0);
        let s = &h * &p * h.transpose() + &r;
        let gain = &p * h.transpose() * s.try_inverse().expect("S invertible");
        x += &gain * nu;
        let i_kh = DMatrix::identity(n, n) - &gain * &h;
        p = &i_kh * &p * i_kh.transpose() + &gain * &r * gain.transpose();
    }
    x[2] = wrap_angle(x[2]);
    (x, p)
}

#[test]
fn batch_equals_sequential_updates_at_one_linearisation_point() {
    let mut ekf = warm_filter();
    let mut observations = scan(&ekf, 8, 1.0);
    assert!(observations.len() >= 5, "enough landmarks in view");
    // A landmark seen twice in one scan stacks two independent rows.
    let mut again = observations[0];
    again.z.range_m += 0.05;
    observations.push(again);
    let ones = vec![1.0; observations.len()];
    let (x_ref, p_ref) = dense_sequential_at_prior(&ekf, &observations, &ones);
    let outcomes = ekf.update_batch(&observations);
    assert!(
        outcomes
            .iter()
            .all(|o| matches!(o, UpdateOutcome::Used { .. }))
    );
    assert_close(&ekf, &x_ref, &p_ref);
}

fn assert_close(ekf: &Ekf, x_ref: &DVector<f64>, p_ref: &DMatrix<f64>) {
    let state = ekf.state();
    let x_err = (state.mean() - x_ref).norm() / x_ref.norm();
    let p_err = (state.cov().to_dense() - p_ref).norm() / p_ref.norm();
    assert!(x_err < 1e-9, "mean differs: {x_err:e}");
    assert!(p_err < 1e-9, "covariance differs: {p_err:e}");
    assert!(state.min_eigenvalue() > 0.0);
}

#[test]
fn a_batch_under_the_cauchy_loss_weighs_each_row_by_its_own_nis() {
    // Each row's R scaled by 1 + NIS/c, its NIS on its own block of S at the prior.
    let c = 1.0;
    let cauchy = || {
        warm_filter_with(new_ekf_with(kalmap_ekf::FilterConfig {
            cauchy_half_weight_nis: c,
            ..config()
        }))
    };
    let (mut ekf, prior) = (cauchy(), cauchy());
    let observations = scan(&ekf, 8, 2.0);
    assert!(observations.len() >= 5, "enough landmarks in view");
    let scales: Vec<f64> = ekf
        .update_batch(&observations)
        .iter()
        .map(|o| match o {
            UpdateOutcome::Used { nis } => 1.0 + nis / c,
            other => panic!("not fused: {other:?}"),
        })
        .collect();
    assert!(
        scales.iter().any(|&s| s > 2.0),
        "visible weights: {scales:?}"
    );
    let (x_ref, p_ref) = dense_sequential_at_prior(&prior, &observations, &scales);
    assert_close(&ekf, &x_ref, &p_ref);
}

#[test]
fn a_batch_of_one_is_the_sequential_update_bit_for_bit() {
    let (mut a, mut b) = (warm_filter(), warm_filter());
    let o = scan(&a, 1, 1.0)[0];
    let outcome = a.update(&o);
    assert_eq!(b.update_batch(&[o]), vec![outcome]);
    assert_eq!(a.state(), b.state());
    assert_eq!(a.counters(), b.counters());
}

/// Sequential updates relinearise after each observation, the batch does not: the means differ
/// at second order, so halving every innovation quarters the difference.
#[test]
fn batch_and_relinearising_sequential_updates_differ_at_second_order() {
    let difference = |scale: f64| {
        let (mut sequential, mut batch) = (warm_filter(), warm_filter());
        let prior = batch.state().mean().clone();
        let observations = scan(&batch, 8, scale);
        for o in &observations {
            assert!(matches!(sequential.update(o), UpdateOutcome::Used { .. }));
        }
        let outcomes = batch.update_batch(&observations);
        assert!(
            outcomes
                .iter()
                .all(|o| matches!(o, UpdateOutcome::Used { .. }))
        );
        let correction = (batch.state().mean() - &prior).norm();
        let gap = (batch.state().mean() - sequential.state().mean()).norm();
        (correction, gap)
    };
    let (c1, d1) = difference(2.0);
    let (c2, d2) = difference(1.0);
    let (c3, d3) = difference(0.5);
    eprintln!(
        "correction {c1:.3e} {c2:.3e} {c3:.3e}, batch − sequential {d1:.3e} {d2:.3e} {d3:.3e}"
    );
    assert!(
        d2 < c2,
        "the difference is smaller than the correction itself"
    );
    for (big, small) in [(d1, d2), (d2, d3)] {
        let ratio = big / small;
        assert!(
            (3.0..5.0).contains(&ratio),
            "halving the innovations: ratio {ratio:.2}"
        );
    }
}

#[test]
fn batch_updates_keep_the_covariance_symmetric_and_positive_definite() {
    let landmarks = ring_landmarks(30);
    let mut ekf = new_ekf();
    let mut last_ns = None;
    let mut control = Vector2::zeros();
    let mut used = 0;
    for (k, input) in circle_inputs(3_000, &landmarks, 8, 11).iter().enumerate() {
        if let Some(last) = last_ns {
            ekf.predict(&control, (input.stamp_ns() - last) as f64 * 1e-9);
        }
        last_ns = Some(input.stamp_ns());
        match input {
            Input::Control { control: c, .. } => control = *c,
            Input::Scan { observations, .. } => {
                used += ekf
                    .update_batch(observations)
                    .iter()
                    .filter(|o| matches!(o, UpdateOutcome::Used { .. }))
                    .count();
            }
        }
        if k % 500 == 499 {
            assert_eq!(ekf.state().asymmetry(), 0.0);
            let min = ekf.state().min_eigenvalue();
            assert!(min > 0.0, "smallest eigenvalue {min:e} at input {k}");
        }
    }
    assert_eq!(ekf.state().landmark_count(), 30);
    assert!(used > 1_000, "observations used: {used}");
    assert_eq!(ekf.counters().observations_used, used as u64);
}

#[test]
fn update_scan_folds_known_scans_when_asked() {
    let (mut a, mut b) = (warm_filter(), warm_filter());
    let mut observations = scan(&a, 6, 1.0);
    observations.push(Observation {
        landmark_id: kalmap_ekf::UNKNOWN_ID,
        ..observations[0]
    });
    assert_eq!(b.scan_update(), ScanUpdate::Sequential);
    b.set_scan_update(ScanUpdate::Batch);
    let outcomes = a.update_batch(&observations);
    let fates = b.update_scan(&observations);
    assert_eq!(a.state(), b.state());
    assert_eq!(a.counters(), b.counters());
    assert_eq!(a.counters().observations_unknown, 1);
    for (outcome, fate) in outcomes.iter().zip(&fates) {
        match (outcome, fate) {
            (UpdateOutcome::Used { nis }, Fate::Matched { nis: n, .. }) => assert_eq!(nis, n),
            (UpdateOutcome::UnknownLandmark, Fate::Unmatched) => {}
            other => panic!("outcome and fate disagree: {other:?}"),
        }
    }
}
