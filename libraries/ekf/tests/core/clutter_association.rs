//! Association with a clutter model (jcbb): two new detections that could be one landmark start
//! none; a landmark long unseen is matched only after consecutive votes, and not in a scan that
//! two detections fit; an empty scan changes nothing.

use super::common::new_ekf;
use kalmap_ekf::association::SensorView;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{AssociationConfig, AssociationMethod, Ekf, Fate, UNKNOWN_ID};
use nalgebra::Vector2;

fn cluttered_jcbb() -> Ekf {
    let mut ekf = new_ekf();
    ekf.set_association(AssociationConfig {
        clutter_density: 0.08,
        detection_probability: 0.9,
        view: Some(SensorView {
            max_range_m: 10.0,
            fov_rad: std::f64::consts::PI,
        }),
        ..AssociationConfig::with_method(AssociationMethod::Jcbb)
    });
    ekf
}

/// A detection of `landmark` from the filter's current pose, `dr` metres further.
fn see(ekf: &Ekf, landmark: &Vector2<f64>, dr: f64) -> Observation {
    let z = ekf
        .config()
        .sensor
        .predict(&ekf.state().pose(), landmark)
        .expect("visible")
        .z;
    Observation {
        landmark_id: UNKNOWN_ID,
        z: RangeBearing {
            range_m: z[0] + dr,
            bearing_rad: z[1],
        },
    }
}

#[test]
fn two_new_detections_that_could_be_one_landmark_start_none() {
    let mut ekf = cluttered_jcbb();
    let near = Vector2::new(5.0, 1.0);
    let far = Vector2::new(4.0, -3.0);
    let fates = ekf.update_scan(&[
        see(&ekf, &near, 0.0),
        see(&ekf, &near, 0.05),
        see(&ekf, &far, 0.0),
    ]);
    assert!(matches!(fates[0], Fate::Ambiguous), "{fates:?}");
    assert!(matches!(fates[1], Fate::Ambiguous), "{fates:?}");
    assert!(matches!(fates[2], Fate::NewLandmark { .. }), "{fates:?}");
    assert_eq!(ekf.state().landmark_count(), 1);
    // Alone in the next scan, the detection starts its landmark.
    let fates = ekf.update_scan(&[see(&ekf, &near, 0.0), see(&ekf, &far, 0.0)]);
    assert!(matches!(fates[0], Fate::NewLandmark { .. }), "{fates:?}");
    assert_eq!(ekf.state().landmark_count(), 2);
}

#[test]
fn a_long_unseen_landmark_needs_votes_and_one_detection() {
    // No view: the hit-count confirmation, and no expiry while `old` goes unseen.
    let mut ekf = cluttered_jcbb();
    let config = AssociationConfig {
        view: None,
        ..*ekf.association()
    };
    ekf.set_association(config);
    let old = Vector2::new(5.0, 1.0);
    let other = Vector2::new(4.0, -3.0);
    for _ in 0..6 {
        ekf.update_scan(&[see(&ekf, &old, 0.0), see(&ekf, &other, 0.0)]);
    }
    assert_eq!(ekf.confirmed_landmarks().count(), 2, "both confirmed");
    let old_id = ekf
        .confirmed_landmarks()
        .find(|(_, m, _)| (m - old).norm() < 0.3)
        .map(|(id, _, _)| id)
        .expect("the old landmark");
    for _ in 0..=config.reacquire_after_scans {
        ekf.update_scan(&[see(&ekf, &other, 0.0)]);
    }
    // Two votes, a scan with two detections that fit `old` (held: no vote, votes kept), a
    // third vote; only then is it matched.
    let mut fates_of_old = Vec::new();
    for dr in [vec![0.0], vec![0.0], vec![0.0, 0.05], vec![0.0], vec![0.0]] {
        let mut scan: Vec<Observation> = dr.iter().map(|&d| see(&ekf, &old, d)).collect();
        scan.push(see(&ekf, &other, 0.0));
        let fates = ekf.update_scan(&scan);
        fates_of_old.push(fates[..dr.len()].to_vec());
    }
    for (k, fates) in fates_of_old[..4].iter().enumerate() {
        assert!(
            fates.iter().all(|f| matches!(f, Fate::Ambiguous)),
            "scan {k}: {fates:?}"
        );
    }
    assert!(
        matches!(fates_of_old[4][0], Fate::Matched { landmark_id, .. } if landmark_id == old_id),
        "{fates_of_old:?}"
    );
    assert_eq!(
        ekf.state().landmark_count(),
        2,
        "no landmark started meanwhile"
    );
}

#[test]
fn under_the_track_score_an_empty_scan_changes_nothing() {
    let landmarks = [Vector2::new(5.0, 1.0), Vector2::new(4.0, -3.0)];
    let run = |empty_after: Option<usize>| {
        let mut ekf = cluttered_jcbb();
        let mut fates = Vec::new();
        for k in 0..8 {
            let scan: Vec<Observation> = landmarks
                .iter()
                .filter(|_| k % 3 != 1) // a missed scan now and then
                .map(|l| see(&ekf, l, 0.0))
                .collect();
            fates.push(ekf.update_scan(&scan));
            if empty_after == Some(k) {
                assert!(ekf.update_scan(&[]).is_empty());
            }
        }
        let ids: Vec<u32> = ekf.confirmed_landmarks().map(|(id, _, _)| id).collect();
        (fates, ids, ekf.state().mean().clone())
    };
    let plain = run(None);
    assert_eq!(plain.1.len(), 2, "both confirmed");
    for k in 0..8 {
        assert_eq!(run(Some(k)), plain, "an empty scan after scan {k}");
    }
}
