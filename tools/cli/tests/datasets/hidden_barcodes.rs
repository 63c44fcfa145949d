//! MRCLAM with the barcodes hidden: the filter never sees an id, and the association is scored
//! against the barcodes it did not see.

use crate::common::mrclam_dir;
use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_cli::hidden_ids;
use kalmap_ekf::{AssociationMethod, Input, Mode, UNKNOWN_ID};

fn sightings(inputs: &[Input]) -> impl Iterator<Item = u32> + '_ {
    inputs.iter().flat_map(|i| match i {
        Input::Scan { observations, .. } => observations.iter().map(|o| o.landmark_id).collect(),
        Input::Control { .. } => Vec::new(),
    })
}

#[test]
fn hidden_barcodes_reach_the_filter_as_anonymous_sightings_and_score_the_association() {
    let config = MrclamConfig::default();
    let data = mrclam::load(&mrclam_dir(6), 1, &config).expect("dataset reads");
    let hidden = hidden_ids::hide(&data.spec);
    let known: Vec<u32> = sightings(&data.spec.inputs).collect();
    assert!(known.len() > 1000 && known.iter().all(|&id| (6..=20).contains(&id)));
    assert!(sightings(&hidden.spec.inputs).all(|id| id == UNKNOWN_ID));
    assert_eq!(sightings(&hidden.spec.inputs).count(), known.len());

    let mut setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
    setup.association = Some(mrclam::association_config(AssociationMethod::Jcbb));
    let scored = hidden_ids::run(&hidden, setup).expect("runs");
    let a = scored.association;
    assert_eq!(a.method, "jcbb");
    // Every sighting after the start has exactly one fate; those the tally names are a subset.
    let named = a.true_matches
        + a.false_matches
        + a.confirmations
        + a.false_confirmations
        + a.landmarks_created
        + a.ambiguous;
    assert!(named > 0 && named <= known.len() as u64);
    assert!(a.true_matches > a.false_matches / 2, "{a:?}");
    // The map is named after the barcodes that created it: every confirmed landmark has one.
    assert_eq!(
        scored.landmarks_mapped,
        scored.run.estimator.ekf().confirmed_landmarks().count()
    );
    assert_eq!(
        a.spurious_landmarks, 0,
        "MRCLAM has no clutter: every landmark has a barcode"
    );
    assert!(scored.landmark_rmse_m.is_some_and(f64::is_finite));
}
