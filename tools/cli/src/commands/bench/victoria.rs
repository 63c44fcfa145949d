//! `kalmap bench victoria-park`: the whole Victoria Park run in slam with nn association,
//! offline, with the dense and the compressed filter taking turns (so both see the same
//! machine), and how far apart their estimates end.

use anyhow::{Context, Result, bail};
use kalmap_cli::dataset::{self, victoria_park};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct VictoriaBenchArgs {
    /// The `rfs_slam_processed` directory.
    #[arg(long, default_value = "data/victoria_park/rfs_slam_processed")]
    pub dir: PathBuf,
    /// Runs of each filter.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Minimum, median and maximum of a filter's `wall_s` (the filter's time, the files read before).
#[derive(Debug, serde::Serialize)]
struct WallSeconds {
    min: f64,
    median: f64,
    max: f64,
}

impl WallSeconds {
    fn of(mut runs: Vec<f64>) -> Self {
        runs.sort_by(f64::total_cmp);
        Self {
            min: runs[0],
            median: super::percentile(&runs, 0.5),
            max: runs[runs.len() - 1],
        }
    }
}

#[derive(Debug, serde::Serialize)]
struct VictoriaReport {
    runs: usize,
    dense_wall_s: WallSeconds,
    compressed_wall_s: WallSeconds,
    /// The compressed filter's global updates over the run.
    global_updates: u64,
    landmarks_mapped: usize,
    /// Largest distance between the two filters' poses (over every record stamp) and
    /// landmarks (the final maps), metres.
    max_pose_difference_m: f64,
    max_landmark_difference_m: f64,
    gps_rmse_m: Option<f64>,
}

pub fn victoria_park(args: VictoriaBenchArgs) -> Result<()> {
    if args.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let compressed = victoria_park::VictoriaConfig::default();
    let dense = victoria_park::VictoriaConfig {
        compressed: false,
        ..compressed
    };
    let data = victoria_park::load(&args.dir, &compressed)
        .with_context(|| format!("reading {}", args.dir.display()))?;
    let mut times = [Vec::new(), Vec::new()];
    let mut last = [None, None];
    for _ in 0..args.runs {
        for (k, config) in [dense, compressed].iter().enumerate() {
            let run = dataset::run(&data.spec, victoria_park::setup(&data, config))?;
            times[k].push(run.wall_s);
            last[k] = Some(run);
        }
    }
    let [Some(d), Some(c)] = last else {
        unreachable!("at least one run of each")
    };
    let max_pose_difference_m = d.largest_position_difference_m(&c);
    let (dm, cm) = (
        d.estimator.ekf().current_map(),
        c.estimator.ekf().current_map(),
    );
    let max_landmark_difference_m = if dm.len() == cm.len() {
        dm.iter()
            .zip(cm.iter())
            .map(|(a, b)| (a.position_m - b.position_m).norm())
            .fold(0.0, f64::max)
    } else {
        f64::INFINITY
    };
    let [dense_times, compressed_times] = times;
    let report = VictoriaReport {
        runs: args.runs,
        dense_wall_s: WallSeconds::of(dense_times),
        compressed_wall_s: WallSeconds::of(compressed_times),
        global_updates: c.estimator.ekf().global_updates(),
        landmarks_mapped: cm.len(),
        max_pose_difference_m,
        max_landmark_difference_m,
        gps_rmse_m: dataset::report::score(&data.spec, &c).gps_rmse_m,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    let row = |name: &str, w: &WallSeconds| {
        println!(
            "  {name:<11} wall {:.3} / {:.3} / {:.3} s (min / median / max of {})",
            w.min, w.median, w.max, report.runs
        );
    };
    println!("Victoria Park, slam with nn association, offline");
    row("dense", &report.dense_wall_s);
    row("compressed", &report.compressed_wall_s);
    println!(
        "  compressed: {} global updates; {} landmarks; the two differ by at most {:.1e} m (poses), {:.1e} m (landmarks)",
        report.global_updates,
        report.landmarks_mapped,
        report.max_pose_difference_m,
        report.max_landmark_difference_m
    );
    Ok(())
}
