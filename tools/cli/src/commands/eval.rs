//! `kalmap eval`: offline run over a dataset, scored against ground truth.

use anyhow::{Context, Result, bail};
use kalmap_cli::eval::{EvalOptions, run};
use kalmap_ekf::{LandmarkMap, Mode};
use kalmap_robot::sim::Scenario;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// The data to run on: `sim:<scenario>` (loop, open-path, figure-eight, bailey-<map>) or
    /// `sim:<file.toml>`.
    #[arg(long, default_value = "sim:loop")]
    pub dataset: String,
    /// localization, slam or prior-slam.
    #[arg(long, default_value = "slam")]
    pub mode: Mode,
    /// Seed of the simulation (robot, sensor, priors and map noise streams derive from it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Prior file for prior-slam (`id x y var_xx var_xy var_yy`, or MRCLAM's
    /// Landmark_Groundtruth.dat). Default: the scenario's priors.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// Map file for localization (same format). Default: the scenario's surveyed map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Write the estimated trajectory in TUM format (`t x y z qx qy qz qw`).
    #[arg(long)]
    pub trajectory_out: Option<PathBuf>,
    /// Write the final map in the map file format.
    #[arg(long)]
    pub map_out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn execute(args: EvalArgs) -> Result<()> {
    let Some(_) = args.dataset.strip_prefix("sim:") else {
        bail!(
            "unsupported dataset {:?}: expected sim:<scenario|file.toml>",
            args.dataset
        );
    };
    let scenario = Scenario::from_spec(&args.dataset)?;
    let load =
        |p: &PathBuf| LandmarkMap::load(p).with_context(|| format!("loading {}", p.display()));
    let options = EvalOptions {
        scenario,
        mode: args.mode,
        seed: args.seed,
        prior: args.prior.as_ref().map(load).transpose()?,
        map: args.map.as_ref().map(load).transpose()?,
    };
    let result = run(&options)?;
    if let Some(path) = &args.trajectory_out {
        std::fs::write(path, result.trajectory_tum())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.map_out {
        result.estimator.ekf().current_map().save(path)?;
    }
    let r = &result.report;
    if args.json {
        println!("{}", serde_json::to_string(r)?);
    } else {
        println!(
            "dataset {} mode {} seed {}",
            args.dataset, args.mode, args.seed
        );
        println!("  position RMSE      {:.4} m", r.position_rmse_m);
        println!("  heading RMSE       {:.4} rad", r.heading_rmse_rad);
        println!("  final position err {:.4} m", r.final_position_error_m);
        match r.landmark_rmse_m {
            Some(v) => println!(
                "  landmark RMSE      {v:.4} m over {} landmarks",
                r.landmarks_mapped
            ),
            None => println!("  landmark RMSE      - (no estimated map)"),
        }
        println!(
            "  NEES mean {:.3} (3 dof)  NIS mean {:.3} (2 dof)",
            r.nees_mean, r.nis_mean
        );
        println!(
            "  observations used {} rejected {}  steps {}  {:.3} s",
            r.observations_used, r.observations_rejected, r.steps, r.wall_s
        );
    }
    Ok(())
}
