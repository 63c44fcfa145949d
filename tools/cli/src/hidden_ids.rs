//! Datasets with the landmark ids hidden (MRCLAM barcodes): the filter sees anonymous sightings;
//! the ids are kept aside to score the association and to name each mapped landmark after the
//! landmark whose sighting created it, so the map error is taken against the right truth.

use crate::dataset::align::{MapAlignment, map_alignment};
use crate::dataset::{DatasetRun, DatasetSpec, RunError, RunSetup};
use kalmap_ekf::{AssociationReport, AssociationTally};
use kalmap_ekf::{Input, UNKNOWN_ID};

/// A spec whose observations carry no ids, and the ids it hid.
pub struct HiddenIds {
    pub spec: DatasetSpec,
    /// Per input: the hidden ids of a scan's observations, in order (empty for controls).
    truth: Vec<Vec<Option<u32>>>,
}

/// `spec` with every observation's id replaced by [`UNKNOWN_ID`].
pub fn hide(spec: &DatasetSpec) -> HiddenIds {
    let mut hidden = spec.clone();
    let truth = hidden
        .inputs
        .iter_mut()
        .map(|input| match input {
            Input::Scan { observations, .. } => observations
                .iter_mut()
                .map(|o| {
                    let id = std::mem::replace(&mut o.landmark_id, UNKNOWN_ID);
                    (id != UNKNOWN_ID).then_some(id)
                })
                .collect(),
            Input::Control { .. } => Vec::new(),
        })
        .collect();
    HiddenIds {
        spec: hidden,
        truth,
    }
}

/// A run with hidden ids, scored against them.
pub struct HiddenRun {
    pub run: DatasetRun,
    pub association: AssociationReport,
    /// Confirmed landmarks in the final map.
    pub landmarks_mapped: usize,
    /// RMSE of every confirmed landmark created by a true landmark's sighting against that
    /// landmark (duplicates each count), before any alignment.
    pub landmark_rmse_m: Option<f64>,
    /// What a rigid 2-D alignment of those takes out and leaves.
    pub alignment: Option<MapAlignment>,
}

/// Runs `hidden` with `setup` (whose association must not be `known`) and scores it.
pub fn run(hidden: &HiddenIds, setup: RunSetup) -> Result<HiddenRun, RunError> {
    let mut tally = AssociationTally::default();
    let run = crate::dataset::run_with(&hidden.spec, setup, |index, fates, estimator| {
        if let Some(truth) = hidden.truth.get(index).filter(|t| !t.is_empty()) {
            tally.observe(fates, truth, estimator.ekf());
        }
    })?;
    let ekf = run.estimator.ekf();
    let association = tally.report(ekf);
    let pairs: Vec<_> = match &hidden.spec.landmark_truth {
        Some(truth) => ekf
            .confirmed_landmarks()
            .filter_map(|(id, position, _)| {
                let owner = tally.owner_of(id)?;
                truth.get(owner).map(|t| (position, t.position_m))
            })
            .collect(),
        None => Vec::new(),
    };
    let landmark_rmse_m = crate::dataset::report::rms(pairs.iter().map(|(e, t)| (e - t).norm()));
    Ok(HiddenRun {
        landmarks_mapped: ekf.confirmed_landmarks().count(),
        landmark_rmse_m,
        alignment: map_alignment(&pairs),
        association,
        run,
    })
}
