//! `kalmap eval --dataset mrclam:<DIR> | victoria-park:<DIR>`.

use super::EvalArgs;
use anyhow::{Context, Result, bail};
use kalmap_cli::dataset::{self, DatasetReport, DatasetRun};
use kalmap_cli::hidden_ids;
use kalmap_datasets::mrclam::parse_range_distortion;
use kalmap_ekf::{AssociationMethod, LandmarkMap};
use kalmap_run_setup::{ConfigSource, DatasetRef, LoadOptions};
use std::path::{Path, PathBuf};

fn load_map(path: &Path) -> Result<LandmarkMap> {
    LandmarkMap::load(path).with_context(|| format!("loading {}", path.display()))
}

pub fn execute(args: &EvalArgs) -> Result<()> {
    if let Some(file) = args.dataset.spec.strip_prefix("mcap:") {
        return super::recording::execute(args, Path::new(file));
    }
    let Some(source) = DatasetRef::parse(&args.dataset.spec, args.robot) else {
        bail!(
            "unsupported dataset {:?}: expected sim:<scenario|file.toml>, mrclam:<DIR>, victoria-park:<DIR> or mcap:<FILE.mcap>",
            args.dataset.spec
        );
    };
    let method: AssociationMethod = args.association.parse()?;
    if args.kidnap.is_some() && method != AssociationMethod::Known {
        bail!(
            "--kidnap tests recovery, which re-localizes on identified sightings: use --association known"
        );
    }
    let range_distortion = args
        .range_distortion
        .as_deref()
        .map(parse_range_distortion)
        .transpose()
        .context("--range-distortion")?;
    if range_distortion.is_some() && matches!(source, DatasetRef::VictoriaPark { .. }) {
        bail!("--range-distortion corrects MRCLAM's cameras; victoria-park has none");
    }
    if args.as_published && matches!(source, DatasetRef::VictoriaPark { .. }) {
        bail!("--as-published reads MRCLAM's files; victoria-park is always read as published");
    }
    let options = LoadOptions {
        config: ConfigSource::file(args.dataset_config.path.as_deref()),
        range_distortion,
        as_published: args.as_published,
    };
    let mut loaded = source.load_with(&options).with_context(|| match &source {
        DatasetRef::Mrclam { dir, robot } => {
            format!("reading robot {robot} of {}", dir.display())
        }
        DatasetRef::VictoriaPark { dir } => format!("reading {}", dir.display()),
    })?;
    if let Some(linearisation) = args.linearisation {
        loaded.set_linearisation(linearisation);
    }
    if let Some(form) = args.covariance {
        loaded.set_compressed(form == kalmap_ekf::CovarianceForm::Compressed);
    }
    if args.print_config {
        println!(
            "# The configuration of {}: every key. A --dataset-config file needs only the keys \
             it changes.",
            args.dataset.spec
        );
        print!("{}", loaded.config_toml());
        return Ok(());
    }
    let map = args.map.as_deref().map(load_map).transpose()?;
    let mut prior = args.prior.as_deref().map(load_map).transpose()?;
    if let Some(ids) = &args.prior_subset {
        let Some(mut subset) = prior.or_else(|| loaded.known_map().cloned()) else {
            bail!("--prior-subset: this dataset has no landmark priors");
        };
        if let Some(missing) = ids.iter().find(|id| subset.get(**id).is_none()) {
            bail!("--prior-subset: landmark {missing} has no prior");
        }
        subset.retain_ids(ids);
        prior = Some(subset);
    }
    let setup = loaded.setup_associating(args.mode, method, map, prior)?;
    let (mut report, run, spec) = if loaded.is_unicycle() && method != AssociationMethod::Known {
        // MRCLAM with the barcodes hidden: the filter associates; the barcodes only score it.
        let hidden = hidden_ids::hide(loaded.spec());
        let scored = hidden_ids::run(&hidden, setup)?;
        let mut report = dataset::report::score(&hidden.spec, &scored.run);
        report.core.association = Some(scored.association);
        report.core.landmark_rmse_m = scored.landmark_rmse_m;
        report.core.landmarks_mapped = scored.landmarks_mapped;
        report.set_map_alignment(scored.alignment);
        report.landmarks_unmatched = scored.association.spurious_landmarks;
        (report, scored.run, hidden.spec)
    } else {
        let run = dataset::run_with_kidnap(loaded.spec(), setup, args.kidnap, |_, _, _| {})?;
        let report = dataset::report::score(loaded.spec(), &run);
        (report, run, loaded.spec().clone())
    };
    report.dataset_config = options.config.name();
    write_outputs(args, &run)?;
    if let Some(out) = &args.figure_out {
        let robot = match source {
            DatasetRef::Mrclam { robot, .. } => format!(" robot {robot}"),
            DatasetRef::VictoriaPark { .. } => String::new(),
        };
        let title = format!(
            "{}{robot} ({}, {})",
            args.dataset.spec, args.mode, args.association
        );
        super::figure::draw(&spec, &run, out, &title)?;
    }
    print_report(args, &report)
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
        args.dataset.spec, args.robot, args.mode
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
    if let (Some(rotation), Some(offset)) = (r.map_rotation_rad, r.map_offset_m) {
        println!(
            "  map vs truth       turned {:+.2}° about its centroid, centroid {offset:.3} m off",
            rotation.to_degrees()
        );
    }
    if let Some(v) = r.gps_rmse_m {
        println!("  GPS RMSE           {v:.4} m");
    }
    if let (Some(clean), Some(median)) = (r.gps_rmse_clean_m, r.gps_median_m) {
        println!(
            "  GPS RMSE clean     {clean:.4} m without {} glitches; median error {median:.4} m",
            r.gps_glitches
        );
    }
    println!(
        "  NEES mean {:.3}  NIS mean {:.3}  used {} rejected {}  steps {}  {:.3} s",
        c.nees_mean, c.nis_mean, c.observations_used, c.observations_rejected, c.steps, c.wall_s
    );
    if !r.reader.is_empty() {
        let counts: Vec<String> = r.reader.iter().map(|(k, n)| format!("{k} {n}")).collect();
        println!("  read               {}", counts.join(", "));
    }
    if let Some(path) = &args.dataset_config.path {
        println!(
            "  configuration      {} (over the defaults)",
            path.display()
        );
    }
    for erratum in &r.errata_fixed {
        println!("  erratum corrected  {erratum} (--as-published: read as published)");
    }
    println!(
        "  covariance {} ({} global updates)  linearisation {}  update iterations {}  \
         cauchy half-weight NIS {}",
        r.covariance,
        r.global_updates,
        r.linearisation,
        r.update_iterations,
        r.cauchy_half_weight_nis
    );
    Ok(())
}
