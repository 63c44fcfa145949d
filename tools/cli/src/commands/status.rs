//! `kalmap status`: what is running in a domain: nodes, topic rates, the estimator's mode and
//! counters.

use anyhow::{Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use kalmap_protocol::{
    AssociationStats, Estimate, EstimatorMode, HealthReport, Ipc, Rejection, RejectionCounts,
    Supervision, estimate_flags, process_state, services,
};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
#[command(
    mut_arg("domain", |a| a.help(
        "Isolation domain of the process group"
    ))
)]
pub struct StatusArgs {
    #[command(flatten)]
    pub domain: kalmap_node::args::Domain,
    /// Seconds to listen to the topics to measure their rates.
    #[arg(long, default_value_t = 1.0)]
    pub window_s: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Default, serde::Serialize)]
struct NodeCounts {
    alive: Vec<String>,
    dead: Vec<String>,
}

#[derive(Debug, serde::Serialize)]
struct EstimatorStatus {
    mode: String,
    estimator_instance: u64,
    /// This estimator started while the group was running (a restart) and began at the
    /// ground-truth pose; `estimator_instance` changes with every start.
    joined_late: bool,
    estimate_seq: u64,
    stamp_ns: u64,
    observations_used: u64,
    observations_rejected: u64,
    inputs_dropped: u64,
    steps: u64,
    landmarks: u64,
    // --- Input validation and health ---
    /// Refusals per reason, every reason (the text output lists the non-zero ones).
    rejected: BTreeMap<&'static str, u64>,
    health: HealthStatus,
    // --- end of validation and health ---
    // --- Restarts and checkpoints (supervision) ---
    /// This estimator continued from its `--checkpoint` file after a restart.
    resumed_from_checkpoint: bool,
    /// It resumed but some controls sent while it was down had left the inputs' history.
    controls_missed: bool,
    /// Association against the scans' truth ids, with `kalmap eval --json`'s key names.
    association: AssociationStatus,
}

/// The estimator's association method and its running statistics.
#[derive(Debug, serde::Serialize)]
struct AssociationStatus {
    /// `known`, `nn` or `jcbb`.
    method: String,
    #[serde(flatten)]
    stats: AssociationStats,
}

fn association_status(e: &Estimate) -> AssociationStatus {
    AssociationStatus {
        method: e.association().map_or_else(
            |_| format!("unknown({})", e.association),
            |a| a.as_str().to_owned(),
        ),
        stats: e.association_stats,
    }
}

/// The association line of the text output.
fn print_association(a: &AssociationStatus) {
    let s = &a.stats;
    if s.scored_observations == 0 {
        println!(
            "  association {}: not scored (the scans carry no truth ids)",
            a.method
        );
        return;
    }
    println!(
        "  association {}: precision {:.4} recall {:.4} over {} observations; {} true, {} false, {} missed matches; {} landmarks created, {} spurious, {} duplicate",
        a.method,
        s.precision,
        s.recall,
        s.scored_observations,
        s.true_matches,
        s.false_matches,
        s.missed_matches,
        s.landmarks_created,
        s.spurious_landmarks,
        s.duplicate_landmarks
    );
}

/// The estimator's windowed NIS test, as `kalmap status` shows it.
#[derive(Debug, serde::Serialize)]
struct HealthStatus {
    /// `ok`, `degraded` or `lost`.
    state: String,
    nis_sum: f64,
    dof: u32,
    window_observations: u32,
    degraded_above: f64,
    lost_above: f64,
    since_accepted_s: f64,
    lost_after_s: f64,
    /// Times the pose covariance was inflated to re-acquire.
    pose_inflations: u32,
    /// Times the filter re-localized against its map after it was lost.
    recoveries: u32,
}

