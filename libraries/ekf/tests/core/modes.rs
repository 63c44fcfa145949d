//! Mode transitions: the pose is kept, P stays symmetric PSD, the map moves as documented.

use super::common::{circle_inputs, new_ekf, ring_landmarks};
use kalmap_ekf::filter::ModeError;
use kalmap_ekf::{Ekf, Estimator, LandmarkMap, MapLandmark, Mode};
use nalgebra::{Matrix2, Vector2};

/// A SLAM filter after 300 steps around 12 landmarks.
fn mapped_estimator() -> Estimator {
    let landmarks = ring_landmarks(12);
    let mut estimator = Estimator::new(new_ekf());
    for input in &circle_inputs(300, &landmarks, 6, 5) {
        estimator.process(input).expect("in order");
    }
    assert!(estimator.ekf().state().landmark_count() >= 8);
    estimator
}

fn assert_healthy(ekf: &Ekf, label: &str) {
    let state = ekf.state();
    assert_eq!(state.asymmetry(), 0.0, "{label}: P symmetric");
    let min = state.min_eigenvalue();
    assert!(
        min >= -1e-12,
        "{label}: P PSD (smallest eigenvalue {min:e})"
    );
}

fn priors_for(ids: &[u32], offset: f64) -> LandmarkMap {
    let mut priors = LandmarkMap::new();
    for (id, position) in ring_landmarks(12)
        .into_iter()
        .filter(|(id, _)| ids.contains(id))
    {
        priors
            .insert(MapLandmark {
                id,
                position_m: position + Vector2::new(offset, 0.0),
                cov_m2: Matrix2::identity() * 0.01,
            })
            .expect("PSD prior");
    }
    priors
}

#[test]
fn slam_to_localization_freezes_the_map_and_keeps_the_pose() {
    let mut estimator = mapped_estimator();
    let ekf = estimator.ekf_mut();
    let (pose, pose_cov) = (ekf.state().pose(), ekf.state().pose_cov());
    let slam_map = ekf.current_map();
    let change = ekf
        .switch_mode(Mode::Localization, None, None)
        .expect("accepted");
    assert_eq!(
        (change.previous, change.current),
        (Mode::Slam, Mode::Localization)
    );
    assert_eq!(ekf.state().dim(), 3, "state is the pose only");
    assert_eq!(ekf.state().pose(), pose);
    assert_eq!(ekf.state().pose_cov(), pose_cov);
    assert_eq!(
        ekf.fixed_map(),
        &slam_map,
        "the SLAM estimate is frozen as the map"
    );
    assert_healthy(ekf, "slam → localization");

    // localization → slam: the map's landmarks come back, uncorrelated with the pose.
    let change = ekf.switch_mode(Mode::Slam, None, None).expect("accepted");
    assert_eq!(change.landmarks_added, slam_map.len());
    assert_eq!(ekf.state().pose(), pose);
    assert_eq!(ekf.state().pose_cov(), pose_cov);
    for landmark in slam_map.iter() {
        let (mean, cov) = ekf
            .state()
            .landmark(landmark.id)
            .expect("landmark back in the state");
        assert_eq!(mean, landmark.position_m);
        assert_eq!(cov, landmark.cov_m2);
        let index = ekf.state().landmark_index(landmark.id).expect("indexed");
        for r in 0..3 {
            assert_eq!(
                ekf.state().cov()[(r, index)],
                0.0,
                "uncorrelated with the pose"
            );
        }
    }
    assert_healthy(ekf, "localization → slam");
}

