//! `kalmap-logger`: record every kalmap topic of a domain into an MCAP file.

mod capture;
mod world;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use clap::Parser;
use kalmap_protocol::create_node;
use kalmap_recording::recorder::DATASET_CONFIG_KEY;
use kalmap_recording::viz::{Visualizer, VizConfig};
use kalmap_recording::{FlushPolicy, Recorder};

/// Record all kalmap topics (odometry, ground truth, scans, estimates, full state) of a
/// domain into an MCAP file: JSON messages with JSON Schemas, one channel per topic
/// (`/kalmap/odometry`, ...), log_time = publish_time = the message's stamp_ns.
///
/// Start it at any time: it picks up the latest sample of every topic (history 1), then
/// records live data. Stop it with SIGINT or SIGTERM: the file is finished (seq-gap
/// metadata, summary, indexes) and it exits 0.
///
/// Flush policy: messages are written in zstd chunks; a chunk is closed and handed to the
/// OS every --flush-messages messages, every --flush-ms milliseconds or every --flush-bytes
/// bytes, whichever is first, so a `kill -9` loses at most that much (the rest is readable
/// without a summary).
///
/// An estimate carries its `landmarks` only when they differ (bit for bit) from the previous
/// recorded estimate's: one without them has the map of the estimate before it, and
/// `kalmap_recording::read` restores it (predictions repeat the map; with hundreds of landmarks
/// it is nearly all of the message).
///
/// Visualization channels for Foxglove/Lichtblick (`/tf`, `/kalmap/viz/*`, Foxglove's
/// well-known schemas) are derived from the estimates and ground truth; the true landmarks
/// come from `--dataset`, the same flag the other processes take. The map scene and the
/// paths are sent less often as they grow (the --viz-* flags).
#[derive(Debug, Parser)]
#[command(
    version,
    mut_arg("domain", |a| a.help(
        "Isolation domain (iceoryx2 prefix + root path) of the process group"
    )),
    mut_arg("dataset", |a| a.help(
        "The world (`sim:<scenario>`, as for the other processes) for the true landmarks \
         and the run metadata; `none` (or recorded data) draws no true landmarks"
    )),
    mut_arg("dataset_config", |a| a.help(
        "The `--dataset-config` file the group's robot, sensor and estimator run with: \
         its text is recorded in the run metadata (`dataset_config`), so `kalmap eval \
         --dataset mcap:` re-estimates with it"
    ))
)]
struct Args {
    #[command(flatten)]
    domain: kalmap_node::args::Domain,

    /// Output file (parent directories are created).
    #[arg(long, short)]
    out: PathBuf,

    /// Close a chunk after this many messages.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..))]
    flush_messages: u64,

    /// Close a chunk after this much wall time (ms) if anything is pending.
    #[arg(long, default_value_t = 1000)]
    flush_ms: u64,

    #[command(flatten)]
    dataset: kalmap_node::args::Dataset,

    /// The group's seed, recorded in the run metadata.
    #[arg(long, default_value_t = 1)]
    seed: u64,

    /// Extra run metadata (`KEY=VALUE`, repeatable), e.g. the mode or launch config.
    #[arg(long = "meta", value_parser = parse_key_value)]
    meta: Vec<(String, String)>,
    #[command(flatten)]
    dataset_config: kalmap_node::args::DatasetConfig,

    /// Sim time (ms) between two map scenes on `/kalmap/viz/map`.
    #[arg(long, default_value_t = 200)]
    viz_scene_ms: u64,

    /// Sim time (ms) between two path messages (each holds the whole decimated path).
    #[arg(long, default_value_t = 1000)]
    viz_path_ms: u64,

    /// Sim time (µs) per landmark between two map scenes, when that is longer than
    /// --viz-scene-ms: bounds the landmarks written per second (500 landmarks: every 5 s).
    #[arg(long, default_value_t = 10_000)]
    viz_scene_us_per_landmark: u64,

    /// Sim time (µs) per path pose between two path messages, when that is longer than
    /// --viz-path-ms: keeps a long path's file growth linear (10 000 poses: every 20 s).
    #[arg(long, default_value_t = 2_000)]
    viz_path_us_per_pose: u64,

    /// Close a chunk after this many bytes of uncompressed messages.
    #[arg(long, default_value_t = mcap::WriteOptions::DEFAULT_CHUNK_SIZE)]
    flush_bytes: u64,

    /// Interval wakeup (ms) that picks up history samples and applies the time flush.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
    poll_ms: u64,
}

fn parse_key_value(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .ok_or_else(|| format!("{s:?} is not KEY=VALUE"))
}

fn main() -> ExitCode {
    kalmap_node::logging::init("info");
    // One line with the whole cause chain, as the other kalmap processes report a failure.
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    let node = create_node(&args.domain.name, "kalmap-logger").context("creating the node")?;
    let world = world::load(&args.dataset.spec, args.seed)
        .with_context(|| format!("loading the world of {}", args.dataset.spec))?;
    let mut run_meta = BTreeMap::from([
        ("domain".to_owned(), args.domain.name.clone()),
        ("pid".to_owned(), std::process::id().to_string()),
        (
            "logger_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        (
            "wall_start_unix_ns".to_owned(),
            SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_nanos().to_string())
                .unwrap_or_default(),
        ),
    ]);
    run_meta.extend(world.metadata);
    run_meta.extend(args.meta.iter().cloned());
    if let Some(path) = &args.dataset_config.path {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading --dataset-config {}", path.display()))?;
        run_meta.insert(DATASET_CONFIG_KEY.to_owned(), text);
    }
    let mut visualizer = Visualizer::new(VizConfig {
        scene_period_ns: args.viz_scene_ms.saturating_mul(1_000_000),
        path_period_ns: args.viz_path_ms.saturating_mul(1_000_000),
        scene_ns_per_landmark: args.viz_scene_us_per_landmark.saturating_mul(1_000),
        path_ns_per_pose: args.viz_path_us_per_pose.saturating_mul(1_000),
        truth_landmarks: world.landmarks,
        ..VizConfig::default()
    });
    let policy = FlushPolicy {
        every_messages: args.flush_messages,
        every: Duration::from_millis(args.flush_ms),
        chunk_bytes: args.flush_bytes,
    };
    let mut rec = Recorder::create(&args.out, policy, run_meta)
        .with_context(|| format!("opening {}", args.out.display()))?;

    let out = args.out.display().to_string();
    let reason = capture::run(
        &node,
        &mut rec,
        &mut visualizer,
        Duration::from_millis(args.poll_ms),
        || {
            tracing::info!(domain = %args.domain.name, out = %out, "recording");
        },
    );
    // Finish the file even when capture failed: everything recorded so far stays readable.
    let counts = rec.finish().context("finishing the MCAP file")?;
    let reason = reason.context("capture")?;
    for (topic, c) in &counts {
        tracing::info!(
            topic,
            messages = c.messages,
            missing = c.missing,
            resets = c.resets,
            "recorded"
        );
    }
    tracing::info!(?reason, out = %out, "stopped, file finished");
    Ok(())
}
