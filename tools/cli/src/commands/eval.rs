//! `kalmap eval`: offline run over a dataset, scored against ground truth.

mod dataset;
mod figure;
mod recording;

use anyhow::{Context, Result, bail};
use kalmap_cli::sim_eval::{EvalOptions, run};
use kalmap_ekf::{AssociationMethod, LandmarkMap, Linearisation, Mode};
use kalmap_sim::Scenario;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(
    mut_arg("dataset", |a| a.help(
        "The data to run on: `sim:<scenario>` (loop, kidnap, open-path, figure-eight, \
         bailey-<map>), `sim:<file.toml>`, `mrclam:<DatasetN dir>`, \
         `victoria-park:<rfs_slam_processed dir>`, or `mcap:<FILE.mcap>`: re-estimate \
         from a recording's inputs and compare with its estimates (world, seed, robot \
         from its metadata; mode and association from its first estimate)"
    )),
    mut_arg("dataset_config", |a| a.help(
        "MRCLAM and Victoria Park: a TOML file overriding some of the dataset's \
         documented defaults (sensor and odometry noise, calibration, update, σ of the \
         first pose; `--print-config` prints every key, in the format this reads). A key \
         it leaves out keeps its default; an unknown key or a value out of range is an \
         error. `--linearisation`, `--covariance`, `--range-distortion` and \
         `--as-published` override it. The group's processes take the same flag; with \
         `mcap:`, a file instead of the one the logger recorded (by default a recording \
         re-estimates with its own)"
    ))
)]
pub struct EvalArgs {
    #[command(flatten)]
    pub dataset: kalmap_node::args::Dataset,
    /// localization, slam or prior-slam.
    #[arg(long, default_value = "slam")]
    pub mode: Mode,
    /// Seed of the simulation (robot, sensor, priors and map noise streams derive from it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Prior file for prior-slam (`id x y var_xx var_xy var_yy`, or MRCLAM's
    /// Landmark_Groundtruth.dat). Default: the scenario's priors. Only with --mode prior-slam.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// Map file for localization (same format). Default: the scenario's surveyed map. Only
    /// with --mode localization.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Write the estimated trajectory in TUM format (`t x y z qx qy qz qw`). On a dataset: one
    /// pose per distinct odometry stamp from the run's start on (MRCLAM: 0.2 s after the
    /// first record, when the first command takes effect; see the README's Real data).
    #[arg(long)]
    pub trajectory_out: Option<PathBuf>,
    /// Write the final map in the map file format.
    #[arg(long)]
    pub map_out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// MRCLAM: which robot (1..5).
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// prior-slam on a dataset: give priors only to these landmark ids (from `--prior`, default
    /// the dataset's landmark ground truth). Only with --mode prior-slam.
    #[arg(long, value_delimiter = ',')]
    pub prior_subset: Option<Vec<u32>>,
    /// Datasets: write the map figure (estimated path with the robot's 95 % ellipses, final map
    /// with 95 % ellipses, ground truth or GPS, true landmarks) as SVG.
    #[arg(long)]
    pub figure_out: Option<PathBuf>,
    /// Data association: MRCLAM `known` (barcodes) or `nn`/`jcbb` with the barcodes hidden
    /// (scored against them); Victoria Park `nn` (its detections carry no ids).
    #[arg(long, default_value = "known")]
    pub association: String,
    /// Where the Jacobians are evaluated in slam and prior-slam: `current` (the plain EKF),
    /// `first-estimates` (FEJ) or `observability-constrained` (OC-EKF); both of the latter keep
    /// the global heading unobservable, see the README's MRCLAM section (with iterated updates
    /// FEJ keeps only its propagation, the OC-EKF also projects every iterate's Jacobian).
    /// Default: `observability-constrained` on MRCLAM, `first-estimates` on Victoria Park, a
    /// scenario's `linearisation` in a simulation, else `current`.
    #[arg(long)]
    pub linearisation: Option<Linearisation>,
    /// MRCLAM: correct the cameras' radial range distortion, a sighting at bearing b reporting
    /// (1 + D0 + D2·b²) × the true range: `fitted` (the default: 0.033,−0.4606, fitted on
    /// Dataset6 at the Vicon poses), `none` or `D0,D2`. See the README's MRCLAM section.
    #[arg(long, value_name = "none|fitted|D0,D2", allow_hyphen_values = true)]
    pub range_distortion: Option<String>,
    /// MRCLAM: read the files exactly as published. By default the reader corrects the known
    /// errata of a copy it recognises by content (Dataset1 in `data/`: landmark subjects 11
    /// and 17 swapped between Barcodes.dat and Landmark_Groundtruth.dat) and the report lists
    /// them under `errata_fixed`.
    #[arg(long)]
    pub as_published: bool,
    /// A recorded dataset: kidnap the filter, an injected fault to test recovery.
    /// `AFTER_S,DX_M,DY_M,DTHETA_RAD`: that many seconds into the run the pose estimate is
    /// moved by (dx, dy, dθ) in the map frame, its covariance left as it is (`300,2,0,1.5708`:
    /// 2 m and 90° at 300 s). The report's `recoveries` and `health_time` show what followed.
    #[arg(
        long,
        value_name = "AFTER_S,DX_M,DY_M,DTHETA_RAD",
        allow_hyphen_values = true
    )]
    pub kidnap: Option<kalmap_cli::dataset::Kidnap>,
    #[command(flatten)]
    pub dataset_config: kalmap_node::args::DatasetConfig,
    /// MRCLAM and Victoria Park: print the configuration this run would use (the defaults, the
    /// --dataset-config file and the flags over them) as TOML, and exit without running.
    #[arg(long)]
    pub print_config: bool,
    /// How slam updates P. `dense` updates all of it at every scan; `compressed` runs
    /// the compressed EKF (Guivant & Nebot), which keeps only the pose and the landmarks seen
    /// lately current and brings the rest up to date in one product every few hundred updates:
    /// the same estimate in exact arithmetic (it differs in rounding). Default: `compressed` on
    /// Victoria Park, `dense` on MRCLAM, a scenario's `covariance` (else `dense`) in a
    /// simulation; for `mcap:`, the recorded world's (say it if the group ran the other one, as
    /// for `--linearisation`).
    #[arg(long)]
    pub covariance: Option<kalmap_ekf::CovarianceForm>,
    /// Simulation: mean false detections per scan (Poisson), overriding the scenario's.
    #[arg(long)]
    pub clutter: Option<f64>,
    /// Simulation: probability a visible landmark is missed in a scan.
    #[arg(long)]
    pub missed: Option<f64>,
    /// Simulation: the sensor reports no landmark ids (use with --association nn or jcbb).
    #[arg(long)]
    pub hide_ids: bool,
}

