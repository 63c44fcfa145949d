//! Association without ids: landmarks behind the robot (bearing near ±π) are matched, not
//! duplicated, by nn and jcbb.

use super::common::new_ekf;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{AssociationConfig, AssociationMethod, Fate, UNKNOWN_ID};
use nalgebra::Vector2;

#[test]
fn landmarks_behind_the_robot_associate_across_the_wrap() {
    for method in [AssociationMethod::NearestNeighbor, AssociationMethod::Jcbb] {
        let mut ekf = new_ekf();
        ekf.set_association(AssociationConfig::with_method(method));
        let sensor = ekf.config().sensor;
        // Two landmarks straight behind, just either side of the ±π seam, and one ahead.
        let landmarks = [
            Vector2::new(-6.0, 0.3),
            Vector2::new(-6.0, -0.3),
            Vector2::new(5.0, 1.0),
        ];
        let robot = ekf.state().pose();
        let scan = |k: usize| -> Vec<Observation> {
            landmarks
                .iter()
                .map(|l| {
                    let z = sensor.predict(&robot, l).expect("visible").z;
                    // Tiny alternating noise so the bearings straddle ±π from scan to scan.
                    let wobble = if k.is_multiple_of(2) { 1e-3 } else { -1e-3 };
                    RangeBearing {
                        range_m: z[0] + wobble,
                        bearing_rad: kalmap_ekf::angle::wrap_angle(z[1] + wobble),
                    }
                })
                .map(|z| Observation {
                    landmark_id: UNKNOWN_ID,
                    z,
                })
                .collect()
        };
        let first = ekf.update_scan(&scan(0));
        assert!(
            first.iter().all(|f| matches!(f, Fate::NewLandmark { .. })),
            "{method}: {first:?}"
        );
        assert!(
            scan(0)[0].z.bearing_rad.abs() > 3.0,
            "the first landmark is behind the robot"
        );
        for k in 1..8 {
            let fates = ekf.update_scan(&scan(k));
            for (fate, created) in fates.iter().zip(&first) {
                assert_eq!(
                    fate.landmark_id(),
                    created.landmark_id(),
                    "{method}, scan {k}: {fates:?}"
                );
            }
        }
        assert_eq!(ekf.state().landmark_count(), 3, "{method}: no duplicates");
        assert_eq!(
            ekf.confirmed_landmarks().count(),
            3,
            "{method}: all three confirmed"
        );
    }
}

/// A confirmed landmark that stops being detected while surely in view is removed after
/// `expire_after_misses` scans; one out of view is kept however long it goes unseen.
#[test]
fn confirmed_landmarks_unseen_in_view_expire() {
    use kalmap_ekf::association::SensorView;
    let mut ekf = new_ekf();
    let config = AssociationConfig {
        view: Some(SensorView {
            max_range_m: 10.0,
            fov_rad: std::f64::consts::PI,
        }),
        ..AssociationConfig::with_method(AssociationMethod::Jcbb)
    };
    ekf.set_association(config);
    let sensor = ekf.config().sensor;
    let robot = ekf.state().pose();
    let ahead = Vector2::new(5.0, 1.0);
    let behind = Vector2::new(-5.0, 0.5); // outside a forward half-plane view
    let ahead_far = Vector2::new(4.0, -3.0);
    let see = |l: &Vector2<f64>| Observation {
        landmark_id: UNKNOWN_ID,
        z: {
            let z = sensor.predict(&robot, l).expect("visible").z;
            RangeBearing {
                range_m: z[0],
                bearing_rad: z[1],
            }
        },
    };
    for _ in 0..4 {
        ekf.update_scan(&[see(&ahead), see(&behind), see(&ahead_far)]);
    }
    assert_eq!(ekf.confirmed_landmarks().count(), 3);
    // From now on only `ahead_far` is detected.
    for k in 0..config.expire_after_misses {
        assert_eq!(
            ekf.state().landmark_count(),
            3,
            "still there after {k} misses"
        );
        ekf.update_scan(&[see(&ahead_far)]);
    }
    let left: Vec<Vector2<f64>> = ekf.confirmed_landmarks().map(|(_, m, _)| m).collect();
    assert_eq!(left.len(), 2, "the one ahead expired: {left:?}");
    assert!(left.iter().any(|m| (m - behind).norm() < 0.5));
    assert!(left.iter().any(|m| (m - ahead_far).norm() < 0.5));
}
