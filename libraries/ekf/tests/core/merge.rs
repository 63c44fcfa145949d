//! Merging a duplicate landmark: the state conditioned on the two being one, against the
//! textbook constrained update on the dense P, and the merge test's χ².

use crate::common::{circle_inputs, new_ekf, ring_landmarks};
use kalmap_ekf::{Ekf, Estimator, Input};
use nalgebra::{DMatrix, DVector};

/// The duplicate's id: one the filter could have created (two given landmarks are never one).
const COPY: u32 = kalmap_ekf::association::FIRST_CREATED_ID + 103;

/// A filter that mapped a ring of landmarks over two laps, with landmark 3 also mapped as [`COPY`]
/// (the second half of its first lap's sightings relabelled), so the two are correlated copies.
fn filter_with_a_duplicate(compressed: bool) -> Ekf {
    let landmarks = ring_landmarks(8);
    let mut inputs = circle_inputs(1000, &landmarks, 4, 11);
    let sees_3 = |input: &Input| {
        matches!(input, Input::Scan { observations, .. }
            if observations.iter().any(|o| o.landmark_id == 3))
    };
    let first_lap: Vec<usize> = (0..inputs.len() / 2)
        .filter(|&k| sees_3(&inputs[k]))
        .collect();
    assert!(first_lap.len() >= 4, "landmark 3 seen on the first lap");
    for &k in &first_lap[first_lap.len() / 2..] {
        if let Input::Scan { observations, .. } = &mut inputs[k] {
            for o in observations.iter_mut().filter(|o| o.landmark_id == 3) {
                o.landmark_id = COPY;
            }
        }
    }
    let mut ekf = new_ekf();
    ekf.set_compressed(compressed);
    let mut estimator = Estimator::new(ekf);
    for input in &inputs {
        estimator.process(input).expect("in order");
    }
    let ekf = estimator.into_ekf();
    assert!(ekf.state().contains(3) && ekf.state().contains(COPY));
    ekf
}

/// `x − K H x`, `P − K H P` with `H` taking `l_keep − l_gone`, then `gone`'s rows and columns
/// dropped.
fn reference_merge(
    x: &DVector<f64>,
    p: &DMatrix<f64>,
    keep: usize,
    gone: usize,
) -> (DVector<f64>, DMatrix<f64>) {
    let n = x.len();
    let mut h = DMatrix::zeros(2, n);
    for k in 0..2 {
        h[(k, keep + k)] = 1.0;
        h[(k, gone + k)] = -1.0;
    }
    let s = &h * p * h.transpose();
    let k = p * h.transpose() * s.try_inverse().expect("S invertible");
    let x1 = x - &k * (&h * x);
    let p1 = p - &k * &h * p;
    let x1 = x1.remove_rows(gone, 2);
    let p1 = p1.remove_rows(gone, 2).remove_columns(gone, 2);
    (x1, p1)
}

#[test]
fn a_merge_equals_the_constrained_update_on_the_dense_covariance() {
    merge_against_the_reference(false);
}

#[test]
fn a_merge_in_a_compressed_interval_equals_the_constrained_update() {
    merge_against_the_reference(true);
}

fn merge_against_the_reference(compressed: bool) {
    let mut ekf = filter_with_a_duplicate(compressed);
    let (keep, gone) = (
        ekf.state().landmark_index(3).expect("3"),
        ekf.state().landmark_index(COPY).expect("the copy"),
    );
    let x = ekf.state().mean().clone();
    let p = ekf.covariance_now().to_dense();
    let (x_ref, p_ref) = reference_merge(&x, &p, keep, gone);
    let landmarks_before = ekf.state().landmark_count();

    assert!(ekf.merge_landmarks(3, COPY));
    assert!(!ekf.state().contains(COPY) && ekf.state().contains(3));
    assert_eq!(ekf.state().landmark_count(), landmarks_before - 1);
    assert_eq!(ekf.counters().landmarks_merged, 1);
    let x1 = ekf.state().mean().clone();
    let p1 = ekf.covariance_now().to_dense();
    let mut dx = &x1 - &x_ref;
    dx[2] = kalmap_ekf::angle::wrap_angle(dx[2]);
    assert!(dx.amax() < 1e-10, "mean {:e}", dx.amax());
    let dp = (&p1 - &p_ref).amax() / p_ref.amax();
    assert!(dp < 1e-10, "P {dp:e}");
    // The merged landmark is at least as certain as either copy was.
    let before = p[(keep, keep)].min(p[(gone, gone)]);
    assert!(p1[(keep, keep)] <= before + 1e-15);
    // P stays a covariance.
    let eig = nalgebra::SymmetricEigen::new(p1).eigenvalues.min();
    assert!(eig > -1e-12, "min eigenvalue {eig:e}");
    // Merging what is gone, or a landmark with itself, changes nothing.
    assert!(!ekf.merge_landmarks(3, COPY) && !ekf.merge_landmarks(3, 3));
}

#[test]
fn the_merge_test_tells_a_copy_from_a_neighbour() {
    let ekf = filter_with_a_duplicate(false);
    let copy = ekf.merge_test(3, COPY).expect("both mapped");
    assert!(copy.nis < 9.21, "copies: {copy:?}");
    assert!(copy.offset_m.norm() < 0.5, "{copy:?}");
    for other in [2, 4] {
        let neighbour = ekf.merge_test(3, other).expect("both mapped");
        assert!(
            neighbour.nis > 1e3,
            "landmarks 3 and {other}: {neighbour:?}"
        );
    }
    assert_eq!(ekf.merge_test(3, 999), None);
}

#[test]
fn a_sighting_near_two_copies_merges_them_when_merging_is_on() {
    use kalmap_ekf::association::{AssociationConfig, AssociationMethod};
    use kalmap_ekf::filter::Observation;
    let sighting = |ekf: &Ekf| {
        let (position, _) = ekf.landmark_now(3).expect("3");
        let z = crate::common::config()
            .sensor
            .predict(&ekf.state().pose(), &position)
            .expect("in front of the sensor")
            .z;
        Observation {
            landmark_id: 0,
            z: kalmap_ekf::observation::RangeBearing {
                range_m: z[0],
                bearing_rad: z[1],
            },
        }
    };
    let nn = AssociationConfig::with_method(AssociationMethod::NearestNeighbor);
    for (merge_probability, merged) in [(0.0, false), (0.99, true)] {
        let mut ekf = filter_with_a_duplicate(false);
        ekf.set_association(AssociationConfig {
            merge_probability,
            ..nn
        });
        let o = sighting(&ekf);
        ekf.update_scan(&[o]);
        assert_eq!(
            ekf.state().contains(COPY),
            !merged,
            "merging {merge_probability}"
        );
        assert!(ekf.state().contains(3));
        assert_eq!(ekf.counters().landmarks_merged, u64::from(merged));
    }
}