/// Refuses `--map`, `--prior` and `--prior-subset` where nothing would read them, instead of
/// ignoring them (a recording is re-estimated in its recorded mode with its world's maps).
fn check_mode_files(args: &EvalArgs) -> Result<()> {
    let recording = args.dataset.spec.starts_with("mcap:");
    let priors = args.prior.is_some() || args.prior_subset.is_some();
    if priors && (recording || args.mode != Mode::PriorSlam) {
        bail!(
            "--prior and --prior-subset give prior-slam its priors: use them with --mode \
             prior-slam{}",
            if recording {
                " on a dataset, not a recording"
            } else {
                ""
            }
        );
    }
    if args.map.is_some() && (recording || args.mode != Mode::Localization) {
        bail!(
            "--map is the known map of localization: use it with --mode localization{}",
            if recording {
                " on a dataset, not a recording"
            } else {
                ""
            }
        );
    }
    Ok(())
}

pub fn execute(args: EvalArgs) -> Result<()> {
    check_mode_files(&args)?;
    if args.dataset.spec.strip_prefix("sim:").is_none() {
        return dataset::execute(&args);
    }
    if args.range_distortion.is_some() {
        bail!("--range-distortion corrects MRCLAM's cameras; a simulation has none");
    }
    if args.as_published {
        bail!("--as-published reads MRCLAM's files; a simulation has none");
    }
    if args.dataset_config.path.is_some() || args.print_config {
        bail!(
            "--dataset-config and --print-config configure a recorded dataset; a simulation is \
             configured by its scenario (sim:<file.toml>, see the README's simulated worlds)"
        );
    }
    let mut scenario = Scenario::from_spec(&args.dataset.spec)?;
    if let Some(c) = args.clutter {
        scenario.sensor.clutter_per_scan = c;
    }
    if let Some(m) = args.missed {
        scenario.sensor.miss_probability = m;
    }
    scenario.sensor.hide_ids |= args.hide_ids;
    if let Some(linearisation) = args.linearisation {
        scenario.linearisation = linearisation;
    }
    if let Some(covariance) = args.covariance {
        scenario.covariance = covariance;
    }
    scenario.validate()?;
    let method: AssociationMethod = args.association.parse()?;
    let load =
        |p: &PathBuf| LandmarkMap::load(p).with_context(|| format!("loading {}", p.display()));
    let association = scenario.association_config(method);
    let options = EvalOptions {
        scenario,
        mode: args.mode,
        seed: args.seed,
        prior: args.prior.as_ref().map(load).transpose()?,
        map: args.map.as_ref().map(load).transpose()?,
        association,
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
            args.dataset.spec, args.mode, args.seed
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
