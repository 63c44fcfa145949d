//! `kalmap plot`: SVG figures from a recording (plotters, SVG backend only).
//!
//! * [`data`]: the recording read into series.
//! * [`trajectory`]: the map figure (trajectories, landmarks, 95 % ellipses).
//! * [`consistency`]: NEES and NIS over time with χ² bands.

pub mod consistency;
pub mod data;
pub mod trajectory;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// Draw an SVG figure from a recording: by default the map (equal aspect, metres, true and
/// estimated trajectories, true and estimated landmarks with 95 % ellipses, the robot's 95 %
/// ellipse every N estimates, legend); with --consistency, NEES and NIS over time with their
/// χ² bands.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The recording (`kalmap-logger` MCAP; a truncated file is drawn up to its last chunk).
    pub file: PathBuf,
    /// Output SVG.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Draw the robot's ellipse every N estimates.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// NEES and NIS over time instead of the map.
    #[arg(long)]
    pub consistency: bool,
    /// Figure title (default: the file name and the run's dataset).
    #[arg(long)]
    pub title: Option<String>,
}

pub fn execute(args: PlotArgs) -> Result<()> {
    let data = data::load(&args.file)?;
    let title = args.title.clone().unwrap_or_else(|| {
        let name = args
            .file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        match &data.dataset {
            Some(d) => format!("{name} ({d})"),
            None => name,
        }
    });
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    if args.consistency {
        consistency::draw(&data, &args.out, &title)
    } else {
        trajectory::draw(&data, &args.out, args.every as usize, &title)
    }
    .with_context(|| format!("drawing {}", args.out.display()))
}
