//! `kalmap eval --dataset mrclam:<DIR> | victoria-park:<DIR>`.

use super::EvalArgs;
use anyhow::{Context, Result, bail};
use kalmap_cli::dataset::{self, DatasetReport, DatasetRun, DatasetSpec, mrclam, victoria_park};
use kalmap_cli::hidden_ids;
use kalmap_ekf::{AssociationMethod, LandmarkMap, Mode};
use std::path::{Path, PathBuf};

fn load_map(path: &Path) -> Result<LandmarkMap> {
    LandmarkMap::load(path).with_context(|| format!("loading {}", path.display()))
}

pub fn execute(args: &EvalArgs) -> Result<()> {
    let (report, run, spec) = if let Some(dir) = args.dataset.strip_prefix("mrclam:") {
        run_mrclam(args, Path::new(dir))?
    } else if let Some(dir) = args.dataset.strip_prefix("victoria-park:") {
        if args.mode != Mode::Slam {
            bail!("victoria-park has no landmark map or priors: only --mode slam");
        }
        if args.association != "nn" && args.association != "known" {
            bail!("victoria-park: --association nn (detections carry no ids)");
        }
        let config = victoria_park::VictoriaConfig::default();
        let data = victoria_park::load(Path::new(dir), &config)
            .with_context(|| format!("reading {dir}"))?;
        let setup = victoria_park::setup(&data, &config);
        let run = dataset::run(&data.spec, setup)?;
        (dataset::report::score(&data.spec, &run), run, data.spec)
    } else {
        bail!(
            "unsupported dataset {:?}: expected sim:<scenario|file.toml>, mrclam:<DIR> or victoria-park:<DIR>",
            args.dataset
        );
    };
    write_outputs(args, &run)?;
    if let Some(out) = &args.figure_out {
        let title = format!("{} ({}, {})", args.dataset, args.mode, args.association);
        super::figure::draw(&spec, &run, out, &title)?;
    }
    print_report(args, &report)
}

fn run_mrclam(args: &EvalArgs, dir: &Path) -> Result<(DatasetReport, DatasetRun, DatasetSpec)> {
    let config = mrclam::MrclamConfig::default();
    let data = mrclam::load(dir, args.robot, &config)
        .with_context(|| format!("reading robot {} of {}", args.robot, dir.display()))?;
    let map = args.map.as_deref().map(load_map).transpose()?;
    let mut prior = args.prior.as_deref().map(load_map).transpose()?;
    if let Some(ids) = &args.prior_subset {
        let mut subset = prior.unwrap_or_else(|| data.run.landmarks.clone());
        if let Some(missing) = ids.iter().find(|id| subset.get(**id).is_none()) {
            bail!("--prior-subset: landmark {missing} has no prior");
        }
        subset.retain_ids(ids);
        prior = Some(subset);
    }
    let mut setup = mrclam::setup(&data, &config, args.mode, map, prior);
    let method: AssociationMethod = args.association.parse()?;
    if method == AssociationMethod::Known {
        let run = dataset::run(&data.spec, setup)?;
        return Ok((dataset::report::score(&data.spec, &run), run, data.spec));
    }
    // Barcodes hidden: the filter associates; the barcodes only score it.
    setup.association = Some(mrclam::association_config(method));
    let hidden = hidden_ids::hide(&data.spec);
    let scored = hidden_ids::run(&hidden, setup)?;
    let mut report = dataset::report::score(&hidden.spec, &scored.run);
    report.core.association = Some(scored.association);
    report.core.landmark_rmse_m = scored.landmark_rmse_m;
    report.core.landmarks_mapped = scored.landmarks_mapped;
    report.aligned_landmark_rmse_m = scored.aligned_landmark_rmse_m;
    report.landmarks_unmatched = scored.association.spurious_landmarks;
    Ok((report, scored.run, hidden.spec))
}

fn write_outputs(args: &EvalArgs, run: &DatasetRun) -> Result<()> {
    let write = |path: &PathBuf, text: String| {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
    };
    if let Some(path) = &args.trajectory_out {
        write(path, run.trajectory_tum())?;
    }
    if let Some(path) = &args.map_out {
        run.estimator.ekf().current_map().save(path)?;
    }
    Ok(())
}

fn print_report(args: &EvalArgs, r: &DatasetReport) -> Result<()> {
    if args.json {
        println!("{}", serde_json::to_string(r)?);
        return Ok(());
    }
    let c = &r.core;
    println!(
        "dataset {} robot {} mode {}",
        args.dataset, args.robot, args.mode
    );
    println!(
        "  position RMSE      {:.4} m over {} scored steps",
        c.position_rmse_m, r.scored_steps
    );
    println!("  heading RMSE       {:.4} rad", c.heading_rmse_rad);
    println!("  final position err {:.4} m", c.final_position_error_m);
    if let Some(v) = c.landmark_rmse_m {
        println!(
            "  landmark RMSE      {v:.4} m over {} landmarks",
            c.landmarks_mapped
        );
    }
    if let Some(v) = r.aligned_landmark_rmse_m {
        println!("  aligned lm RMSE    {v:.4} m");
    }
    if let Some(v) = r.gps_rmse_m {
        println!("  GPS RMSE           {v:.4} m");
    }
    println!(
        "  NEES mean {:.3}  NIS mean {:.3}  used {} rejected {}  steps {}  {:.3} s",
        c.nees_mean, c.nis_mean, c.observations_used, c.observations_rejected, c.steps, c.wall_s
    );
    Ok(())
}
