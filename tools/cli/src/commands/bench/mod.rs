//! `kalmap bench`: figures of record, printed (not asserted).
//!
//! `pipeline`: an estimator process in a domain of its own, fed by this process acting as robot
//! and sensor: a stationary robot seeing the same `--landmarks` landmarks in every scan. It
//! measures the time from publishing a scan to receiving the estimate computed from it, and the
//! round trip of mode switches. Then the throughput of a recorded dataset replayed through all
//! processes at `--rate max` (see [`replay`]).

mod ekf;
mod estimator;
mod map;
#[allow(unsafe_code)] // sysconf, kill(2) on its own children
mod replay;
mod victoria;

use anyhow::{Context, Result, bail};
use kalmap_protocol::{Association, EstimatorMode, ModeRequest, Sighting, services};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, clap::Subcommand)]
pub enum BenchWhat {
    /// Observation → estimate latency through a running estimator process, and mode switches.
    Pipeline(PipelineArgs),
    /// Filter operations at growing map sizes, against the memory floor and the dense update.
    Ekf(ekf::EkfBenchArgs),
    /// Per-scan association time (nn, jcbb) at growing map sizes.
    Association(ekf::AssociationBenchArgs),
    /// Scan → estimate latency and memory of an estimator process holding a large map.
    Map(map::MapBenchArgs),
    /// The whole Victoria Park run offline, dense and compressed filter in turns.
    VictoriaPark(victoria::VictoriaBenchArgs),
}

#[derive(Debug, clap::Args)]
pub struct PipelineArgs {
    /// Landmarks seen in every scan.
    #[arg(long, default_value_t = 15)]
    pub landmarks: usize,
    /// Scans to time.
    #[arg(long, default_value_t = 2000)]
    pub samples: usize,
    /// Mode switches to time.
    #[arg(long, default_value_t = 50)]
    pub switches: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The MRCLAM `DatasetN` directory replayed for the throughput figure (relative to the
    /// working directory; the figure is skipped if it is missing).
    #[arg(long, default_value = "data/mrclam/Dataset6")]
    pub replay_dataset: std::path::PathBuf,
    /// Which robot of it.
    #[arg(long, default_value_t = 1)]
    pub replay_robot: u32,
    /// Skip the replay throughput figure.
    #[arg(long)]
    pub no_replay: bool,
}

#[derive(Debug, serde::Serialize)]
struct PipelineReport {
    landmarks: usize,
    samples: usize,
    latency_p50_us: f64,
    latency_p99_us: f64,
    latency_max_us: f64,
    mode_switch_p50_us: f64,
    mode_switch_p99_us: f64,
    /// Dataset seconds per wall second, replaying MRCLAM through all processes (null: skipped).
    mrclam_replay_x_realtime: Option<f64>,
    mrclam_replay_data_s: Option<f64>,
    mrclam_replay_wall_s: Option<f64>,
    /// Messages of that replay missing from the recording.
    messages_lost: Option<u64>,
    /// CPU seconds of the replay's logger, estimator, sensor and robot over the timed part.
    mrclam_replay_cpu_s: Option<ReplayCpu>,
}

#[derive(Debug, Clone, Copy, serde::Serialize)]
struct ReplayCpu {
    logger: f64,
    estimator: f64,
    sensor: f64,
    robot: f64,
}

/// The sample at fraction `p` (0..=1) of `sorted`, the nearest rank (NaN if empty); every
/// percentile and median a bench prints.
pub(crate) fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let index = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[index.min(sorted.len() - 1)]
}

/// The median of `samples`: [`percentile`] 0.5 of them sorted.
pub(crate) fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    percentile(&samples, 0.5)
}

pub fn execute(args: BenchArgs) -> Result<()> {
    match args.what {
        BenchWhat::Pipeline(a) => pipeline(a),
        BenchWhat::Ekf(a) => ekf::ekf(a),
        BenchWhat::Association(a) => ekf::association(a),
        BenchWhat::Map(a) => map::map(a),
        BenchWhat::VictoriaPark(a) => victoria::victoria_park(a),
    }
}

fn pipeline(args: PipelineArgs) -> Result<()> {
    // The latency part's estimator and domain are gone before the replay starts.
    let mut report = pipeline_latency(&args)?;
    let replay = if args.no_replay {
        None
    } else if !args.replay_dataset.is_dir() {
        eprintln!(
            "{} not found: no replay figure (run from the repository root or pass --replay-dataset)",
            args.replay_dataset.display()
        );
        None
    } else {
        Some(replay::mrclam_replay(
            &args.replay_dataset,
            args.replay_robot,
        )?)
    };
    report.mrclam_replay_x_realtime = replay.map(|r| r.x_realtime);
    report.mrclam_replay_data_s = replay.map(|r| r.data_s);
    report.mrclam_replay_wall_s = replay.map(|r| r.wall_s);
    report.messages_lost = replay.map(|r| r.messages_lost);
    report.mrclam_replay_cpu_s = replay.map(|r| ReplayCpu {
        logger: r.cpu_s[0],
        estimator: r.cpu_s[1],
        sensor: r.cpu_s[2],
        robot: r.cpu_s[3],
    });
    print(&args, &report)
}

