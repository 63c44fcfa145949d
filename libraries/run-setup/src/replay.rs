//! A dataset replayed through the process group: `kalmap-robot` publishes its controls (and
//! ground truth at the record stamps), `kalmap-sensor` answers each control with the scans up
//! to its stamp, and the estimator merges both streams back into the dataset's input order.
//!
//! The sensor's answer to a control at a record stamp with no scan of its own is an empty
//! *clock* scan: it moves the scan stream's watermark on (so the estimator releases the
//! control at once, not after a stall timeout) and makes the estimator publish the estimate at
//! every record stamp, exactly where `kalmap eval` records the trajectory. An empty scan carries
//! no measurement and leaves the filter as it is.

use super::DatasetSpec;
use kalmap_ekf::Input;
use kalmap_ekf::filter::Observation;

/// A control as `kalmap-robot` publishes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlMsg {
    pub stamp_ns: u64,
    pub control: [f64; 2],
    /// Index in the dataset's controls (the message `seq`).
    pub index: u64,
}

/// The dataset's controls from `start_ns` on, in order.
pub fn controls(spec: &DatasetSpec, start_ns: u64) -> Vec<ControlMsg> {
    spec.inputs
        .iter()
        .filter_map(|i| match i {
            Input::Control { stamp_ns, control } if *stamp_ns >= start_ns => {
                Some((*stamp_ns, [control[0], control[1]]))
            }
            _ => None,
        })
        .enumerate()
        .map(|(index, (stamp_ns, control))| ControlMsg {
            stamp_ns,
            control,
            index: index as u64,
        })
        .collect()
}

/// The typical control period (median step between control stamps), for pacing leads.
pub fn control_period_ns(controls: &[ControlMsg]) -> u64 {
    let mut steps: Vec<u64> = controls
        .windows(2)
        .map(|w| w[1].stamp_ns - w[0].stamp_ns)
        .filter(|d| *d > 0)
        .collect();
    steps.sort_unstable();
    steps.get(steps.len() / 2).copied().unwrap_or(100_000_000)
}

/// What the sensor still has to publish, in stamp order.
#[derive(Debug, Clone)]
pub struct ScanSchedule {
    scans: Vec<(u64, Vec<Observation>)>,
    next_scan: usize,
    /// Record stamps (where a clock scan is due if no scan has that stamp).
    record_stamps_ns: Vec<u64>,
    last_control_ns: Option<u64>,
    /// Newest stamp published.
    published_ns: Option<u64>,
}

impl ScanSchedule {
    pub fn new(spec: &DatasetSpec, start_ns: u64) -> Self {
        let scans = spec
            .inputs
            .iter()
            .filter_map(|i| match i {
                Input::Scan {
                    stamp_ns,
                    observations,
                } if *stamp_ns >= start_ns => Some((*stamp_ns, observations.clone())),
                _ => None,
            })
            .collect();
        Self {
            scans,
            next_scan: 0,
            record_stamps_ns: spec.record_stamps_ns.clone(),
            last_control_ns: controls(spec, start_ns).last().map(|c| c.stamp_ns),
            published_ns: None,
        }
    }

    /// The scans to publish once the controls have reached `control_ns`: every scan stamped up
    /// to it, then a clock scan at `control_ns` if it is a record stamp without a scan. After
    /// the dataset's last control: everything left. Controls already answered give nothing.
    pub fn answer(&mut self, control_ns: u64) -> Vec<(u64, Vec<Observation>)> {
        let mut out = Vec::new();
        if self.published_ns.is_some_and(|p| control_ns <= p) {
            return out;
        }
        let last = self.last_control_ns.is_none_or(|l| control_ns >= l);
        while let Some((stamp, _)) = self.scans.get(self.next_scan) {
            if *stamp > control_ns && !last {
                break;
            }
            out.push(std::mem::take(&mut self.scans[self.next_scan]));
            self.next_scan += 1;
        }
        // A clock scan goes before any later scan of the tail, in stamp order.
        let at = out.partition_point(|s| s.0 < control_ns);
        let answered = out.get(at).is_some_and(|s| s.0 == control_ns);
        if !answered && self.record_stamps_ns.binary_search(&control_ns).is_ok() {
            out.insert(at, (control_ns, Vec::new()));
        }
        if let Some(s) = out.last() {
            self.published_ns = Some(self.published_ns.map_or(s.0, |p| p.max(s.0)));
        }
        out
    }
}

/// The stamps at which the group publishes an estimate when replaying `spec` from `start_ns`:
/// every scan's and every record stamp (sorted, distinct).
pub fn estimate_stamps(spec: &DatasetSpec, start_ns: u64) -> Vec<u64> {
    let mut stamps: Vec<u64> = spec
        .inputs
        .iter()
        .filter(|i| matches!(i, Input::Scan { .. }))
        .map(Input::stamp_ns)
        .chain(spec.record_stamps_ns.iter().copied())
        .filter(|s| *s >= start_ns)
        .collect();
    stamps.sort_unstable();
    stamps.dedup();
    stamps
}

#[cfg(test)]
mod tests {
    use super::*;
    use kalmap_ekf::observation::RangeBearing;
    use nalgebra::Vector2;

    fn control(stamp_ns: u64) -> Input {
        Input::Control {
            stamp_ns,
            control: Vector2::new(1.0, 0.0),
        }
    }

    fn scan(stamp_ns: u64) -> Input {
        Input::Scan {
            stamp_ns,
            observations: vec![Observation {
                landmark_id: 7,
                z: RangeBearing {
                    range_m: 1.0,
                    bearing_rad: 0.0,
                },
            }],
        }
    }

    #[test]
    fn scans_follow_the_controls_with_clock_scans_at_record_stamps() {
        // Record stamps 10, 20, 30; a delayed control at 25; scans at 5, 20, 22 and a tail at 40.
        let spec = DatasetSpec {
            inputs: vec![
                scan(5),
                control(10),
                control(20),
                scan(20),
                scan(22),
                control(25),
                control(30),
                scan(40),
            ],
            record_stamps_ns: vec![10, 20, 30],
            ..DatasetSpec::default()
        };
        let mut s = ScanSchedule::new(&spec, 5);
        let stamps = |v: Vec<(u64, Vec<Observation>)>| -> Vec<(u64, usize)> {
            v.into_iter().map(|(t, o)| (t, o.len())).collect()
        };
        assert_eq!(stamps(s.answer(10)), vec![(5, 1), (10, 0)]);
        assert_eq!(stamps(s.answer(20)), vec![(20, 1)], "a scan at the stamp");
        assert_eq!(stamps(s.answer(25)), vec![(22, 1)], "25 is no record stamp");
        assert_eq!(stamps(s.answer(25)), vec![], "answered already");
        assert_eq!(
            stamps(s.answer(30)),
            vec![(30, 0), (40, 1)],
            "the last control takes the tail"
        );
        assert_eq!(estimate_stamps(&spec, 5), vec![5, 10, 20, 22, 30, 40]);
        assert_eq!(controls(&spec, 5).len(), 4);
        assert_eq!(control_period_ns(&controls(&spec, 5)), 5, "steps 10, 5, 5");
    }
}
