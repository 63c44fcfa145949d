//! `kalmap bench map`: an estimator process holding a large map, fed by this process acting as
//! robot and sensor. It builds the map (`--map-landmarks`, 20 new landmarks per scan from a
//! stationary robot), then times scan → estimate with `--observations` known landmarks per scan,
//! and reports the estimator's resident memory and the domain's shared-memory files.

use super::median;
use anyhow::{Context, Result, bail};
use kalmap_protocol::Sighting;
use std::os::unix::fs::MetadataExt;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct MapBenchArgs {
    /// Landmarks in the estimator's map before timing starts.
    #[arg(long, default_value_t = 1000)]
    pub map_landmarks: usize,
    /// Known landmarks observed in every timed scan.
    #[arg(long, default_value_t = 15)]
    pub observations: usize,
    /// Scans to time.
    #[arg(long, default_value_t = 100)]
    pub samples: usize,
    /// The estimator's `--state-every` (full state published every N-th estimate).
    #[arg(long, default_value_t = 10)]
    pub state_every: u64,
    /// The estimator's `--covariance`: `dense` (the simulated world's default) or `compressed`.
    #[arg(long, default_value = "dense")]
    pub covariance: kalmap_ekf::CovarianceForm,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, serde::Serialize)]
struct MapReport {
    map_landmarks: usize,
    observations: usize,
    samples: usize,
    state_every: u64,
    covariance: String,
    latency_p50_us: f64,
    latency_p99_us: f64,
    latency_max_us: f64,
    /// Medians of the timed scans sent right after an estimate that was (was not) followed by
    /// a full state publication (every `state_every`-th estimate): the estimator writes the
    /// state after sending the estimate, so the next scan waits for it, and the difference is
    /// what one state publication costs the pipeline.
    latency_with_state_p50_us: f64,
    latency_without_state_p50_us: f64,
    /// From `/proc/<estimator>/status` after the timed scans.
    estimator_rss_mib: f64,
    estimator_rss_peak_mib: f64,
    estimator_rss_anon_mib: f64,
    estimator_rss_shmem_mib: f64,
    /// The domain's files in /dev/shm: apparent size (what the segments reserve) and blocks
    /// in use (tmpfs pages actually written).
    shm_files: usize,
    shm_apparent_mib: f64,
    shm_used_mib: f64,
    /// The largest file (the state publisher's data segment).
    shm_largest_apparent_mib: f64,
    shm_largest_used_mib: f64,
}

/// Kills and reaps the estimator and removes the domain, whatever happens.
const MIB: f64 = 1024.0 * 1024.0;

/// `VmRSS`, `VmHWM`, `RssAnon`, `RssShmem` of a process, MiB.
fn memory_of(pid: u32) -> Result<[f64; 4]> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .with_context(|| format!("reading /proc/{pid}/status"))?;
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    Ok([
        field("VmRSS:"),
        field("VmHWM:"),
        field("RssAnon:"),
        field("RssShmem:"),
    ])
}

/// (files, apparent MiB, used MiB, largest apparent MiB, largest used MiB) of the domain's shm;
/// files of at least 1 MiB are listed on stderr when `list` is set.
fn shm_of(domain: &str, list: bool) -> Result<(usize, f64, f64, f64, f64)> {
    let prefix = kalmap_protocol::domain_prefix(domain)?;
    let mut out = (0, 0.0, 0.0, 0.0, 0.0);
    for entry in std::fs::read_dir("/dev/shm")?.flatten() {
        if !entry.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let Ok(meta) = entry.metadata() else { continue };
        let (apparent, used) = (meta.size() as f64 / MIB, (meta.blocks() * 512) as f64 / MIB);
        if list && apparent >= 1.0 {
            eprintln!(
                "  {}: {apparent:.1} MiB reserved, {used:.1} MiB written",
                entry.file_name().to_string_lossy()
            );
        }
        out.0 += 1;
        out.1 += apparent;
        out.2 += used;
        if apparent > out.3 {
            (out.3, out.4) = (apparent, used);
        }
    }
    Ok(out)
}

/// Where landmark `k` (0-based) is seen from the robot at the origin: 50 ranges × 40 bearings.
fn sighting(k: usize, wobble: f64) -> Sighting {
    Sighting {
        landmark_id: k as u32 + 1,
        range_m: 2.0 + 0.12 * (k % 50) as f64 + wobble,
        bearing_rad: -1.4 + 0.07 * ((k / 50) % 40) as f64 + 0.001 * (k / 2000) as f64,
        ..Sighting::default()
    }
}

