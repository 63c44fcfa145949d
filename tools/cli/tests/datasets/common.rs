//! Shared helpers: paths into `data/` and one-call runs.

use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_cli::dataset::{self, DatasetReport};
use kalmap_ekf::{LandmarkMap, Mode};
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
