//! One robot of one MRCLAM dataset as estimator inputs.

use super::barcodes::Barcodes;
use super::files::{
    MeasurementRow, OdometryLog, read_ground_truth, read_measurements, read_odometry,
};
use super::{LANDMARKS, ROBOTS};
use crate::error::DatasetError;
use crate::interp::PoseTrack;
use crate::stamp::shift_ns;
use crate::text::{locate, read_text};
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Input, LandmarkMap};
use nalgebra::Vector2;
use std::path::Path;

/// Corrections applied while turning the files into inputs. All zero / one by default (the
/// raw data); `kalmap eval` documents the values it uses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// The robot responds this long after a command: command `i` holds from `t_i + delay`.
    pub control_delay_s: f64,
    /// Realised / commanded forward speed.
    pub v_scale: f64,
    /// Realised / commanded turn rate.
    pub w_scale: f64,
    /// Measurement stamps are this late: a measurement stamped `t` was taken at `t − delay`.
    pub measurement_delay_s: f64,
    /// The camera's radial distortion in range, `[d0, d2]`: a sighting at bearing b reports
    /// `(1 + d0 + d2·b²)` × the true range, so the reader divides by that.
    pub range_distortion: [f64; 2],
    /// Correct the [`super::KNOWN_ERRATA`] of a copy the reader recognises (off: the files as
    /// published).
    pub fix_known_errata: bool,
}

/// The MRCLAM cameras' radial range distortion, fitted on Dataset6 at the Vicon poses (all five
/// robots, 16 000 landmark sightings, stamps 50 ms early): a sighting at bearing b reports
/// `(1 + 0.033 − 0.4606·b²)` × the true range, +3.3 % ahead and −5 % to −10 % at the edges of
/// the view. Dividing it out leaves a relative range error of 1.5 % (σ) instead of 4.4 %, and
/// consecutive sightings' range errors correlate at 0.6–0.85 instead of 0.95.
pub const FITTED_RANGE_DISTORTION: [f64; 2] = [0.033, -0.4606];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0:?}: expected none, fitted or D0,D2 (two numbers)")]
pub struct BadRangeDistortion(pub String);

/// `none`, `fitted` ([`FITTED_RANGE_DISTORTION`]) or `D0,D2` (what `--range-distortion` takes).
pub fn parse_range_distortion(text: &str) -> Result<[f64; 2], BadRangeDistortion> {
    match text {
        "none" => return Ok([0.0, 0.0]),
        "fitted" => return Ok(FITTED_RANGE_DISTORTION),
        _ => {}
    }
    let parsed: Option<Vec<f64>> = text.split(',').map(|v| v.trim().parse().ok()).collect();
    match parsed.as_deref() {
        Some(&[d0, d2]) if d0.is_finite() && d2.is_finite() => Ok([d0, d2]),
        _ => Err(BadRangeDistortion(text.to_string())),
    }
}

impl Calibration {
    /// [`Calibration::control_delay_s`] in whole nanoseconds (0 for a negative delay).
    pub fn control_delay_ns(&self) -> u64 {
        (self.control_delay_s * 1e9).round().max(0.0) as u64
    }

    /// The range a sighting reported as `range_m` at `bearing_rad` stands for. A factor far
    /// from 1 (a bearing outside any camera's view) leaves the range as reported.
    pub fn corrected_range(&self, range_m: f64, bearing_rad: f64) -> f64 {
        let [d0, d2] = self.range_distortion;
        let factor = 1.0 + d0 + d2 * bearing_rad * bearing_rad;
        if (0.5..=1.5).contains(&factor) {
            range_m / factor
        } else {
            range_m
        }
    }
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            control_delay_s: 0.0,
            v_scale: 1.0,
            w_scale: 1.0,
            measurement_delay_s: 0.0,
            range_distortion: [0.0, 0.0],
            fix_known_errata: false,
        }
    }
}

/// A sighting of another robot (kept out of landmark SLAM).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSighting {
    pub stamp_ns: u64,
    pub robot: u32,
    pub z: RangeBearing,
}

/// What the reader saw and repaired.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadStats {
    pub odometry_rows: usize,
    pub odometry_distinct_stamps: usize,
    pub odometry_repeated_stamps: usize,
    pub odometry_out_of_order_dropped: usize,
    pub measurement_rows: usize,
    pub landmark_sightings: usize,
    pub robot_sightings: usize,
    pub unknown_barcodes: usize,
    pub ground_truth_rows: usize,
}

