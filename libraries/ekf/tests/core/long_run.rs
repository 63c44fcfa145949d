//! Numerical health over long runs: P stays symmetric and positive semi-definite.

use super::common::{circle_inputs, new_ekf, ring_landmarks};
use kalmap_ekf::{Estimator, Input};

#[test]
fn covariance_stays_symmetric_psd_over_10000_steps() {
    let landmarks = ring_landmarks(30);
    let inputs = circle_inputs(10_000, &landmarks, 8, 11);
    let mut estimator = Estimator::new(new_ekf());
    let mut steps = 0;
    let mut worst_eigenvalue = f64::INFINITY;
    for input in &inputs {
        estimator.process(input).expect("in order");
        if matches!(input, Input::Control { .. }) {
            steps += 1;
            if steps % 500 == 0 {
                let state = estimator.ekf().state();
                assert_eq!(
                    state.asymmetry(),
                    0.0,
                    "P is exactly symmetric at step {steps}"
                );
                let min = state.min_eigenvalue();
                worst_eigenvalue = worst_eigenvalue.min(min);
                assert!(min > 0.0, "smallest eigenvalue {min:e} at step {steps}");
            }
        }
    }
    assert_eq!(steps, 10_000);
    let used = estimator.ekf().counters().observations_used;
    assert!(used > 2_000, "observations used: {used}");
    eprintln!("smallest eigenvalue over the run: {worst_eigenvalue:e}");
}

#[test]
fn gate_rejects_and_counts_outliers() {
    let landmarks = ring_landmarks(20);
    let mut inputs = circle_inputs(400, &landmarks, 6, 3);
    // Corrupt every observation of landmark 2 after its first sighting by 3 m in range.
    let mut seen = false;
    let mut corrupted = 0;
    for input in &mut inputs {
        if let Input::Scan { observations, .. } = input {
            for o in observations.iter_mut().filter(|o| o.landmark_id == 2) {
                if seen {
                    o.z.range_m += 3.0;
                    corrupted += 1;
                }
                seen = true;
            }
        }
    }
    assert!(corrupted > 5);
    let mut estimator = Estimator::new(new_ekf());
    for input in &inputs {
        estimator.process(input).expect("in order");
    }
    assert_eq!(estimator.ekf().counters().observations_rejected, corrupted);
}
