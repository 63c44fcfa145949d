//! A recording read into what the figures draw: truth, estimates (pose, covariance, map),
//! inputs, and the true landmarks.

use std::io::IsTerminal;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use kalmap_protocol::{Odometry, Scan};
use serde::Deserialize;

/// An estimated landmark (the message's fields the figures need).
#[derive(Debug, Clone, Deserialize)]
pub struct Landmark {
    pub x_m: f64,
    pub y_m: f64,
    pub cov_m2: [f64; 4],
}

/// `kalmap/estimate` without the fixed-capacity landmark buffer (~112 KiB per message).
#[derive(Debug, Clone, Deserialize)]
pub struct Estimate {
    pub stamp_ns: u64,
    pub mode: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub pose_cov: [f64; 9],
    /// Shared between consecutive estimates with the same map (set by [`load`]).
    #[serde(skip)]
    pub landmarks: Arc<Vec<Landmark>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Truth {
    pub stamp_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

/// One input, in file order per topic.
#[derive(Debug, Clone)]
pub enum Input {
    Odometry(Odometry),
    Scan(Box<Scan>),
}

#[derive(Debug, Default)]
pub struct RunData {
    pub truth: Vec<Truth>,
    pub estimates: Vec<Estimate>,
    pub inputs: Vec<Input>,
    /// `[x_m, y_m]` from the logger's true-landmark scene or the run's `sim:` dataset.
    pub true_landmarks: Vec<[f64; 2]>,
    pub dataset: Option<String>,
    pub seed: Option<u64>,
    /// Legend of `truth` (default "true trajectory"; e.g. "GPS").
    pub truth_label: Option<String>,
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
pub fn progress(len: u64, what: &'static str) -> ProgressBar {
    let target = if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(len), target).with_message(what);
    if let Ok(style) = ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} {elapsed}") {
        bar.set_style(style);
    }
    bar
}

/// The true landmarks drawn by the logger (cubes of a `/kalmap/viz/truth_map` scene).
fn scene_landmarks(scene: &serde_json::Value) -> Vec<[f64; 2]> {
    let entities = scene["entities"].as_array().cloned().unwrap_or_default();
    entities
        .iter()
        .flat_map(|e| e["cubes"].as_array().cloned().unwrap_or_default())
        .filter_map(|c| {
            let p = &c["pose"]["position"];
            Some([p["x"].as_f64()?, p["y"].as_f64()?])
        })
        .collect()
}

/// An estimate's map, decoded once per map the recording shares between estimates.
#[derive(Default)]
struct Maps {
    raw: Option<Arc<serde_json::Value>>,
    decoded: Arc<Vec<Landmark>>,
}

impl Maps {
    fn of(&mut self, m: &kalmap_recording::Recorded) -> serde_json::Result<Arc<Vec<Landmark>>> {
        let Some(raw) = &m.landmarks else {
            return Ok(Arc::default());
        };
        if !self.raw.as_ref().is_some_and(|r| Arc::ptr_eq(r, raw)) {
            self.decoded = Arc::new(Vec::<Landmark>::deserialize(&**raw)?);
            self.raw = Some(raw.clone());
        }
        Ok(self.decoded.clone())
    }
}

pub fn load(path: &Path) -> Result<RunData> {
    let bytes = kalmap_recording::read::read_file(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let total = kalmap_recording::read::message_count(&bytes).unwrap_or(0);
    let bar = progress(total, "reading");
    let mut data = RunData::default();
    let mut maps = Maps::default();
    let mut truth_scene = None;
    // One message at a time: a long recording is not held as JSON.
    let info = kalmap_recording::visit_bytes(&bytes, |m| -> Result<()> {
        bar.inc(1);
        let what = || format!("decoding {} at {} ns", m.topic, m.log_time);
        match m.topic.as_str() {
            "/kalmap/ground_truth" => data.truth.push(m.decode().with_context(what)?),
            "/kalmap/estimate" => {
                let mut e: Estimate = m.decode().with_context(what)?;
                e.landmarks = maps.of(&m).with_context(what)?;
                data.estimates.push(e);
            }
            "/kalmap/odometry" => data
                .inputs
                .push(Input::Odometry(m.decode().with_context(what)?)),
            "/kalmap/scan" => data
                .inputs
                .push(Input::Scan(Box::new(m.decode().with_context(what)?))),
            "/kalmap/viz/truth_map" => truth_scene = Some(m.value),
            _ => {}
        }
        Ok(())
    })
    .with_context(|| format!("reading {}", path.display()))?;
    bar.finish_and_clear();
    if let Some(why) = &info.truncated {
        tracing::warn!(
            "{} is truncated ({why}); using what is there",
            path.display()
        );
    }
    let run = info.metadata.get(kalmap_recording::recorder::RUN_METADATA);
    data.dataset = run.and_then(|r| r.get("dataset")).cloned();
    data.seed = run.and_then(|r| r.get("seed")).and_then(|s| s.parse().ok());
    data.true_landmarks = truth_scene
        .as_ref()
        .map(scene_landmarks)
        .unwrap_or_default();
    if data.true_landmarks.is_empty()
        && let Some(spec) = data.dataset.as_deref().filter(|d| d.starts_with("sim:"))
        && let Ok(world) = kalmap_sim::Scenario::from_spec(spec).and_then(|s| s.world())
    {
        data.true_landmarks = world.landmarks.iter().map(|(_, p)| [p.x, p.y]).collect();
    }
    Ok(data)
}
