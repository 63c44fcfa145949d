//! What the logger knows about the world from `--dataset` (the flag every process of the
//! group shares): the true landmarks for the scene, and metadata describing the run.

use std::collections::BTreeMap;

use kalmap_sim::{Scenario, ScenarioError};

/// The world of a `sim:` dataset.
#[derive(Debug, Clone)]
pub struct WorldInfo {
    /// `(id, [x_m, y_m])`, sorted by id.
    pub landmarks: Vec<(u32, [f64; 2])>,
    /// Key/value pairs for the `kalmap.run` metadata record.
    pub metadata: BTreeMap<String, String>,
}

/// The world of `dataset`: a `sim:<scenario>` yields its landmarks; `none` or another kind
/// of dataset (recorded data) yields none, only the spec in the metadata.
pub fn load(dataset: &str, seed: u64) -> Result<WorldInfo, ScenarioError> {
    let mut metadata = BTreeMap::from([
        ("dataset".to_owned(), dataset.to_owned()),
        ("seed".to_owned(), seed.to_string()),
    ]);
    let Some(body) = dataset.strip_prefix("sim:") else {
        return Ok(WorldInfo {
            landmarks: Vec::new(),
            metadata,
        });
    };
    let scenario = Scenario::from_spec(dataset)?;
    let world = scenario.world()?;
    metadata.insert("scenario".to_owned(), scenario.name.clone());
    metadata.insert(
        "control_period_s".to_owned(),
        scenario.control_period_s.to_string(),
    );
    metadata.insert(
        "sensor_period_s".to_owned(),
        scenario.sensor.period_s.to_string(),
    );
    metadata.insert("epoch_ns".to_owned(), scenario.epoch_ns.to_string());
    metadata.insert("landmarks".to_owned(), world.landmarks.len().to_string());
    // A scenario file is the run's configuration: keep it verbatim.
    if (body.ends_with(".toml") || body.contains('/'))
        && let Ok(text) = std::fs::read_to_string(body)
    {
        metadata.insert("scenario_toml".to_owned(), text);
    }
    Ok(WorldInfo {
        landmarks: world
            .landmarks
            .iter()
            .map(|(id, p)| (*id, [p.x, p.y]))
            .collect(),
        metadata,
    })
}
