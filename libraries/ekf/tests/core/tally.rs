//! The association tally against hand-labelled truth. Known association makes every fate
//! predictable (the observation's id is the landmark it fuses with), so each label below is a
//! chosen true match, false match, missed match, duplicate or spurious landmark.

use super::common::new_ekf;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{AssociationTally, Fate};
use nalgebra::Vector2;

#[test]
fn tally_counts_each_kind_of_association_outcome() {
    let mut ekf = new_ekf();
    let sensor = ekf.config().sensor;
    let robot = ekf.state().pose();
    let at = |id: u32, x: f64, y: f64| {
        let z = sensor
            .predict(&robot, &Vector2::new(x, y))
            .expect("visible")
            .z;
        Observation {
            landmark_id: id,
            z: RangeBearing {
                range_m: z[0],
                bearing_rad: z[1],
            },
        }
    };
    let mut tally = AssociationTally::default();
    let mut step = |obs: Vec<Observation>, truth: Vec<Option<u32>>| {
        let fates = ekf.update_scan(&obs);
        tally.observe(&fates, &truth, &ekf);
        fates
    };
    // Landmarks 1 and 2 created by their own sightings, 5 by clutter (spurious).
    let first = step(
        vec![at(1, 5.0, 1.0), at(2, 6.0, -3.0), at(5, 4.0, 4.0)],
        vec![Some(1), Some(2), None],
    );
    assert!(first.iter().all(|f| matches!(f, Fate::NewLandmark { .. })));
    // Two true matches, one sighting of 2 fused with 1 (a false match), clutter fused with 2
    // (a false match).
    step(
        vec![at(1, 5.0, 1.0), at(2, 6.0, -3.0)],
        vec![Some(1), Some(2)],
    );
    step(vec![at(1, 5.0, 1.0)], vec![Some(2)]);
    step(vec![at(2, 6.0, -3.0)], vec![None]);
    // A sighting of 1 starts landmark 9 although 1 exists: a missed match and, at the end, a
    // duplicate of 1.
    step(vec![at(9, -3.0, 5.0)], vec![Some(1)]);
    // A sighting of 2 far from its landmark is gated out: missed.
    let rejected = step(vec![at(2, 1.0, 7.0)], vec![Some(2)]);
    assert!(matches!(rejected[0], Fate::Rejected { .. }), "{rejected:?}");
    // A sighting of a landmark never mapped, gated out: not a miss (nothing to match).
    step(vec![at(2, 1.0, 7.5)], vec![Some(3)]);

    let r = tally.report(&ekf);
    assert_eq!(r.method, "known");
    assert_eq!((r.true_matches, r.false_matches), (2, 2));
    assert_eq!(r.missed_matches, 2);
    assert_eq!(r.landmarks_created, 4);
    assert_eq!((r.spurious_landmarks, r.duplicate_landmarks), (1, 1));
    assert_eq!(r.precision, 0.5);
    assert_eq!(r.recall, 0.5);
    assert_eq!(tally.owner_of(9), Some(1));
    assert_eq!(tally.owner_of(5), None);
}