fn health_status(h: &HealthReport) -> HealthStatus {
    HealthStatus {
        state: h.health().map_or_else(
            |_| format!("unknown({})", h.state),
            |s| s.as_str().to_owned(),
        ),
        nis_sum: h.nis_sum,
        dof: h.dof,
        window_observations: h.window_observations,
        degraded_above: h.degraded_above,
        lost_above: h.lost_above,
        since_accepted_s: h.since_accepted_s,
        lost_after_s: h.lost_after_s,
        pose_inflations: h.pose_inflations,
        recoveries: h.recoveries,
    }
}

/// Every reason with its count (JSON keys are the stable reason names).
fn rejected(counts: &RejectionCounts) -> BTreeMap<&'static str, u64> {
    Rejection::ALL
        .iter()
        .map(|r| (r.as_str(), counts.get(*r)))
        .collect()
}

/// The validation and health lines of the text output.
fn print_validation_and_health(e: &EstimatorStatus) {
    let h = &e.health;
    println!(
        "  health {}: NIS {:.1} over {} innovations ({} dof); degraded above {:.1}, lost above {:.1}; last fused {:.1} s ago (lost after {:.0} s); pose covariance inflated {} times to re-acquire; recovered {} times",
        h.state,
        h.nis_sum,
        h.window_observations,
        h.dof,
        h.degraded_above,
        h.lost_above,
        h.since_accepted_s,
        h.lost_after_s,
        h.pose_inflations,
        h.recoveries
    );
    let refused: Vec<String> = e
        .rejected
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(r, n)| format!("{r}: {n}"))
        .collect();
    if refused.is_empty() {
        println!("  rejected: none");
    } else {
        println!("  rejected: {}", refused.join(", "));
    }
}

/// One process of the launcher's table.
#[derive(Debug, serde::Serialize)]
struct SupervisedStatus {
    name: String,
    state: &'static str,
    restarts: u32,
    pid: u32,
    /// Exit code, or −signal, of its last exit (0: none yet).
    last_exit: i32,
}

#[derive(Debug, serde::Serialize)]
struct Status {
    domain: String,
    nodes: NodeCounts,
    topic_rates_hz: BTreeMap<String, f64>,
    estimator: Option<EstimatorStatus>,
    /// The launcher's processes (absent when the group was not started by `kalmap-launch`).
    supervision: Option<Vec<SupervisedStatus>>,
}