impl ReadStats {
    /// By name, for reports (`kalmap eval`'s `reader`).
    pub fn counts(&self) -> Vec<(&'static str, usize)> {
        vec![
            ("odometry_rows", self.odometry_rows),
            ("odometry_distinct_stamps", self.odometry_distinct_stamps),
            ("odometry_repeated_stamps", self.odometry_repeated_stamps),
            (
                "odometry_out_of_order_dropped",
                self.odometry_out_of_order_dropped,
            ),
            ("measurement_rows", self.measurement_rows),
            ("landmark_sightings", self.landmark_sightings),
            ("robot_sightings", self.robot_sightings),
            ("unknown_barcodes_dropped", self.unknown_barcodes),
            ("ground_truth_rows", self.ground_truth_rows),
        ]
    }
}

/// One robot's run.
#[derive(Debug, Clone)]
pub struct MrclamRun {
    pub robot: u32,
    /// Controls and landmark scans in stamp order (a control before a scan at the same stamp).
    pub inputs: Vec<Input>,
    /// The distinct odometry stamps: where a trajectory is reported.
    pub odometry_stamps_ns: Vec<u64>,
    /// Vicon ground truth, when the dataset has it.
    pub ground_truth: Option<PoseTrack>,
    /// `Landmark_Groundtruth.dat`, ids = subject ids.
    pub landmarks: LandmarkMap,
    pub robot_sightings: Vec<RobotSighting>,
    pub stats: ReadStats,
    /// The known errata corrected while reading (see [`Calibration::fix_known_errata`]).
    pub errata_fixed: Vec<&'static str>,
}

/// Reads robot `robot` (1..5) of the dataset in `dir`.
pub fn read_robot(
    dir: &Path,
    robot: u32,
    calibration: &Calibration,
) -> Result<MrclamRun, DatasetError> {
    if !ROBOTS.contains(&robot) {
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            reason: format!("robot {robot} is not one of 1..5"),
        });
    }
    let mut barcodes = Barcodes::load(&locate(dir, "Barcodes.dat")?)?;
    let landmark_path = locate(dir, "Landmark_Groundtruth.dat")?;
    let landmarks = LandmarkMap::parse(&read_text(&landmark_path)?, &landmark_path)?;
    if let Some(bad) = landmarks.iter().find(|l| !LANDMARKS.contains(&l.id)) {
        return Err(DatasetError::Invalid {
            path: landmark_path,
            reason: format!("landmark id {} is not a landmark subject (6..20)", bad.id),
        });
    }
    let errata_fixed = if calibration.fix_known_errata {
        super::errata::fix_known_errata(&mut barcodes, &landmarks)
    } else {
        Vec::new()
    };
    let odometry = read_odometry(&locate(dir, &format!("Robot{robot}_Odometry.dat"))?)?;
    let measurements = read_measurements(&locate(dir, &format!("Robot{robot}_Measurement.dat"))?)?;
    let ground_truth = match locate(dir, &format!("Robot{robot}_Groundtruth.dat")) {
        Ok(path) => Some(read_ground_truth(&path)?),
        Err(DatasetError::Missing { .. }) => None,
        Err(e) => return Err(e),
    };
    let mut run = assemble(
        robot,
        &odometry,
        &measurements,
        &barcodes,
        landmarks,
        ground_truth,
        calibration,
    );
    run.errata_fixed = errata_fixed.iter().map(|e| e.description).collect();
    Ok(run)
}

