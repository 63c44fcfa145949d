//! The robot replaying a recorded dataset: its controls in order (seq = index among the
//! controls), each preceded at a record stamp by the ground truth interpolated there (where
//! the dataset has it), paced by the dataset's time.

use super::{Args, Outputs, linger, wait_for_peers};
use anyhow::{Context, Result};
use kalmap_node::pacing::{Pacer, Rate};
use kalmap_protocol::{ControlKind, GroundTruth, Odometry};
use kalmap_run_setup::DatasetRef;
use kalmap_run_setup::replay::{control_period_ns, controls};

pub fn run(args: &Args, source: &DatasetRef) -> Result<()> {
    let options = kalmap_run_setup::LoadOptions {
        config: kalmap_run_setup::ConfigSource::file(args.dataset_config.path.as_deref()),
        ..Default::default()
    };
    let loaded = source
        .load_with(&options)
        .with_context(|| format!("reading {}", args.dataset.spec))?;
    let spec = loaded.spec();
    let start_ns = spec.inputs.first().map_or(0, |i| i.stamp_ns());
    let controls = controls(spec, start_ns);
    // The estimator skips what comes before the run's start and publishes no estimate for it:
    // at --rate max those ticks are not paced (nothing would ever show them consumed).
    let run_start_ns = loaded.run_start_ns();
    let model = if loaded.is_unicycle() {
        ControlKind::Unicycle
    } else {
        ControlKind::Ackermann
    };
    let node = kalmap_protocol::create_node(&args.domain.name, "robot")?;
    let outputs = Outputs::new(&node, args.rate == Rate::Max)?;
    let records: Vec<_> = controls
        .iter()
        .filter(|c| spec.record_stamps_ns.binary_search(&c.stamp_ns).is_ok())
        .copied()
        .collect();
    let lead_ns = args.lead_ticks.saturating_mul(control_period_ns(&records));
    let mut pacer = Pacer::new(&node, args.rate, lead_ns)?;
    if !pacer.wait_for_peers(&node, wait_for_peers(args))? {
        return Ok(());
    }
    tracing::info!(dataset = %args.dataset.spec, robot = args.robot, controls = controls.len(), rate = ?args.rate, "robot replaying");
    let mut truth_seq = 0u64;
    // Lets a watcher (the launcher) show how far the replay has got.
    let end_stamp_ns = controls.last().map_or(0, |c| c.stamp_ns);
    for c in &controls {
        // At --rate max only the record stamps are paced: the estimator publishes an estimate
        // at each (the sensor's clock scan), not at the controls in between.
        let is_record = spec.record_stamps_ns.binary_search(&c.stamp_ns).is_ok();
        let paced_at_max = is_record && c.stamp_ns >= run_start_ns;
        if (paced_at_max || args.rate != Rate::Max)
            && !pacer.pace_with(&node, c.stamp_ns - start_ns, c.stamp_ns, &mut || {
                outputs.notify_pending()
            })?
        {
            tracing::info!(sent = c.index, "robot stopping on request");
            return Ok(());
        }
        if let Some(t) = spec.truth.as_ref().and_then(|t| t.at(c.stamp_ns))
            && is_record
        {
            outputs.truth(GroundTruth {
                stamp_ns: c.stamp_ns,
                seq: truth_seq,
                x_m: t[0],
                y_m: t[1],
                theta_rad: t[2],
            })?;
            truth_seq += 1;
        }
        let mut odometry = Odometry {
            stamp_ns: c.stamp_ns,
            seq: c.index,
            v_mps: c.control[0],
            model: model.as_u32(),
            end_stamp_ns,
            ..Odometry::default()
        };
        match model {
            ControlKind::Unicycle => odometry.omega_radps = c.control[1],
            ControlKind::Ackermann => odometry.steer_rad = c.control[1],
        }
        outputs.odometry(odometry)?;
    }
    outputs.notify_pending();
    tracing::info!(
        controls = controls.len(),
        loggers = pacer.loggers_seen(),
        "dataset finished"
    );
    linger(&node, args);
    Ok(())
}