fn nodes(domain: &str) -> Result<NodeCounts> {
    let config = kalmap_protocol::domain_config(domain)?;
    let mut counts = NodeCounts::default();
    Node::<Ipc>::list(&config, |state| {
        let name = |d: &Option<iceoryx2::node::NodeDetails>| {
            d.as_ref().map_or("?".to_owned(), |d| d.name().to_string())
        };
        match state {
            NodeState::Alive(view) => counts.alive.push(name(view.details())),
            NodeState::Dead(view) => counts.dead.push(name(view.details())),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing nodes: {e:?}"))?;
    counts.alive.sort();
    counts.dead.sort();
    Ok(counts)
}

pub fn execute(args: StatusArgs) -> Result<()> {
    let node_counts = nodes(&args.domain.name)?;
    let node = kalmap_protocol::create_node(&args.domain.name, "kalmap-status")?;
    // Rates count from now: the newest input only, not the inputs' history.
    let odometry = services::odometry_service(&node)?
        .subscriber_builder()
        .history_request(1)
        .create()
        .context("odometry")?;
    let truth = services::ground_truth_service(&node)?
        .subscriber_builder()
        .history_request(1)
        .create()
        .context("truth")?;
    let scans = services::scan_service(&node)?
        .subscriber_builder()
        .history_request(1)
        .create()
        .context("scans")?;
    let estimates = services::estimate_service(&node)?
        .subscriber_builder()
        .create()
        .context("estimates")?;
    let supervision = services::supervision_service(&node)?
        .subscriber_builder()
        .create()
        .context("supervision")?;
    let mut table: Option<Supervision> = None;
    let window = Duration::from_secs_f64(args.window_s.max(0.05));
    let started = Instant::now();
    let mut counts = [0u64; 4];
    let mut latest: Option<Estimate> = None;
    // The latest estimate comes from history even when the group is idle.
    while started.elapsed() < window {
        while odometry.receive()?.is_some() {
            counts[0] += 1;
        }
        while truth.receive()?.is_some() {
            counts[1] += 1;
        }
        while scans.receive()?.is_some() {
            counts[2] += 1;
        }
        while let Some(e) = estimates.receive()? {
            counts[3] += 1;
            latest = Some((*e).clone());
        }
        while let Some(t) = supervision.receive()? {
            table = Some(*t);
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            break;
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let names = ["odometry", "ground_truth", "scan", "estimate"];
    let topic_rates_hz = names
        .iter()
        .zip(counts)
        .map(|(n, c)| (format!("kalmap/{n}"), c as f64 / seconds))
        .collect();
    let estimator = latest.map(|e| EstimatorStatus {
        mode: EstimatorMode::try_from(e.mode).map_or_else(
            |_| format!("unknown({})", e.mode),
            |m| m.as_str().to_owned(),
        ),
        estimator_instance: e.estimator_instance,
        joined_late: e.has_flag(estimate_flags::JOINED_LATE),
        estimate_seq: e.seq,
        stamp_ns: e.stamp_ns,
        observations_used: e.observations_used,
        observations_rejected: e.observations_rejected,
        inputs_dropped: e.inputs_dropped,
        steps: e.steps,
        landmarks: e.landmarks_total,
        rejected: rejected(&e.rejected),
        health: health_status(&e.health),
        resumed_from_checkpoint: e.has_flag(estimate_flags::RESUMED_FROM_CHECKPOINT),
        controls_missed: e.has_flag(estimate_flags::CONTROLS_MISSED),
        association: association_status(&e),
    });
    let supervision = table.map(|t| {
        t.processes()
            .iter()
            .map(|p| SupervisedStatus {
                name: p.name(),
                state: process_state::as_str(p.state),
                restarts: p.restarts,
                pid: p.pid,
                last_exit: p.last_exit,
            })
            .collect()
    });
    let status = Status {
        domain: args.domain.name,
        nodes: node_counts,
        topic_rates_hz,
        estimator,
        supervision,
    };
    if args.json {
        println!("{}", serde_json::to_string(&status)?);
        return Ok(());
    }
    println!("domain {}", status.domain);
    println!("  nodes alive: {}", status.nodes.alive.join(", "));
    if !status.nodes.dead.is_empty() {
        println!("  nodes dead:  {}", status.nodes.dead.join(", "));
    }
    for (topic, hz) in &status.topic_rates_hz {
        println!("  {topic:<22} {hz:8.1} Hz");
    }
    match &status.estimator {
        Some(e) => println!(
            "  estimator {} (instance {:x}{}): estimate {} at {} ns, {} observations used, {} rejected, {} inputs dropped, {} landmarks",
            e.mode,
            e.estimator_instance,
            if e.controls_missed {
                ", resumed from checkpoint, controls missed"
            } else if e.resumed_from_checkpoint {
                ", resumed from checkpoint"
            } else if e.joined_late {
                ", joined late"
            } else {
                ""
            },
            e.estimate_seq,
            e.stamp_ns,
            e.observations_used,
            e.observations_rejected,
            e.inputs_dropped,
            e.landmarks
        ),
        None => println!("  estimator: no estimate seen"),
    }
    if let Some(e) = &status.estimator {
        print_validation_and_health(e);
        print_association(&e.association);
    }
    if let Some(table) = &status.supervision {
        let parts: Vec<String> = table
            .iter()
            .map(|p| format!("{} {} (restarts {})", p.name, p.state, p.restarts))
            .collect();
        println!("  launcher: {}", parts.join(", "));
    }
    Ok(())
}
