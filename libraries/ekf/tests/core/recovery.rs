//! Recovery: a kidnapped filter re-localizes against the map it has (the given map in
//! localization, its own in slam) and tracks again; an unkidnapped one never jumps.

use crate::common::{circle_inputs, new_ekf, ring_landmarks};
use kalmap_ekf::motion::{MotionModel, VelocityModel};
use kalmap_ekf::{Estimator, Input, LandmarkMap, MapLandmark, Mode, RecoveryConfig};
use nalgebra::{Matrix2, Vector2, Vector3};

const KIDNAP_STEP: usize = 600;
const STEPS: usize = 1500;

/// Runs `mode` on the circling world, kidnapping the filter by 2 m and 90° at 60 s if
/// `kidnap`; returns the estimator and the position error at every step.
fn run(mode: Mode, kidnap: bool, recovery: RecoveryConfig) -> (Estimator, Vec<f64>) {
    let landmarks = ring_landmarks(12);
    let inputs = circle_inputs(STEPS, &landmarks, 4, 3);
    let mut ekf = new_ekf();
    if mode == Mode::Localization {
        let mut map = LandmarkMap::new();
        for (id, position_m) in &landmarks {
            map.insert(MapLandmark {
                id: *id,
                position_m: *position_m,
                cov_m2: Matrix2::identity() * 1e-4,
            })
            .expect("distinct ids");
        }
        ekf.switch_mode(Mode::Localization, Some(&map), None)
            .expect("localization");
    }
    let mut estimator = Estimator::new(ekf);
    estimator.set_recovery_config(recovery);
    estimator.start_clock_at(0);
    let model = VelocityModel::default();
    let mut truth = Vector3::zeros();
    let mut errors = Vec::new();
    let mut k = 0;
    for input in &inputs {
        let step = (input.stamp_ns() / 100_000_000) as usize;
        while k < step {
            errors.push((estimator.ekf().state().pose().xy() - truth.xy()).norm());
            truth = model.step(&truth, &Vector2::new(1.0, 0.125), 0.1).pose;
            k += 1;
        }
        if kidnap && step == KIDNAP_STEP && matches!(input, Input::Control { .. }) {
            estimator
                .ekf_mut()
                .displace_pose(Vector3::new(2.0, 0.0, std::f64::consts::FRAC_PI_2));
        }
        estimator.process(input).expect("in order");
    }
    (estimator, errors)
}

/// The error the unkidnapped run stays within (measured 0.16 m in localization, 0.47 m in
/// slam, whose map drifts).
fn bound(mode: Mode) -> f64 {
    if mode == Mode::Localization { 0.3 } else { 0.6 }
}

#[test]
fn a_kidnapped_filter_finds_itself_again_in_localization_and_slam() {
    for mode in [Mode::Localization, Mode::Slam] {
        let (estimator, errors) = run(mode, true, RecoveryConfig::default());
        assert_eq!(estimator.recoveries(), 1, "{mode}");
        // Back within the unkidnapped run's bound in 15 s, and stays there.
        let after = &errors[KIDNAP_STEP + 150..];
        let worst = after.iter().copied().fold(0.0, f64::max);
        assert!(
            worst < bound(mode),
            "{mode}: worst error after recovery {worst:.3} m"
        );
        let health = estimator.health_time();
        assert!(health.lost_s < 15.0, "{mode}: {health:?}");
    }
}

#[test]
fn without_recovery_the_kidnapped_filter_stays_lost_and_a_healthy_one_never_jumps() {
    let off = RecoveryConfig {
        enabled: false,
        ..RecoveryConfig::default()
    };
    let (estimator, errors) = run(Mode::Localization, true, off);
    assert_eq!(estimator.recoveries(), 0);
    assert!(
        errors[KIDNAP_STEP + 150..KIDNAP_STEP + 300]
            .iter()
            .all(|e| *e > 1.0),
        "without recovery the kidnap is not undone"
    );
    for mode in [Mode::Localization, Mode::Slam] {
        let (estimator, errors) = run(mode, false, RecoveryConfig::default());
        assert_eq!(estimator.recoveries(), 0, "{mode}");
        assert_eq!(estimator.health_time().lost_s, 0.0, "{mode}");
        assert!(errors.iter().all(|e| *e < bound(mode)), "{mode}");
    }
}
