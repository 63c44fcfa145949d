//! Observations of one instant onto the scan topic: one message, or several with the same
//! stamp when they exceed a message's capacity (an instant with none still sends an empty one,
//! which moves the estimator's clock on).

use anyhow::{Context, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2_bb_container::vector::Vector;
use kalmap_protocol::{Ipc, MAX_OBSERVATIONS, RangeBearing, Scan};

/// Sends `observations` at `stamp_ns`; `seq` counts the messages sent.
pub fn send_scans(
    scans: &Publisher<Ipc, Scan, ()>,
    stamp_ns: u64,
    observations: &[RangeBearing],
    seq: &mut u64,
) -> Result<()> {
    let mut chunks: Vec<&[RangeBearing]> = observations.chunks(MAX_OBSERVATIONS).collect();
    if chunks.is_empty() {
        chunks.push(&[]);
    }
    for chunk in chunks {
        let mut scan = Scan {
            stamp_ns,
            seq: *seq,
            ..Scan::default()
        };
        for o in chunk {
            let _ = scan.observations.push(*o); // chunk length ≤ capacity
        }
        scans.send_copy(scan).context("sending a scan")?;
        *seq += 1;
    }
    Ok(())
}
