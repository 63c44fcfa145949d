//! `kalmap replay`: republish a recording's inputs (odometry, scans, ground truth) into a
//! running group, paced like `kalmap-robot` (the same [`Pacer`]: `--rate max` is lossless).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use kalmap_node::pacing::{Pacer, Rate};
use kalmap_protocol::{GroundTruth, Odometry, Scan, services};
use kalmap_recording::Recorded;

/// Republish the recorded odometry, scans and ground truth of FILE into a running group
/// (start an estimator, in any mode, and optionally a logger first; not a robot or sensor).
/// Messages go out in stamp order, at each stamp ground truth, then odometry, then the scan,
/// as the live group sends them, with their recorded `seq`.
#[derive(Debug, Args)]
#[command(
    mut_arg("domain", |a| a.help(
        "Isolation domain of the group"
    ))
)]
pub struct ReplayArgs {
    /// The recording (a file truncated by `kill -9` replays up to its last chunk).
    pub file: PathBuf,
    /// Real-time factor (`1`, `20`, …) or `max`: as fast as the estimator and every logger
    /// consume, never more than `--lead-ticks` ahead, so nothing is lost.
    #[arg(long, default_value = "1")]
    pub rate: Rate,
    /// At `--rate max`, how many control ticks replay may run ahead of the consumers.
    #[arg(long, default_value_t = 10)]
    pub lead_ticks: u64,
    #[command(flatten)]
    pub domain: kalmap_node::args::Domain,
    /// Seconds to wait for an estimator to be up.
    #[arg(long, default_value_t = 10.0)]
    pub wait_for_peers_s: f64,
}

/// One recorded input.
enum Item {
    Truth(GroundTruth),
    Odometry(Odometry),
    Scan(Box<Scan>),
}

impl Item {
    fn stamp_ns(&self) -> u64 {
        match self {
            Item::Truth(g) => g.stamp_ns,
            Item::Odometry(o) => o.stamp_ns,
            Item::Scan(s) => s.stamp_ns,
        }
    }

    /// Order at equal stamps: what the robot sends, then what the sensor answers.
    fn rank(&self) -> u8 {
        match self {
            Item::Truth(_) => 0,
            Item::Odometry(_) => 1,
            Item::Scan(_) => 2,
        }
    }
}

fn decode(m: &Recorded) -> Result<Option<Item>> {
    let what = || format!("decoding a {} message at {} ns", m.topic, m.log_time);
    Ok(Some(match m.topic.as_str() {
        "/kalmap/ground_truth" => Item::Truth(m.decode().with_context(what)?),
        "/kalmap/odometry" => Item::Odometry(m.decode().with_context(what)?),
        "/kalmap/scan" => Item::Scan(Box::new(m.decode().with_context(what)?)),
        _ => return Ok(None),
    }))
}

/// The control period: the smallest positive step between odometry stamps.
fn control_period_ns(items: &[Item]) -> u64 {
    let stamps: Vec<u64> = items
        .iter()
        .filter(|i| matches!(i, Item::Odometry(_)))
        .map(Item::stamp_ns)
        .collect();
    stamps
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .filter(|d| *d > 0)
        .min()
        .unwrap_or(100_000_000)
}

pub fn execute(args: ReplayArgs) -> Result<()> {
    // One message at a time: only the inputs are kept, not the recording's JSON.
    let mut items = Vec::new();
    let info = kalmap_recording::visit_recording(&args.file, |m| -> Result<()> {
        if let Some(item) = decode(&m)? {
            items.push(item);
        }
        Ok(())
    })
    .with_context(|| format!("reading {}", args.file.display()))?;
    if let Some(why) = &info.truncated {
        tracing::warn!(
            "{} is truncated ({why}); replaying what is there",
            args.file.display()
        );
    }
    if items.is_empty() {
        bail!(
            "{} has no odometry, scans or ground truth",
            args.file.display()
        );
    }
    // Stable: within a topic, file order is publish order.
    items.sort_by_key(|i| (i.stamp_ns(), i.rank()));

    let node = kalmap_protocol::create_node(&args.domain.name, "replay")?;
    let odometry = services::odometry_service(&node)?
        .publisher_builder()
        .create()
        .context("odometry publisher")?;
    let odometry_events = services::odometry_events(&node)?
        .notifier_builder()
        .create()
        .context("odometry notifier")?;
    let truth = services::ground_truth_service(&node)?
        .publisher_builder()
        .create()
        .context("truth publisher")?;
    let truth_events = services::ground_truth_events(&node)?
        .notifier_builder()
        .create()
        .context("truth notifier")?;
    let scans = services::scan_service(&node)?
        .publisher_builder()
        .create()
        .context("scan publisher")?;
    let scan_events = services::scan_events(&node)?
        .notifier_builder()
        .create()
        .context("scan notifier")?;

    let lead_ns = args.lead_ticks.saturating_mul(control_period_ns(&items));
    let mut pacer = Pacer::new(&node, args.rate, lead_ns)?;
    let wait = Duration::from_secs_f64(args.wait_for_peers_s.max(0.0));
    if !pacer.wait_for_peers(&node, wait)? {
        return Ok(());
    }
    let first_ns = items[0].stamp_ns();
    let (mut sent, mut last_ns) = (0u64, first_ns);
    for item in &items {
        let stamp_ns = item.stamp_ns();
        // Pace on the robot's messages; a scan follows its tick at once, as from the sensor.
        if !matches!(item, Item::Scan(_)) && !pacer.pace(&node, stamp_ns - first_ns, stamp_ns)? {
            tracing::info!(sent, "replay stopping on request");
            return Ok(());
        }
        match item {
            Item::Truth(g) => {
                truth.send_copy(*g).context("sending ground truth")?;
                let _ = truth_events.notify();
            }
            Item::Odometry(o) => {
                odometry.send_copy(*o).context("sending odometry")?;
                let _ = odometry_events.notify();
            }
            Item::Scan(s) => {
                scans
                    .send_copy(s.as_ref().clone())
                    .context("sending a scan")?;
                let _ = scan_events.notify();
            }
        }
        sent += 1;
        last_ns = stamp_ns;
    }
    let drained = pacer.wait_consumed(&node, last_ns, Duration::from_secs(5))?;
    eprintln!(
        "replayed {sent} messages ({} s of recording){}",
        (last_ns - first_ns) as f64 * 1e-9,
        if drained {
            ""
        } else {
            "; the estimator had not caught up after 5 s"
        }
    );
    Ok(())
}
