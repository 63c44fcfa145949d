//! `kalmap eval --dataset mcap:FILE.mcap`: re-estimate offline from a recording and compare
//! with the estimates it holds.

use super::EvalArgs;
use anyhow::{Context, Result, bail};
use kalmap_cli::dataset::mcap;
use std::path::Path;
use std::time::Instant;

/// The JSON report of a re-estimation.
#[derive(Debug, serde::Serialize)]
struct RecordingReport {
    dataset: String,
    /// Estimates re-computed (one per recorded scan).
    estimates: usize,
    recorded_estimates: usize,
    /// Re-computed estimates equal to the recorded one at the same position, bit for bit
    /// (stamp, pose and covariance).
    bit_exact: usize,
    /// Largest position difference to the recorded estimates, m.
    max_position_difference_m: f64,
    /// Against the recorded ground truth at the estimate stamps (null without ground truth).
    position_rmse_m: Option<f64>,
    /// The dataset configuration re-estimated with: `defaults`, `recorded` (the file the
    /// logger recorded) or the `--dataset-config` path.
    dataset_config: String,
    wall_s: f64,
}

pub fn execute(args: &EvalArgs, file: &Path) -> Result<()> {
    if args.range_distortion.is_some() || args.as_published {
        bail!(
            "--range-distortion, --as-published: a recording's inputs are re-estimated as recorded"
        );
    }
    if args.print_config {
        bail!("--print-config: give the recorded dataset (mrclam:<DIR>, victoria-park:<DIR>)");
    }
    let started = Instant::now();
    let run = mcap::read(file).with_context(|| format!("reading {}", file.display()))?;
    let (estimates, estimator) = mcap::reestimate(
        &run,
        args.linearisation,
        args.covariance,
        args.dataset_config.path.as_deref(),
    )?;
    let bit_exact = estimates
        .iter()
        .zip(&run.estimates)
        .filter(|(e, r)| e.equals_bitwise(r))
        .count();
    let max_position_difference_m = estimates
        .iter()
        .zip(&run.estimates)
        .map(|(e, r)| ((e.pose[0] - r.x_m).powi(2) + (e.pose[1] - r.y_m).powi(2)).sqrt())
        .fold(0.0, f64::max);
    let truth: std::collections::HashMap<u64, nalgebra::Vector3<f64>> =
        run.truth.iter().copied().collect();
    let errors: Vec<f64> = estimates
        .iter()
        .filter_map(|e| {
            truth
                .get(&e.stamp_ns)
                .map(|t| (e.pose - t).fixed_rows::<2>(0).norm())
        })
        .collect();
    let position_rmse_m = (!errors.is_empty())
        .then(|| (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt());
    if let Some(path) = &args.trajectory_out {
        let out = kalmap_cli::tum::trajectory(estimates.iter().map(|e| (e.stamp_ns, &e.pose)));
        std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.map_out {
        estimator.ekf().current_map().save(path)?;
    }
    let report = RecordingReport {
        dataset: run.dataset.clone(),
        estimates: estimates.len(),
        recorded_estimates: run.estimates.len(),
        bit_exact,
        max_position_difference_m,
        position_rmse_m,
        dataset_config: mcap::config_source(&run, args.dataset_config.path.as_deref()).name(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("recording {} (dataset {})", file.display(), report.dataset);
        println!(
            "  {} estimates re-computed, {} recorded, {} equal bit for bit (largest position difference {:.3e} m)",
            report.estimates,
            report.recorded_estimates,
            report.bit_exact,
            report.max_position_difference_m
        );
        if let Some(v) = report.position_rmse_m {
            println!("  position RMSE against the recorded ground truth {v:.4} m");
        }
        println!("  dataset configuration: {}", report.dataset_config);
    }
    Ok(())
}