pub fn map(args: MapBenchArgs) -> Result<()> {
    if args.observations == 0 || args.observations > kalmap_protocol::MAX_OBSERVATIONS {
        bail!(
            "--observations must be 1..={}",
            kalmap_protocol::MAX_OBSERVATIONS
        );
    }
    if args.map_landmarks < args.observations || args.map_landmarks > kalmap_protocol::MAX_LANDMARKS
    {
        bail!(
            "--map-landmarks must be --observations..={}",
            kalmap_protocol::MAX_LANDMARKS
        );
    }
    let state_every = args.state_every.to_string();
    let covariance = args.covariance.to_string();
    let group = super::estimator::BenchEstimator::start(
        "benchmap",
        &["--state-every", &state_every, "--covariance", &covariance],
    )?;
    let domain = group.domain.clone();
    let mut k = 0u64;
    // Sends one scan and waits for its estimate; returns the latency, the map size and the
    // estimate's seq.
    let mut step = |observations: &mut dyn Iterator<Item = Sighting>| -> Result<(f64, u64, u64)> {
        let tick = group.tick(k, observations, Duration::from_secs(30))?;
        k += 1;
        Ok((tick.latency_us, tick.landmarks_total, tick.seq))
    };

    for first in (0..args.map_landmarks).step_by(20) {
        let last = (first + 20).min(args.map_landmarks);
        step(&mut (first..last).map(|i| sighting(i, 0.0)))?;
    }
    let mut latencies = Vec::with_capacity(args.samples);
    let (mut with_state, mut without_state) = (Vec::new(), Vec::new());
    let mut mapped = 0;
    for s in 0..args.samples {
        let start = s * 37;
        let mut seen = (0..args.observations).map(|i| {
            let id = (start + i * 61) % args.map_landmarks;
            sighting(id, 1e-3 * ((s * 7 + i) % 11) as f64)
        });
        let (latency, landmarks, seq) = step(&mut seen)?;
        latencies.push(latency);
        if seq
            .checked_sub(1)
            .is_some_and(|previous| previous.is_multiple_of(args.state_every.max(1)))
        {
            with_state.push(latency);
        } else {
            without_state.push(latency);
        }
        mapped = landmarks;
    }
    if mapped as usize != args.map_landmarks {
        bail!(
            "the estimator holds {mapped} landmarks, not {}",
            args.map_landmarks
        );
    }
    let [rss, peak, anon, shmem] = memory_of(group.pid())?;
    let (files, apparent, used, largest, largest_used) = shm_of(&domain, !args.json)?;
    let latency_with_state_p50_us = median(with_state);
    let latency_without_state_p50_us = median(without_state);
    latencies.sort_by(f64::total_cmp);
    let pct = |p: f64| super::percentile(&latencies, p);
    let report = MapReport {
        map_landmarks: args.map_landmarks,
        observations: args.observations,
        samples: latencies.len(),
        state_every: args.state_every,
        covariance: covariance.clone(),
        latency_p50_us: pct(0.5),
        latency_p99_us: pct(0.99),
        latency_max_us: pct(1.0),
        latency_with_state_p50_us,
        latency_without_state_p50_us,
        estimator_rss_mib: rss,
        estimator_rss_peak_mib: peak,
        estimator_rss_anon_mib: anon,
        estimator_rss_shmem_mib: shmem,
        shm_files: files,
        shm_apparent_mib: apparent,
        shm_used_mib: used,
        shm_largest_apparent_mib: largest,
        shm_largest_used_mib: largest_used,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "map of {} landmarks ({} covariance), {} observations per scan, {} scans: scan → estimate p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
            report.map_landmarks,
            report.covariance,
            report.observations,
            report.samples,
            report.latency_p50_us,
            report.latency_p99_us,
            report.latency_max_us
        );
        println!(
            "p50 of the scans followed by a full state publication {:.0} µs, of the others {:.0} µs",
            report.latency_with_state_p50_us, report.latency_without_state_p50_us
        );
        println!(
            "estimator RSS {rss:.0} MiB (peak {peak:.0}, anonymous {anon:.0}, shared {shmem:.0}); \
             /dev/shm: {files} files, {apparent:.0} MiB reserved, {used:.0} MiB written \
             (largest {largest:.0} MiB reserved, {largest_used:.0} MiB written)"
        );
    }
    Ok(())
}
