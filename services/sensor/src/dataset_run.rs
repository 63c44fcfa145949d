//! The sensor replaying a recorded dataset: every odometry message is answered with the
//! dataset's scans up to its stamp, and an empty clock scan at a record stamp without a scan
//! (the schedule is `kalmap_run_setup::replay::ScanSchedule`).

use super::Args;
use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use kalmap_ekf::UNKNOWN_ID;
use kalmap_protocol::{Sighting, UNKNOWN_LANDMARK, services};
use kalmap_run_setup::replay::ScanSchedule;
use kalmap_run_setup::{DatasetRef, LoadOptions};
use std::time::Duration;

/// A dataset observation on the wire. Its id (an MRCLAM barcode's subject) is the truth; with
/// `hide_ids` it travels only as the truth. A dataset without ids (Victoria Park) has no truth.
fn observation(ob: &kalmap_ekf::filter::Observation, hide_ids: bool) -> Sighting {
    let truth_id = if ob.landmark_id == UNKNOWN_ID {
        UNKNOWN_LANDMARK
    } else {
        ob.landmark_id
    };
    Sighting {
        landmark_id: if hide_ids { UNKNOWN_LANDMARK } else { truth_id },
        truth_id,
        range_m: ob.z.range_m,
        bearing_rad: ob.z.bearing_rad,
    }
}

pub fn run(args: &Args, source: &DatasetRef, options: &LoadOptions) -> Result<()> {
    let loaded = source
        .load_with(options)
        .with_context(|| format!("reading {}", args.dataset.spec))?;
    let spec = loaded.spec();
    let start_ns = spec.inputs.first().map_or(0, |i| i.stamp_ns());
    let mut schedule = ScanSchedule::new(spec, start_ns);
    let node = kalmap_protocol::create_node(&args.domain.name, "sensor")?;
    // Subscribe before publishing: the robot waits for our publisher as the sign we listen.
    let odometry = services::odometry_service(&node)?
        .subscriber_builder()
        // The newest sample only: the history is for resuming estimators.
        .history_request(1)
        .create()
        .context("odometry subscriber")?;
    let odometry_listener = services::odometry_events(&node)?
        .listener_builder()
        .create()
        .context("odometry listener")?;
    let mut out = super::scan_out::ScanOut::new(&node)?;
    tracing::info!(dataset = %args.dataset.spec, robot = args.robot, "sensor up");

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .context("waitset")?;
    let guard = waitset
        .attach_notification(&odometry_listener)
        .context("attach odometry")?;
    let _tick = waitset
        .attach_interval(Duration::from_millis(100))
        .context("attach interval")?;
    let result = kalmap_protocol::event_loop::run_until_error(&waitset, |id| -> Result<()> {
        if id.has_event_from(&guard) {
            let _ = odometry_listener.try_wait(|_| {});
        }
        let mut sent = false;
        while let Some(o) = odometry.receive().context("receiving odometry")? {
            for (stamp_ns, observations) in schedule.answer(o.stamp_ns) {
                let observations: Vec<Sighting> = observations
                    .iter()
                    .map(|ob| observation(ob, args.hide_ids))
                    .collect();
                out.send(stamp_ns, &observations)?;
                sent = true;
            }
        }
        if sent {
            out.notify();
        }
        Ok(())
    })?
    .context("waitset")?;
    tracing::info!(?result, scans = out.sent, "sensor stopping");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::observation;
    use kalmap_ekf::UNKNOWN_ID;
    use kalmap_ekf::filter::Observation;
    use kalmap_ekf::observation::RangeBearing as Z;
    use kalmap_protocol::UNKNOWN_LANDMARK;

    #[test]
    fn hidden_barcodes_travel_only_as_truth() {
        let z = Z {
            range_m: 2.0,
            bearing_rad: 0.5,
        };
        let seen = Observation { landmark_id: 11, z };
        let shown = observation(&seen, false);
        assert_eq!((shown.landmark_id, shown.truth()), (11, Some(Some(11))));
        let hidden = observation(&seen, true);
        assert_eq!(
            (hidden.landmark_id, hidden.truth()),
            (UNKNOWN_LANDMARK, Some(Some(11)))
        );
        assert_eq!((hidden.range_m, hidden.bearing_rad), (2.0, 0.5));
        // A dataset without ids (Victoria Park) has no truth to give.
        let anonymous = observation(
            &Observation {
                landmark_id: UNKNOWN_ID,
                z,
            },
            true,
        );
        assert_eq!(anonymous.truth(), None);
    }
}
