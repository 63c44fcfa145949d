//! Shared helpers: paths into `data/` and one-call runs.

use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_cli::dataset::{self, DatasetReport};
use kalmap_ekf::filter::Observation;
use kalmap_ekf::{Input, LandmarkMap, Mode};
use nalgebra::Vector3;
use std::path::PathBuf;

pub fn mrclam_dir(n: u32) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../data/mrclam/Dataset{n}"))
}

pub fn run_mrclam(
    n: u32,
    robot: u32,
    mode: Mode,
    config: &MrclamConfig,
    prior_ids: Option<&[u32]>,
) -> DatasetReport {
    let data = mrclam::load(&mrclam_dir(n), robot, config).expect("dataset reads");
    let prior = prior_ids.map(|ids| {
        let mut p: LandmarkMap = data.run.landmarks.clone();
        p.retain_ids(ids);
        p
    });
    let setup = mrclam::setup(&data, config, mode, None, prior);
    let run = dataset::run(&data.spec, setup).expect("runs");
    dataset::report::score(&data.spec, &run)
}

/// A scan's sightings with the ground-truth pose at its stamp.
pub type ScanAtTruth = (Vector3<f64>, Vec<Observation>);

/// Every landmark scan of Dataset6 robot `robot` read with `config`, with the ground-truth pose
/// at its stamp (scans outside the ground truth's span left out), and the surveyed landmarks.
pub fn dataset6_scans_at_truth(
    robot: u32,
    config: &MrclamConfig,
) -> (Vec<ScanAtTruth>, LandmarkMap) {
    let data = mrclam::load(&mrclam_dir(6), robot, config).expect("Dataset6 reads");
    let truth = data.spec.truth.as_ref().expect("Dataset6 has ground truth");
    let scans = data
        .spec
        .inputs
        .iter()
        .filter_map(|input| match input {
            Input::Scan {
                stamp_ns,
                observations,
            } => truth.at(*stamp_ns).map(|pose| (pose, observations.clone())),
            Input::Control { .. } => None,
        })
        .collect();
    (scans, data.run.landmarks)
}
