//! The compressed EKF against the dense one: the same estimate (to rounding) at every step,
//! across global updates, landmark activations, new landmarks and removals.

use super::common::{Normals, circle_inputs, new_ekf, new_ekf_with, ring_landmarks};
use kalmap_ekf::association::{AssociationConfig, AssociationMethod};
use kalmap_ekf::filter::{Observation, UNKNOWN_ID};
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Estimator, Fate, FilterConfig, Input};

/// Largest |a − b| over the largest |b|, so 1e-9 means agreement to nine digits of the scale.
fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

fn landmark_values(estimator: &Estimator) -> Vec<f64> {
    estimator
        .ekf()
        .landmarks_now()
        .flat_map(|(id, mean, cov)| {
            [
                f64::from(id),
                mean[0],
                mean[1],
                cov[(0, 0)],
                cov[(1, 0)],
                cov[(1, 1)],
            ]
        })
        .collect()
}

fn pair(compressed: bool) -> Estimator {
    let mut ekf = new_ekf();
    ekf.set_compressed(compressed);
    Estimator::new(ekf)
}

/// A compressed filter with small caps: short intervals, many activations.
fn small_caps() -> Estimator {
    let mut e = pair(true);
    e.ekf_mut().set_compressed_caps(13, 24);
    e
}

/// [`pair`] with `config` (compressed: with small caps).
fn pair_with(compressed: bool, config: FilterConfig) -> Estimator {
    let mut ekf = new_ekf_with(config);
    ekf.set_compressed(compressed);
    ekf.set_compressed_caps(13, 24);
    Estimator::new(ekf)
}

/// [`pair`] with a Cauchy loss on the observations.
fn with_cauchy_loss(compressed: bool) -> Estimator {
    let config = FilterConfig {
        cauchy_half_weight_nis: 1.0,
        ..*pair(compressed).ekf().config()
    };
    pair_with(compressed, config)
}

/// The two filters agree on the pose at every step, on every landmark's marginal and on all of
/// P (read through the interval) every 50 steps, and after settling.
fn assert_runs_agree(dense: &mut Estimator, compressed: &mut Estimator, inputs: &[Input]) {
    for (k, input) in inputs.iter().enumerate() {
        let a = dense.process(input).expect("in order");
        let b = compressed.process(input).expect("in order");
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(
                std::mem::discriminant(x),
                std::mem::discriminant(y),
                "step {k}"
            );
        }
        let (d, c) = (dense.ekf().state(), compressed.ekf().state());
        assert!(relative_difference(c.mean().as_slice(), d.mean().as_slice()) < 1e-9);
        let pose = |p: nalgebra::Matrix3<f64>| p.as_slice().to_vec();
        let pose_difference = relative_difference(&pose(c.pose_cov()), &pose(d.pose_cov()));
        assert!(
            pose_difference < 1e-9,
            "step {k}: pose covariance {pose_difference:e}"
        );
        if k % 50 == 0 {
            let marginals =
                relative_difference(&landmark_values(compressed), &landmark_values(dense));
            assert!(marginals < 1e-9, "step {k}: marginals {marginals:e}");
            let now = compressed.ekf().covariance_now().to_dense();
            let p = relative_difference(now.as_slice(), d.cov().to_dense().as_slice());
            assert!(p < 1e-9, "step {k}: P {p:e}");
        }
    }
    compressed.settle();
    let (d, c) = (dense.ekf().state(), compressed.ekf().state());
    let p = relative_difference(c.cov().to_dense().as_slice(), d.cov().to_dense().as_slice());
    assert!(p < 1e-9, "settled P {p:e}");
}

#[test]
fn compressed_slam_equals_the_dense_filter_across_global_updates() {
    let landmarks = ring_landmarks(60);
    let inputs = circle_inputs(2000, &landmarks, 6, 7);
    let (mut dense, mut compressed) = (pair(false), small_caps());
    assert_runs_agree(&mut dense, &mut compressed, &inputs);
    let c = compressed.ekf();
    assert_eq!(
        c.state().landmark_count(),
        dense.ekf().state().landmark_count()
    );
    assert!(c.state().landmark_count() >= 50);
    // Sixty landmarks overflow the basis many times over the laps.
    assert!(
        c.global_updates() >= 10,
        "{} global updates",
        c.global_updates()
    );
    assert_eq!(dense.ekf().global_updates(), 0);
}

#[test]
fn compressed_slam_with_the_cauchy_loss_equals_the_dense_filter() {
    let landmarks = ring_landmarks(40);
    let inputs = circle_inputs(800, &landmarks, 6, 11);
    let (mut dense, mut compressed) = (with_cauchy_loss(false), with_cauchy_loss(true));
    assert_runs_agree(&mut dense, &mut compressed, &inputs);
    assert!(compressed.ekf().global_updates() >= 3);
    // The loss is on: the same run without it ends elsewhere.
    let mut plain = pair(false);
    for input in &inputs {
        plain.process(input).expect("in order");
    }
    let moved = (plain.ekf().state().pose() - dense.ekf().state().pose()).norm();
    assert!(moved > 1e-6, "the loss changed nothing: {moved:e}");
}

