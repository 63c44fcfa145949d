//! `kalmap-robot`: drives the simulated robot, or replays a recorded dataset's controls, and
//! publishes its odometry and ground truth.

mod dataset_run;
mod outputs;
mod resume;

use anyhow::{Context, Result};
use clap::Parser;
use kalmap_node::pacing::{Pacer, Rate};
use kalmap_protocol::{GroundTruth, Odometry};
use kalmap_run_setup::DatasetRef;
use kalmap_sim::{RobotSim, Scenario};
use outputs::Outputs;
use std::process::ExitCode;
use std::time::Duration;

/// kalmap robot: publishes odometry (v, ω held until the next message) and ground truth at
/// every control tick, paced against simulation time. With a recorded dataset it replays the
/// dataset's controls as `kalmap eval` feeds them to the filter (ground truth where the
/// dataset has it, at the odometry stamps), paced against the dataset's time.
#[derive(Debug, Parser)]
#[command(
    name = "kalmap-robot", version, about,
    mut_arg("dataset_config", |a| a.help(
        "A recorded dataset's configuration file, as `kalmap eval --dataset-config` reads \
         it (the robot uses its calibration: control delay and scales). Give the sensor \
         and the estimator the same file"
    ))
)]
struct Args {
    #[command(flatten)]
    domain: kalmap_node::args::Domain,
    #[command(flatten)]
    dataset: kalmap_node::args::Dataset,
    #[command(flatten)]
    dataset_config: kalmap_node::args::DatasetConfig,
    /// MRCLAM: which robot (1..5).
    #[arg(long, default_value_t = 1)]
    robot: u32,
    /// Seed; the robot draws its noise from its own stream of it.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Real-time factor (`1`, `20`, …) or `max`: as fast as the estimator consumes, never more
    /// than `--lead-ticks` ahead of its latest estimate, so nothing is lost.
    #[arg(long, default_value = "1")]
    rate: Rate,
    /// At `--rate max`, how many ticks (datasets: median control periods) the robot may run
    /// ahead of the slowest consumer; once held back it goes on when they are within half of
    /// it (bursts of half a lead). 20 stays well inside the consumers' queues (64 estimates,
    /// 256 inputs).
    #[arg(long, default_value_t = 20)]
    lead_ticks: u64,
    /// Seconds to wait at start for the estimator and the sensor to be up.
    #[arg(long, default_value_t = 10.0)]
    wait_for_peers_s: f64,
    /// Seconds to stay up after the last tick, so the peers drain their queues.
    #[arg(long, default_value_t = 1.0)]
    linger_s: f64,
    /// Restart count (the launcher sets KALMAP_RESTART). Above 0 the robot goes on from the
    /// group's latest estimate: it re-simulates up to there without publishing, then sends
    /// the following ticks with their usual seqs.
    #[arg(long, env = "KALMAP_RESTART", default_value_t = 0)]
    restart: u32,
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
    if let Some(source) = DatasetRef::parse(&args.dataset.spec, args.robot) {
        return dataset_run::run(&args, &source);
    }
    if args.dataset_config.path.is_some() {
        anyhow::bail!(kalmap_run_setup::config_file::NOT_FOR_SIMULATION);
    }
    let scenario = Scenario::from_spec(&args.dataset.spec).context("loading the world")?;
    let node = kalmap_protocol::create_node(&args.domain.name, "robot")?;
    let outputs = Outputs::new(&node, args.rate == Rate::Max)?;
    let mut pacer = Pacer::new(
        &node,
        args.rate,
        args.lead_ticks * scenario.control_period_ns(),
    )?;

    if !pacer.wait_for_peers(&node, wait_for_peers(&args))? {
        return Ok(()); // interrupted while waiting
    }
    let resume_after_ns = if args.restart > 0 {
        resume::latest_estimate_ns(&node, Duration::from_secs(2))?
    } else {
        None
    };
    // Pacing counts simulated time from the first tick this process sends.
    let mut pace_origin_ns = scenario.epoch_ns;
    match resume_after_ns {
        Some(stamp) => {
            tracing::info!(
                after_stamp_ns = stamp,
                restart = args.restart,
                "robot resuming"
            );
            pace_origin_ns = stamp;
        }
        None if args.restart > 0 => {
            tracing::warn!("restarted but no estimate to resume from; driving from the start");
        }
        None => {}
    }
    tracing::info!(dataset = %args.dataset.spec, seed = args.seed, rate = ?args.rate, "robot driving");
    let mut ticks = 0u64;
    for tick in RobotSim::new(&scenario, args.seed) {
        if resume_after_ns.is_some_and(|s| tick.stamp_ns <= s) {
            continue; // already consumed before the restart
        }
        let sim_elapsed_ns = tick.stamp_ns - pace_origin_ns;
        if !pacer.pace_with(&node, sim_elapsed_ns, tick.stamp_ns, &mut || {
            outputs.notify_pending()
        })? {
            tracing::info!(ticks, "robot stopping on request");
            return Ok(());
        }
        outputs.truth(GroundTruth {
            stamp_ns: tick.stamp_ns,
            seq: tick.index,
            x_m: tick.truth[0],
            y_m: tick.truth[1],
            theta_rad: tick.truth[2],
        })?;
        outputs.odometry(Odometry {
            stamp_ns: tick.stamp_ns,
            seq: tick.index,
            v_mps: tick.odometry[0],
            omega_radps: tick.odometry[1],
            model: kalmap_protocol::ControlKind::Unicycle.as_u32(),
            ..Odometry::default()
        })?;
        ticks += 1;
    }
    outputs.notify_pending();
    tracing::info!(ticks, loggers = pacer.loggers_seen(), "scenario finished");
    linger(&node, &args);
    Ok(())
}

fn wait_for_peers(args: &Args) -> Duration {
    Duration::from_secs_f64(args.wait_for_peers_s.max(0.0))
}

/// Stays up so the sensor and estimator can drain; leaves early on a signal.
fn linger(node: &iceoryx2::prelude::Node<kalmap_protocol::Ipc>, args: &Args) {
    let _ = node.wait(Duration::from_secs_f64(args.linger_s.max(0.0)));
}
