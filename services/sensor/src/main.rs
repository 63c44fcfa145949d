//! `kalmap-sensor`: the simulated range-bearing sensor. It answers every ground-truth tick with
//! a scan: the visible landmarks when a scan is due, an empty scan otherwise. The empty scans
//! carry no measurement; they tell the estimator how far the sensor's time has advanced, which
//! is what lets it order odometry and scans exactly.
//!
//! With a recorded dataset it answers every odometry message instead, with the dataset's
//! scans up to its stamp (see `kalmap_run_setup::replay`).

mod dataset_run;
mod scan_out;

use anyhow::{Context, Result};
use clap::Parser;
use iceoryx2::prelude::*;
use kalmap_protocol::{Sighting, services};
use kalmap_sim::{Scenario, SensorSim};
use nalgebra::Vector3;
use std::process::ExitCode;
use std::time::Duration;

/// kalmap simulated sensor: range and bearing to the landmarks in range and field of view, with
/// their true ids, seeded noise, at the scenario's scan period. With a recorded dataset: the
/// dataset's scans, each sent once the robot's odometry has reached its stamp.
#[derive(Debug, Parser)]
#[command(
    name = "kalmap-sensor", version, about,
    mut_arg("dataset", |a| a.help(
        "The world: `sim:<scenario>`, `sim:<file.toml>`, or a recorded dataset, \
         `mrclam:<DatasetN dir>` (with `--robot`) or `victoria-park:<dir>` (the same as \
         the robot's)"
    )),
    mut_arg("dataset_config", |a| a.help(
        "A recorded dataset's configuration file, as `kalmap eval --dataset-config` reads \
         it (the sensor uses its calibration: measurement delay, range distortion, \
         errata; the flags above override it). Give the robot and the estimator the same \
         file"
    ))
)]
struct Args {
    #[command(flatten)]
    domain: kalmap_node::args::Domain,
    #[command(flatten)]
    dataset: kalmap_node::args::Dataset,
    /// MRCLAM: which robot (1..5).
    #[arg(long, default_value_t = 1)]
    robot: u32,
    /// Seed; the sensor draws its noise from its own stream of it.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Report no landmark ids (for `--association nn|jcbb` estimators): simulated ids, or a
    /// dataset's (MRCLAM barcodes). The ids still travel in each observation's `truth_id`, so
    /// the estimator can score its association; they are never used to estimate.
    #[arg(long)]
    hide_ids: bool,
    /// MRCLAM: publish the ranges corrected for the cameras' radial distortion, as `kalmap eval
    /// --range-distortion` reads them: `fitted` (the default), `none` or `D0,D2` (a sighting at
    /// bearing b reports (1 + D0 + D2·b²) × the true range).
    #[arg(long, value_name = "none|fitted|D0,D2", allow_hyphen_values = true)]
    range_distortion: Option<String>,
    /// MRCLAM: publish the sightings exactly as the files have them, as `kalmap eval
    /// --as-published` reads them (by default the known errata, Dataset1's swapped subjects
    /// 11 and 17, are corrected).
    #[arg(long)]
    as_published: bool,
    #[command(flatten)]
    dataset_config: kalmap_node::args::DatasetConfig,
}

fn main() -> ExitCode {
    kalmap_node::logging::init("info");
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<()> {
    let source = kalmap_run_setup::DatasetRef::parse(&args.dataset.spec, args.robot);
    let range_distortion = args
        .range_distortion
        .as_deref()
        .map(kalmap_datasets::mrclam::parse_range_distortion)
        .transpose()
        .context("--range-distortion")?;
    let mrclam = matches!(source, Some(kalmap_run_setup::DatasetRef::Mrclam { .. }));
    if range_distortion.is_some() && !mrclam {
        anyhow::bail!(
            "--range-distortion corrects MRCLAM's cameras; {} has none",
            args.dataset.spec
        );
    }
    if args.as_published && !mrclam {
        anyhow::bail!(
            "--as-published reads MRCLAM's files; {} is not one",
            args.dataset.spec
        );
    }
    if let Some(source) = source {
        let options = kalmap_run_setup::LoadOptions {
            config: kalmap_run_setup::ConfigSource::file(args.dataset_config.path.as_deref()),
            range_distortion,
            as_published: args.as_published,
        };
        return dataset_run::run(&args, &source, &options);
    }
    if args.dataset_config.path.is_some() {
        anyhow::bail!(kalmap_run_setup::config_file::NOT_FOR_SIMULATION);
    }
    let mut scenario = Scenario::from_spec(&args.dataset.spec).context("loading the world")?;
    scenario.sensor.hide_ids |= args.hide_ids;
    let mut sensor = SensorSim::new(
        scenario.world()?,
        scenario.sensor,
        scenario.epoch_ns,
        args.seed,
    );
    let node = kalmap_protocol::create_node(&args.domain.name, "sensor")?;
    // Subscribe before publishing: the robot waits for our publisher as the sign we listen.
    let truth = services::ground_truth_service(&node)?
        .subscriber_builder()
        // The newest sample only: the history is for resuming estimators.
        .history_request(1)
        .create()
        .context("truth subscriber")?;
    let truth_listener = services::ground_truth_events(&node)?
        .listener_builder()
        .create()
        .context("truth listener")?;
    let mut out = scan_out::ScanOut::new(&node)?;
    let mut last_stamp: Option<u64> = None;
    tracing::info!(dataset = %args.dataset.spec, seed = args.seed, "sensor up");

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .context("waitset")?;
    let truth_guard = waitset
        .attach_notification(&truth_listener)
        .context("attach truth")?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(100))
        .context("attach interval")?;
    let result = kalmap_protocol::event_loop::run_until_error(&waitset, |id| -> Result<()> {
        if id.has_event_from(&truth_guard) {
            let _ = truth_listener.try_wait(|_| {});
        }
        while let Some(gt) = truth.receive().context("receiving truth")? {
            let pose = Vector3::new(gt.x_m, gt.y_m, gt.theta_rad);
            if !pose.iter().all(|v| v.is_finite()) || last_stamp.is_some_and(|s| gt.stamp_ns <= s) {
                tracing::warn!(
                    seq = gt.seq,
                    "ignored ground truth that is non-finite or not newer"
                );
                continue;
            }
            last_stamp = Some(gt.stamp_ns);
            let observations = sensor.observe(gt.stamp_ns, &pose).unwrap_or_default();
            let observations: Vec<Sighting> = observations
                .iter()
                .map(|o| Sighting {
                    landmark_id: o.landmark_id,
                    truth_id: Sighting::truth_code(o.true_id),
                    range_m: o.range_m,
                    bearing_rad: o.bearing_rad,
                })
                .collect();
            out.send(gt.stamp_ns, &observations)?;
            out.notify();
        }
        Ok(())
    })?
    .context("waitset")?;
    tracing::info!(?result, scans = out.sent, "sensor stopping");
    Ok(())
}