fn pipeline_latency(args: &PipelineArgs) -> Result<PipelineReport> {
    if args.landmarks == 0 || args.landmarks > kalmap_protocol::MAX_OBSERVATIONS {
        bail!(
            "--landmarks must be 1..={}",
            kalmap_protocol::MAX_OBSERVATIONS
        );
    }
    let group = estimator::BenchEstimator::start("bench", &[])?;
    let node = &group.ports().node;
    let mut latencies = Vec::with_capacity(args.samples);
    let warmup = 20;
    for k in 0..(args.samples + warmup) as u64 {
        let observations = (0..args.landmarks).map(|i| {
            let bearing = -1.4 + 2.8 * i as f64 / args.landmarks.max(2) as f64;
            let wobble = 1e-3 * ((k * 7 + i as u64) % 11) as f64; // small, varying residuals
            Sighting {
                landmark_id: i as u32 + 1,
                range_m: 5.0 + wobble,
                bearing_rad: bearing,
                ..Sighting::default()
            }
        });
        let tick = group.tick(k, observations, Duration::from_secs(2))?;
        if k >= warmup as u64 {
            latencies.push(tick.latency_us);
        }
    }

    let client = services::mode_service(node)?
        .client_builder()
        .create()
        .context("mode client")?;
    let request_events = services::mode_request_events(node)?
        .notifier_builder()
        .create()?;
    let reply_events = services::mode_reply_events(node)?
        .listener_builder()
        .create()?;
    let mut switches = Vec::with_capacity(args.switches);
    for i in 0..args.switches {
        let mode = if i % 2 == 0 {
            EstimatorMode::Localization
        } else {
            EstimatorMode::Slam
        };
        let started = Instant::now();
        let pending = client.send_copy(ModeRequest::new(i as u64, mode, Association::Keep))?;
        let _ = request_events.notify();
        loop {
            if let Some(reply) = pending.receive()? {
                if !reply.is_accepted() {
                    bail!(
                        "mode switch refused: {}",
                        kalmap_protocol::static_str(&reply.reason)
                    );
                }
                switches.push(started.elapsed().as_secs_f64() * 1e6);
                break;
            }
            if started.elapsed() > Duration::from_secs(2) {
                bail!("no answer to mode request {i}");
            }
            reply_events.timed_wait(|_| {}, Duration::from_millis(10))?;
        }
    }
    latencies.sort_by(f64::total_cmp);
    switches.sort_by(f64::total_cmp);
    let report = PipelineReport {
        landmarks: args.landmarks,
        samples: latencies.len(),
        latency_p50_us: percentile(&latencies, 0.5),
        latency_p99_us: percentile(&latencies, 0.99),
        latency_max_us: latencies.last().copied().unwrap_or(f64::NAN),
        mode_switch_p50_us: percentile(&switches, 0.5),
        mode_switch_p99_us: percentile(&switches, 0.99),
        mrclam_replay_x_realtime: None,
        mrclam_replay_data_s: None,
        mrclam_replay_wall_s: None,
        messages_lost: None,
        mrclam_replay_cpu_s: None,
    };
    Ok(report)
}

fn print(args: &PipelineArgs, report: &PipelineReport) -> Result<()> {
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "pipeline, {} landmarks per scan, {} scans: observation → estimate p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            report.landmarks,
            report.samples,
            report.latency_p50_us,
            report.latency_p99_us,
            report.latency_max_us
        );
        println!(
            "mode switch round trip: p50 {:.1} µs, p99 {:.1} µs",
            report.mode_switch_p50_us, report.mode_switch_p99_us
        );
        if let (Some(x), Some(data_s), Some(wall_s), Some(lost)) = (
            report.mrclam_replay_x_realtime,
            report.mrclam_replay_data_s,
            report.mrclam_replay_wall_s,
            report.messages_lost,
        ) {
            println!(
                "replay {} robot {} through all processes at --rate max: {data_s:.1} s of data in {wall_s:.2} s = {x:.1}x real time, {lost} messages lost",
                args.replay_dataset.display(),
                args.replay_robot,
            );
        }
        if let Some(c) = report.mrclam_replay_cpu_s {
            println!(
                "replay CPU: logger {:.2} s, estimator {:.2} s, sensor {:.2} s, robot {:.2} s",
                c.logger, c.estimator, c.sensor, c.robot
            );
        }
    }
    Ok(())
}