/// Turns parsed files into the run (pure; the unit tests drive it with inline snippets).
pub(crate) fn assemble(
    robot: u32,
    odometry: &OdometryLog,
    measurements: &[MeasurementRow],
    barcodes: &Barcodes,
    landmarks: LandmarkMap,
    ground_truth: Option<PoseTrack>,
    cal: &Calibration,
) -> MrclamRun {
    let mut stats = ReadStats {
        odometry_rows: odometry.rows.len() + odometry.out_of_order_dropped,
        odometry_repeated_stamps: odometry.repeated_stamps,
        odometry_out_of_order_dropped: odometry.out_of_order_dropped,
        measurement_rows: measurements.len(),
        ground_truth_rows: ground_truth.as_ref().map_or(0, PoseTrack::len),
        ..ReadStats::default()
    };
    // Distinct stamps; at a repeated stamp the later row supersedes.
    let mut commands: Vec<(u64, Vector2<f64>)> = Vec::with_capacity(odometry.rows.len());
    for &(stamp, c) in &odometry.rows {
        let scaled = Vector2::new(c[0] * cal.v_scale, c[1] * cal.w_scale);
        match commands.last_mut() {
            Some(last) if last.0 == stamp => last.1 = scaled,
            _ => commands.push((stamp, scaled)),
        }
    }
    stats.odometry_distinct_stamps = commands.len();
    let odometry_stamps_ns: Vec<u64> = commands.iter().map(|c| c.0).collect();

    // Controls: command i takes effect at t_i + delay; at every odometry stamp a control carries
    // the command in force then, so the state is available at each odometry stamp.
    let mut controls: Vec<(u64, Vector2<f64>)> = Vec::with_capacity(2 * commands.len());
    let delay_ns = cal.control_delay_ns();
    let mut k = 0; // commands[..k] have taken effect
    for &(stamp, _) in &commands {
        while k < commands.len() && commands[k].0 + delay_ns <= stamp {
            k += 1;
        }
        let in_force = if k == 0 {
            Vector2::zeros()
        } else {
            commands[k - 1].1
        };
        controls.push((stamp, in_force));
    }
    if delay_ns > 0 {
        controls.extend(commands.iter().map(|&(t, c)| (t + delay_ns, c)));
        controls.sort_by_key(|c| c.0);
        controls.dedup_by_key(|c| c.0);
    }

    // Scans: landmark sightings grouped by stamp; robot sightings kept aside.
    let mut scans: Vec<(u64, Vec<Observation>)> = Vec::new();
    let mut robot_sightings = Vec::new();
    for m in measurements {
        let stamp_ns = shift_ns(m.stamp_ns, -cal.measurement_delay_s);
        let z = RangeBearing {
            range_m: cal.corrected_range(m.range_m, m.bearing_rad),
            bearing_rad: m.bearing_rad,
        };
        match barcodes.subject(m.barcode) {
            None => stats.unknown_barcodes += 1,
            Some(subject) if ROBOTS.contains(&subject) => {
                stats.robot_sightings += 1;
                robot_sightings.push(RobotSighting {
                    stamp_ns,
                    robot: subject,
                    z,
                });
            }
            Some(subject) if LANDMARKS.contains(&subject) => {
                stats.landmark_sightings += 1;
                let observation = Observation {
                    landmark_id: subject,
                    z,
                };
                match scans.last_mut() {
                    Some((t, obs)) if *t == stamp_ns => obs.push(observation),
                    _ => scans.push((stamp_ns, vec![observation])),
                }
            }
            Some(_) => stats.unknown_barcodes += 1,
        }
    }

    let mut inputs: Vec<Input> = Vec::with_capacity(controls.len() + scans.len());
    let (mut ci, mut si) = (0, 0);
    while ci < controls.len() || si < scans.len() {
        let take_control =
            si == scans.len() || (ci < controls.len() && controls[ci].0 <= scans[si].0);
        if take_control {
            inputs.push(Input::Control {
                stamp_ns: controls[ci].0,
                control: controls[ci].1,
            });
            ci += 1;
        } else {
            let (stamp_ns, observations) = std::mem::take(&mut scans[si]);
            inputs.push(Input::Scan {
                stamp_ns,
                observations,
            });
            si += 1;
        }
    }
    MrclamRun {
        robot,
        inputs,
        odometry_stamps_ns,
        ground_truth,
        landmarks,
        robot_sightings,
        stats,
        errata_fixed: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mrclam::files::{parse_measurements, parse_odometry};

    fn setup() -> (OdometryLog, Vec<MeasurementRow>, Barcodes, LandmarkMap) {
        let odo = parse_odometry(
            "10.000 0.1 0.0\n10.010 0.1 0.0\n10.010 0.2 0.5\n10.500 0.0 0.0\n",
            Path::new("o"),
        )
        .expect("odometry");
        let meas = parse_measurements(
            "10.005 90 2.0 0.1\n10.005 5 1.0 0.0\n10.005 34 1.0 0.0\n10.005 61 3.0 -0.2\n10.200 90 2.1 0.1\n",
            Path::new("m"),
        )
        .expect("measurements");
        let barcodes =
            Barcodes::parse("1 5\n2 14\n6 90\n7 61\n", Path::new("b")).expect("barcodes");
        let map = LandmarkMap::parse("6 1 2 0.001 0.001\n7 3 4 0.001 0.001\n", Path::new("l"))
            .expect("map");
        (odo, meas, barcodes, map)
    }

    #[test]
    fn groups_scans_keeps_robots_aside_and_drops_unknown_barcodes() {
        let (odo, meas, barcodes, map) = setup();
        let run = assemble(
            1,
            &odo,
            &meas,
            &barcodes,
            map,
            None,
            &Calibration::default(),
        );
        assert_eq!(run.stats.unknown_barcodes, 1);
        assert_eq!(run.stats.robot_sightings, 1);
        assert_eq!(run.stats.landmark_sightings, 3);
        assert_eq!(run.stats.odometry_distinct_stamps, 3);
        assert_eq!(run.robot_sightings[0].robot, 1);
        let kinds: Vec<(u64, usize)> = run
            .inputs
            .iter()
            .map(|i| match i {
                Input::Control { stamp_ns, .. } => (*stamp_ns, 0),
                Input::Scan {
                    stamp_ns,
                    observations,
                } => (*stamp_ns, observations.len()),
            })
            .collect();
        assert_eq!(
            kinds,
            vec![
                (10_000_000_000, 0),
                (10_005_000_000, 2),
                (10_010_000_000, 0),
                (10_200_000_000, 1),
                (10_500_000_000, 0)
            ]
        );
        // The later row at a repeated stamp wins.
        assert_eq!(
            run.inputs[2],
            Input::Control {
                stamp_ns: 10_010_000_000,
                control: Vector2::new(0.2, 0.5)
            }
        );
    }

    #[test]
    fn range_distortion_is_divided_out_and_off_by_default() {
        let raw = Calibration::default();
        assert_eq!(raw.corrected_range(3.0, 0.4), 3.0);
        let cal = Calibration {
            range_distortion: FITTED_RANGE_DISTORTION,
            ..raw
        };
        // Reported 1.033× ahead, 1 + 0.033 − 0.4606·0.25 = 0.91785× at 0.5 rad.
        assert!((cal.corrected_range(1.033, 0.0) - 1.0).abs() < 1e-12);
        assert!((cal.corrected_range(0.91785, -0.5) - 1.0).abs() < 1e-12);
        // Outside any camera's view the factor would be absurd: the range stays as reported.
        assert_eq!(cal.corrected_range(2.0, 3.0), 2.0);
        assert_eq!(cal.corrected_range(2.0, f64::NAN), 2.0);
        // The reader applies it to every sighting (the same camera sees robots too).
        let (odo, meas, barcodes, map) = setup();
        let sightings = |cal: &Calibration| -> Vec<RangeBearing> {
            let run = assemble(1, &odo, &meas, &barcodes, map.clone(), None, cal);
            let mut z: Vec<RangeBearing> = run
                .inputs
                .iter()
                .filter_map(|i| match i {
                    Input::Scan { observations, .. } => Some(observations.iter().map(|o| o.z)),
                    Input::Control { .. } => None,
                })
                .flatten()
                .collect();
            z.extend(run.robot_sightings.iter().map(|s| s.z));
            z
        };
        let (before, after) = (sightings(&raw), sightings(&cal));
        assert_eq!(
            before.len(),
            4,
            "three landmark sightings and one of robot 2"
        );
        for (b, a) in before.iter().zip(&after) {
            assert_eq!(a.bearing_rad, b.bearing_rad);
            assert_eq!(a.range_m, cal.corrected_range(b.range_m, b.bearing_rad));
            assert_ne!(a.range_m, b.range_m);
        }
    }

    #[test]
    fn calibration_delays_and_scales_controls_and_advances_measurements() {
        let (odo, meas, barcodes, map) = setup();
        let cal = Calibration {
            control_delay_s: 0.2,
            v_scale: 0.5,
            w_scale: 2.0,
            measurement_delay_s: 0.005,
            ..Calibration::default()
        };
        let run = assemble(1, &odo, &meas, &barcodes, map, None, &cal);
        let controls: Vec<(u64, Vector2<f64>)> = run
            .inputs
            .iter()
            .filter_map(|i| match i {
                Input::Control { stamp_ns, control } => Some((*stamp_ns / 1_000_000, *control)),
                Input::Scan { .. } => None,
            })
            .collect();
        assert_eq!(
            controls,
            vec![
                (10_000, Vector2::zeros()),
                (10_010, Vector2::zeros()),
                (10_200, Vector2::new(0.05, 0.0)),
                (10_210, Vector2::new(0.1, 1.0)),
                (10_500, Vector2::new(0.1, 1.0)),
                (10_700, Vector2::zeros()),
            ]
        );
        assert_eq!(
            run.inputs[1].stamp_ns(),
            10_000_000_000,
            "scan moved 5 ms earlier"
        );
        assert!(
            run.inputs
                .windows(2)
                .all(|w| w[0].stamp_ns() <= w[1].stamp_ns())
        );
    }
}
