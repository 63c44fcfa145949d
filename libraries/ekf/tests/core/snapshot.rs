//! Snapshots: a restored estimator continues bit for bit like the one it was taken from, and a
//! snapshot that does not fit the filter is refused whole.

use super::common::{circle_inputs, config, new_ekf, ring_landmarks};
use kalmap_ekf::{AssociationConfig, AssociationMethod, Estimator, SnapshotError};

fn nn_ekf() -> kalmap_ekf::Ekf {
    let mut ekf = new_ekf();
    ekf.set_association(AssociationConfig::with_method(
        AssociationMethod::NearestNeighbor,
    ));
    ekf
}

fn fej_ekf() -> kalmap_ekf::Ekf {
    let mut c = config();
    c.linearisation = kalmap_ekf::Linearisation::FirstEstimates;
    kalmap_ekf::Ekf::new(
        c,
        Box::new(kalmap_ekf::motion::VelocityModel::new(
            super::common::noise(),
        )),
        nalgebra::Vector3::zeros(),
        nalgebra::Matrix3::from_diagonal_element(1e-4),
    )
}

#[test]
fn a_restored_estimator_continues_bit_for_bit() {
    continues_bit_for_bit(nn_ekf, |_| {});
}

/// The odometry scales' estimate and its correlation with the state travel too.
#[test]
fn a_restored_estimator_estimating_odometry_scales_continues_bit_for_bit() {
    continues_bit_for_bit(new_ekf, |e| {
        e.set_odometry_scale_config(kalmap_ekf::OdometryScaleConfig {
            enabled: true,
            ..Default::default()
        })
    });
}

/// The first-estimates linearisation points travel in the snapshot: without them the
/// restored filter would linearise elsewhere.
#[test]
fn a_restored_estimator_with_first_estimate_jacobians_continues_bit_for_bit() {
    continues_bit_for_bit(fej_ekf, |_| {});
}

fn continues_bit_for_bit(make: fn() -> kalmap_ekf::Ekf, configure: fn(&mut Estimator)) {
    let landmarks = ring_landmarks(24);
    let inputs = circle_inputs(3_000, &landmarks, 8, 5);
    let split = inputs.len() / 2;
    let mut reference = Estimator::new(make());
    configure(&mut reference);
    for input in &inputs[..split] {
        reference.process(input).expect("in order");
    }
    let snapshot = reference.snapshot();
    assert!(
        !snapshot.ekf.ids.is_empty() && !snapshot.ekf.last_matched_scan.is_empty(),
        "the snapshot holds a map and association bookkeeping"
    );
    let mut restored = Estimator::restore(make(), &snapshot).expect("restores");
    assert_eq!(
        restored.snapshot(),
        snapshot,
        "restore is the inverse of snapshot"
    );
    for input in &inputs[split..] {
        let a = reference.process(input).expect("in order");
        let b = restored.process(input).expect("in order");
        assert_eq!(a, b, "same fates at {}", input.stamp_ns());
    }
    assert_eq!(
        restored.snapshot(),
        reference.snapshot(),
        "same final state, bit for bit"
    );
    assert_eq!(restored.ekf().state().cov(), reference.ekf().state().cov());
}

#[test]
fn a_snapshot_that_does_not_fit_is_refused() {
    let landmarks = ring_landmarks(12);
    let mut estimator = Estimator::new(new_ekf());
    for input in &circle_inputs(200, &landmarks, 8, 2) {
        estimator.process(input).expect("in order");
    }
    let good = estimator.snapshot();

    let mut other_config = config();
    other_config.range_sigma_m *= 2.0;
    let other = kalmap_ekf::Ekf::new(
        other_config,
        Box::new(kalmap_ekf::motion::VelocityModel::new(
            super::common::noise(),
        )),
        nalgebra::Vector3::zeros(),
        nalgebra::Matrix3::identity(),
    );
    assert!(matches!(
        Estimator::restore(other, &good),
        Err(SnapshotError::ConfigMismatch(_))
    ));

    let mut short = good.clone();
    short.ekf.cov.pop();
    assert!(matches!(
        Estimator::restore(new_ekf(), &short),
        Err(SnapshotError::Inconsistent(_))
    ));
    let mut twice = good.clone();
    let first = twice.ekf.ids[0];
    twice.ekf.ids[1] = first;
    assert!(
        Estimator::restore(new_ekf(), &twice).is_err(),
        "duplicate id"
    );
    let mut nan = good.clone();
    nan.ekf.mean[0] = f64::NAN;
    assert!(
        Estimator::restore(new_ekf(), &nan).is_err(),
        "non-finite mean"
    );
    let mut extra = good;
    extra.ekf.ids.push(999);
    assert!(
        Estimator::restore(new_ekf(), &extra).is_err(),
        "more ids than the state holds"
    );
}