#[test]
fn prior_slam_fuses_priors_of_known_landmarks_and_adds_new_ones() {
    let mut estimator = mapped_estimator();
    let ekf = estimator.ekf_mut();
    let known: Vec<u32> = ekf.state().landmark_ids().to_vec();
    let unknown: Vec<u32> = (1..=12).filter(|id| !known.contains(id)).collect();
    let fused_id = known[0];
    let mut ids = vec![fused_id];
    ids.extend(unknown.first().copied());
    let priors = priors_for(&ids, 0.0);
    let before = ekf.state().landmark(fused_id).expect("known").1;
    let pose_trace_before = ekf.state().pose_cov().trace();
    let change = ekf
        .switch_mode(Mode::PriorSlam, None, Some(&priors))
        .expect("accepted");
    assert_eq!(change.priors_fused, 1);
    assert_eq!(change.landmarks_added, ids.len() - 1);
    let after = ekf.state().landmark(fused_id).expect("known").1;
    assert!(
        after.trace() < before.trace(),
        "the fused landmark's covariance shrinks"
    );
    assert!(
        ekf.state().pose_cov().trace() <= pose_trace_before,
        "information never increases uncertainty"
    );
    assert_healthy(ekf, "slam → prior-slam");

    // prior-slam → slam keeps the state as it is.
    let snapshot = ekf.state().clone();
    ekf.switch_mode(Mode::Slam, None, None).expect("accepted");
    assert_eq!(ekf.state(), &snapshot);

    // prior-slam → localization → prior-slam: map in, priors fused.
    ekf.switch_mode(Mode::PriorSlam, None, Some(&priors))
        .expect("accepted");
    let pose = ekf.state().pose();
    ekf.switch_mode(Mode::Localization, None, None)
        .expect("accepted");
    assert_eq!(ekf.state().pose(), pose);
    assert_healthy(ekf, "prior-slam → localization");
    let map_len = ekf.fixed_map().len();
    let change = ekf
        .switch_mode(Mode::PriorSlam, None, Some(&priors))
        .expect("accepted");
    assert_eq!(change.landmarks_added, map_len);
    assert_eq!(change.priors_fused, ids.len());
    assert_healthy(ekf, "localization → prior-slam");
}

#[test]
fn refused_switches_change_nothing() {
    let mut estimator = mapped_estimator();
    let ekf = estimator.ekf_mut();
    let snapshot = ekf.state().clone();
    assert_eq!(
        ekf.switch_mode(Mode::PriorSlam, None, None),
        Err(ModeError::NoPriors)
    );
    assert_eq!(
        ekf.switch_mode(Mode::PriorSlam, None, Some(&LandmarkMap::new())),
        Err(ModeError::NoPriors)
    );
    let map = priors_for(&[1, 2], 0.0);
    assert_eq!(
        ekf.switch_mode(Mode::Slam, Some(&map), None),
        Err(ModeError::MapNotApplicable)
    );
    assert_eq!(ekf.state(), &snapshot);
    assert_eq!(ekf.mode(), Mode::Slam);

    let mut fresh = new_ekf();
    assert_eq!(
        fresh.switch_mode(Mode::Localization, None, None),
        Err(ModeError::NoMap)
    );
    assert_eq!(fresh.mode(), Mode::Slam);
}

#[test]
fn localization_uses_the_map_and_counts_unknown_ids() {
    let landmarks = ring_landmarks(12);
    let mut map = LandmarkMap::new();
    for (id, p) in landmarks.iter().filter(|(id, _)| *id != 3) {
        map.insert(MapLandmark {
            id: *id,
            position_m: *p,
            cov_m2: Matrix2::identity() * 1e-4,
        })
        .expect("PSD");
    }
    let mut ekf = new_ekf();
    ekf.switch_mode(Mode::Localization, Some(&map), None)
        .expect("accepted");
    let mut estimator = Estimator::new(ekf);
    for input in &circle_inputs(300, &landmarks, 6, 9) {
        estimator.process(input).expect("in order");
    }
    let ekf = estimator.ekf();
    assert_eq!(ekf.state().dim(), 3);
    let used = ekf.counters().observations_used;
    assert!(used > 50, "observations used: {used}");
    assert!(
        ekf.counters().observations_unknown > 0,
        "landmark 3 is not in the map"
    );
    assert_healthy(ekf, "localization run");
}
