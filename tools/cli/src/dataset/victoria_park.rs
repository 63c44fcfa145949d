//! Victoria Park runs (placeholder until the reader lands).

use super::{DatasetSpec, RunSetup};
use kalmap_datasets::DatasetError;
use std::path::Path;

#[derive(Debug, Clone, Copy, Default)]
pub struct VictoriaConfig {
    pub unused: (),
}

pub struct VictoriaData {
    pub spec: DatasetSpec,
}

pub fn load(dir: &Path, _config: &VictoriaConfig) -> Result<VictoriaData, DatasetError> {
    Err(DatasetError::Invalid {
        path: dir.to_path_buf(),
        reason: "not yet supported".into(),
    })
}

pub fn setup(_data: &VictoriaData, _config: &VictoriaConfig) -> RunSetup {
    unimplemented!()
}