#[test]
fn compressed_slam_with_iterated_updates_equals_the_dense_filter() {
    // The iterations read P's rows through the interval; nothing settles it.
    let config = FilterConfig {
        update_iterations: 5,
        ..*pair(false).ekf().config()
    };
    let landmarks = ring_landmarks(40);
    let inputs = circle_inputs(800, &landmarks, 6, 13);
    let (mut dense, mut compressed) = (pair_with(false, config), pair_with(true, config));
    assert_runs_agree(&mut dense, &mut compressed, &inputs);
    // Only the caps end an interval (single updates: 38 here); settling at each iterated
    // update would take one per update.
    let global_updates = compressed.ekf().global_updates();
    let scans = inputs
        .iter()
        .filter(|i| matches!(i, Input::Scan { .. }))
        .count() as u64;
    assert!(
        (3..scans / 2).contains(&global_updates),
        "{global_updates} global updates in {scans} scans"
    );
}

/// Hides the ids and adds a false detection to every other scan.
fn with_clutter(inputs: &[Input], seed: u64) -> Vec<Input> {
    let mut rng = Normals::new(seed);
    let mut scans = 0;
    inputs
        .iter()
        .map(|input| match input {
            Input::Scan {
                stamp_ns,
                observations,
            } => {
                let mut observations: Vec<Observation> = observations
                    .iter()
                    .map(|o| Observation {
                        landmark_id: UNKNOWN_ID,
                        z: o.z,
                    })
                    .collect();
                scans += 1;
                if scans % 2 == 0 {
                    observations.push(Observation {
                        landmark_id: UNKNOWN_ID,
                        z: RangeBearing {
                            range_m: 4.0 + 2.0 * rng.next().abs(),
                            bearing_rad: 0.5 * rng.next(),
                        },
                    });
                }
                Input::Scan {
                    stamp_ns: *stamp_ns,
                    observations,
                }
            }
            control => control.clone(),
        })
        .collect()
}

#[test]
fn compressed_nn_association_makes_the_same_choices_and_removes_tentative_landmarks_in_place() {
    let landmarks = ring_landmarks(40);
    let inputs = with_clutter(&circle_inputs(1500, &landmarks, 5, 11), 3);
    let nn = AssociationConfig::with_method(AssociationMethod::NearestNeighbor);
    let run = |mut compressed: Estimator| {
        let mut dense = pair(false);
        for e in [&mut dense, &mut compressed] {
            e.ekf_mut().set_association(nn);
        }
        assert_runs_agree(&mut dense, &mut compressed, &inputs);
        let (d, c) = (dense.ekf().counters(), compressed.ekf().counters());
        assert_eq!(d.landmarks_removed, c.landmarks_removed);
        assert_eq!(d.observations_used, c.observations_used);
        (*c, compressed.ekf().global_updates())
    };
    // Short intervals: landmarks activated, removed ones among them.
    let (_, global) = run(small_caps());
    assert!(global >= 10, "{global} global updates");
    // The false detections start tentative landmarks that are dropped a few scans later,
    // inside the interval that started them: with the default caps, no global update for them.
    let (c, global) = run(pair(true));
    assert!(c.landmarks_removed >= 50, "{} removed", c.landmarks_removed);
    assert!(
        global < c.landmarks_removed / 10,
        "{global} global updates for {} removals",
        c.landmarks_removed
    );
}

#[test]
fn reading_p_in_an_interval_leaves_the_estimate_unchanged_bit_for_bit() {
    let landmarks = ring_landmarks(30);
    let inputs = circle_inputs(600, &landmarks, 6, 5);
    let (mut quiet, mut read) = (small_caps(), small_caps());
    for (k, input) in inputs.iter().enumerate() {
        let a: Vec<Fate> = quiet.process(input).expect("in order");
        let b = read.process(input).expect("in order");
        assert_eq!(a, b);
        if k % 7 == 0 {
            let _ = read.ekf().covariance_now();
            let _ = read.snapshot();
        }
    }
    assert_eq!(quiet.ekf().state(), read.ekf().state());
}

#[test]
fn a_checkpoint_taken_in_an_interval_resumes_on_the_same_estimate() {
    let landmarks = ring_landmarks(30);
    let inputs = circle_inputs(1200, &landmarks, 6, 9);
    let (first, rest) = inputs.split_at(inputs.len() / 2);
    let mut through = small_caps();
    let mut before = small_caps();
    for input in first {
        through.process(input).expect("in order");
        before.process(input).expect("in order");
    }
    // The checkpoint holds P read through the interval; the resumed filter starts a new one.
    let snapshot = before.snapshot();
    let mut ekf = new_ekf();
    ekf.set_compressed(true);
    ekf.set_compressed_caps(13, 24);
    let mut resumed = Estimator::restore(ekf, &snapshot).expect("restores");
    let mut dense = pair(false);
    for input in first {
        dense.process(input).expect("in order");
    }
    let p = relative_difference(
        resumed.ekf().state().cov().to_dense().as_slice(),
        dense.ekf().state().cov().to_dense().as_slice(),
    );
    assert!(p < 1e-9, "checkpointed P {p:e}");
    for input in rest {
        through.process(input).expect("in order");
        resumed.process(input).expect("in order");
    }
    let (a, b) = (through.ekf().state(), resumed.ekf().state());
    assert!(relative_difference(b.mean().as_slice(), a.mean().as_slice()) < 1e-9);
    assert!(resumed.ekf().compressed() && resumed.ekf().global_updates() > 0);
    let now = |e: &Estimator| e.ekf().covariance_now().to_dense();
    let p = relative_difference(now(&resumed).as_slice(), now(&through).as_slice());
    assert!(p < 1e-9, "P after resuming {p:e}");
}
