//! A recording read into what the figures draw: truth, estimates (pose, covariance, map),
//! inputs, and the true landmarks.

use std::io::IsTerminal;
use std::path::Path;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use kalmap_logger::Recording;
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
    #[serde(default)]
    pub landmarks: Vec<Landmark>,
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

/// The true landmarks drawn by the logger (cubes of the last `/kalmap/viz/truth_map` scene).
fn scene_landmarks(recording: &Recording) -> Vec<[f64; 2]> {
    let Some(last) = recording
        .messages
        .iter()
        .rev()
        .find(|m| m.topic == "/kalmap/viz/truth_map")
    else {
        return Vec::new();
    };
    let entities = last.value["entities"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    entities
        .iter()
        .flat_map(|e| e["cubes"].as_array().cloned().unwrap_or_default())
        .filter_map(|c| {
            let p = &c["pose"]["position"];
            Some([p["x"].as_f64()?, p["y"].as_f64()?])
        })
        .collect()
}

pub fn load(path: &Path) -> Result<RunData> {
    let recording = kalmap_logger::read_recording(path)
        .with_context(|| format!("reading {}", path.display()))?;
    if let Some(why) = &recording.truncated {
        tracing::warn!(
            "{} is truncated ({why}); using what is there",
            path.display()
        );
    }
    let bar = progress(recording.messages.len() as u64, "reading");
    let mut data = RunData::default();
    for m in &recording.messages {
        bar.inc(1);
        let what = || format!("decoding {} at {} ns", m.topic, m.log_time);
        match m.topic.as_str() {
            "/kalmap/ground_truth" => data.truth.push(m.decode().with_context(what)?),
            "/kalmap/estimate" => data.estimates.push(m.decode().with_context(what)?),
            "/kalmap/odometry" => data
                .inputs
                .push(Input::Odometry(m.decode().with_context(what)?)),
            "/kalmap/scan" => data
                .inputs
                .push(Input::Scan(Box::new(m.decode().with_context(what)?))),
            _ => {}
        }
    }
    bar.finish_and_clear();
    let run = recording
        .metadata
        .get(kalmap_logger::recorder::RUN_METADATA);
    data.dataset = run.and_then(|r| r.get("dataset")).cloned();
    data.seed = run.and_then(|r| r.get("seed")).and_then(|s| s.parse().ok());
    data.true_landmarks = scene_landmarks(&recording);
    if data.true_landmarks.is_empty()
        && let Some(spec) = data.dataset.as_deref().filter(|d| d.starts_with("sim:"))
        && let Ok(world) = kalmap_robot::sim::Scenario::from_spec(spec).and_then(|s| s.world())
    {
        data.true_landmarks = world.landmarks.iter().map(|(_, p)| [p.x, p.y]).collect();
    }
    Ok(data)
}
