//! The sensor replaying a recorded dataset: every odometry message is answered with the
//! dataset's scans up to its stamp, and an empty clock scan at a record stamp without a scan
//! (the schedule is `kalmap_datasets::setup::replay::ScanSchedule`).

use super::Args;
use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use iceoryx2_bb_container::vector::Vector;
use kalmap_datasets::setup::DatasetRef;
use kalmap_datasets::setup::replay::ScanSchedule;
use kalmap_protocol::{MAX_OBSERVATIONS, RangeBearing, Scan, services};
use std::time::Duration;

pub fn run(args: &Args, source: &DatasetRef) -> Result<()> {
    let loaded = source
        .load()
        .with_context(|| format!("reading {}", args.dataset))?;
    let spec = loaded.spec();
    let start_ns = spec.inputs.first().map_or(0, |i| i.stamp_ns());
    let mut schedule = ScanSchedule::new(spec, start_ns);
    let node = kalmap_protocol::create_node(&args.domain, "sensor")?;
    // Subscribe before publishing: the robot waits for our publisher as the sign we listen.
    let odometry = services::odometry_service(&node)?
        .subscriber_builder()
        .create()
        .context("odometry subscriber")?;
    let odometry_listener = services::odometry_events(&node)?
        .listener_builder()
        .create()
        .context("odometry listener")?;
    let scans = services::scan_service(&node)?
        .publisher_builder()
        .create()
        .context("scan publisher")?;
    let scan_notifier = services::scan_events(&node)?
        .notifier_builder()
        .create()
        .context("scan notifier")?;
    tracing::info!(dataset = %args.dataset, robot = args.robot, "sensor up");

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .context("waitset")?;
    let guard = waitset
        .attach_notification(&odometry_listener)
        .context("attach odometry")?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(100))
        .context("attach interval")?;
    let mut seq = 0u64;
    let mut failure = None;
    let result = waitset.wait_and_process(|id| {
        if id.has_event_from(&guard) {
            let _ = odometry_listener.try_wait(|_| {});
        }
        let outcome = (|| -> Result<()> {
            let mut sent = false;
            while let Some(o) = odometry.receive().context("receiving odometry")? {
                for (stamp_ns, observations) in schedule.answer(o.stamp_ns) {
                    // More than one message's worth goes out as several scans, same stamp.
                    let mut chunks: Vec<&[_]> = observations.chunks(MAX_OBSERVATIONS).collect();
                    if chunks.is_empty() {
                        chunks.push(&[]);
                    }
                    for chunk in chunks {
                        let mut scan = Scan {
                            stamp_ns,
                            seq,
                            ..Scan::default()
                        };
                        for ob in chunk {
                            let _ = scan.observations.push(RangeBearing {
                                landmark_id: ob.landmark_id,
                                range_m: ob.z.range_m,
                                bearing_rad: ob.z.bearing_rad,
                                ..RangeBearing::default()
                            });
                        }
                        scans.send_copy(scan).context("sending a scan")?;
                        seq += 1;
                        sent = true;
                    }
                }
            }
            if sent {
                let _ = scan_notifier.notify();
            }
            Ok(())
        })();
        match outcome {
            Ok(()) => CallbackProgression::Continue,
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let result = result.context("waitset")?;
    tracing::info!(?result, scans = seq, "sensor stopping");
    Ok(())
}
