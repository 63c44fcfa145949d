//! ACFR Victoria Park (J. Guivant, E. Nebot), as processed by K. Leung and F. Inostroza for
//! RFS-SLAM (`rfs_slam_processed/`): `inputs.dat` (time, encoder speed v_e \[m/s\], steering
//! α \[rad\], every 25 ms), `measurements.dat` (time, range \[m\], angle β \[rad\] with π/2 straight
//! ahead, tree diameter \[m\]) and `gps.dat` (time, x \[m\], y \[m\]). One clock: seconds since the
//! first GPS fix. Detections carry no landmark id: they reach the filter as
//! [`kalmap_ekf::filter::UNKNOWN_ID`] for data association.

use crate::error::DatasetError;
use crate::text::{Rows, locate, read_text};
use kalmap_ekf::Input;
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::filter::UNKNOWN_ID;
use kalmap_ekf::observation::RangeBearing;
use nalgebra::Vector2;
use std::f64::consts::FRAC_PI_2;
use std::path::Path;

/// The whole run.
#[derive(Debug, Clone, Default)]
pub struct VictoriaRun {
    /// Controls `(v_e, α)` and scans (bearing = β − π/2, ids unknown), in stamp order.
    pub inputs: Vec<Input>,
    /// Control stamps (where a trajectory is reported).
    pub control_stamps_ns: Vec<u64>,
    pub gps: Vec<(u64, Vector2<f64>)>,
    pub detections: usize,
    /// Detections outside the range limits, dropped.
    pub detections_out_of_range: usize,
}

/// Range limits applied to detections (Leung's configuration used 5–70 m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeLimits {
    pub min_m: f64,
    pub max_m: f64,
}

fn increasing(
    rows: &Rows<'_>,
    line: usize,
    stamp: u64,
    last: Option<u64>,
    strict: bool,
) -> Result<(), DatasetError> {
    match last {
        Some(l) if stamp < l || (strict && stamp == l) => {
            Err(rows.error(line, "time does not increase"))
        }
        _ => Ok(()),
    }
}

pub fn parse_inputs(text: &str, path: &Path) -> Result<Vec<(u64, Vector2<f64>)>, DatasetError> {
    let rows = Rows::new(path);
    let mut out: Vec<(u64, Vector2<f64>)> = Vec::new();
    for row in rows.split(text, 3)? {
        let stamp = rows.stamp_ns(&row, 0)?;
        increasing(&rows, row.line, stamp, out.last().map(|c| c.0), true)?;
        let v = rows.number(&row, 1, "speed")?;
        let alpha = rows.number(&row, 2, "steering")?;
        out.push((stamp, Vector2::new(v, alpha)));
    }
    Ok(out)
}

pub fn parse_measurements(
    text: &str,
    path: &Path,
) -> Result<Vec<(u64, RangeBearing)>, DatasetError> {
    let rows = Rows::new(path);
    let mut out: Vec<(u64, RangeBearing)> = Vec::new();
    for row in rows.split(text, 4)? {
        let stamp = rows.stamp_ns(&row, 0)?;
        increasing(&rows, row.line, stamp, out.last().map(|m| m.0), false)?;
        let range_m = rows.number(&row, 1, "range")?;
        let beta = rows.number(&row, 2, "angle")?;
        rows.number(&row, 3, "diameter")?;
        if range_m <= 0.0 {
            return Err(rows.error(row.line, format!("range {range_m} m is not positive")));
        }
        out.push((
            stamp,
            RangeBearing {
                range_m,
                bearing_rad: wrap_angle(beta - FRAC_PI_2),
            },
        ));
    }
    Ok(out)
}

pub fn parse_gps(text: &str, path: &Path) -> Result<Vec<(u64, Vector2<f64>)>, DatasetError> {
    let rows = Rows::new(path);
    let mut out: Vec<(u64, Vector2<f64>)> = Vec::new();
    for row in rows.split(text, 3)? {
        let stamp = rows.stamp_ns(&row, 0)?;
        increasing(&rows, row.line, stamp, out.last().map(|g| g.0), true)?;
        out.push((
            stamp,
            Vector2::new(rows.number(&row, 1, "x")?, rows.number(&row, 2, "y")?),
        ));
    }
    Ok(out)
}

/// Reads the three files of `dir` (each plain or gzipped).
pub fn read(dir: &Path, limits: RangeLimits) -> Result<VictoriaRun, DatasetError> {
    let load = |name: &str| -> Result<(std::path::PathBuf, String), DatasetError> {
        let path = locate(dir, name)?;
        let text = read_text(&path)?;
        Ok((path, text))
    };
    let (p, t) = load("inputs.dat")?;
    let controls = parse_inputs(&t, &p)?;
    let (p, t) = load("measurements.dat")?;
    let detections = parse_measurements(&t, &p)?;
    let (p, t) = load("gps.dat")?;
    let gps = parse_gps(&t, &p)?;
    Ok(assemble(controls, &detections, gps, limits))
}

pub(crate) fn assemble(
    controls: Vec<(u64, Vector2<f64>)>,
    detections: &[(u64, RangeBearing)],
    gps: Vec<(u64, Vector2<f64>)>,
    limits: RangeLimits,
) -> VictoriaRun {
    let mut scans: Vec<(u64, Vec<Observation>)> = Vec::new();
    let mut out_of_range = 0;
    for &(stamp, z) in detections {
        if !(limits.min_m..=limits.max_m).contains(&z.range_m) {
            out_of_range += 1;
            continue;
        }
        let o = Observation {
            landmark_id: UNKNOWN_ID,
            z,
        };
        match scans.last_mut() {
            Some((t, obs)) if *t == stamp => obs.push(o),
            _ => scans.push((stamp, vec![o])),
        }
    }
    let control_stamps_ns = controls.iter().map(|c| c.0).collect();
    let mut inputs = Vec::with_capacity(controls.len() + scans.len());
    let mut scans = scans.into_iter().peekable();
    for (stamp_ns, control) in controls {
        while let Some((t, _)) = scans.peek() {
            if *t >= stamp_ns {
                break;
            }
            let (t, observations) = scans.next().unwrap_or_default();
            inputs.push(Input::Scan {
                stamp_ns: t,
                observations,
            });
        }
        inputs.push(Input::Control { stamp_ns, control });
    }
    for (stamp_ns, observations) in scans {
        inputs.push(Input::Scan {
            stamp_ns,
            observations,
        });
    }
    VictoriaRun {
        inputs,
        control_stamps_ns,
        gps,
        detections: detections.len(),
        detections_out_of_range: out_of_range,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_snippets_and_turns_the_laser_angle_into_a_bearing() {
        let p = Path::new("x");
        let controls = parse_inputs(
            "     0.973      0.000    -0.0035\n     0.998      1.5    0.01\n",
            p,
        )
        .expect("inputs");
        let det = parse_measurements(
            "     0.985   20.46202    1.57080    0.35404\n     0.985   2.0    0.0    0.3\n     0.985   80.0    3.0    0.3\n",
            p,
        )
        .expect("detections");
        assert!((det[0].1.bearing_rad).abs() < 1e-5, "π/2 is straight ahead");
        assert!(
            (det[1].1.bearing_rad + FRAC_PI_2).abs() < 1e-12,
            "0 is the right side"
        );
        let gps = parse_gps("     0.000     -2.023     -1.923\n", p).expect("gps");
        let run = assemble(
            controls,
            &det,
            gps,
            RangeLimits {
                min_m: 1.0,
                max_m: 70.0,
            },
        );
        assert_eq!(run.detections_out_of_range, 1);
        assert_eq!(run.inputs.len(), 3);
        assert!(
            matches!(&run.inputs[1], Input::Scan { observations, .. } if observations.len() == 2)
        );
    }

    #[test]
    fn malformed_lines_name_file_and_line() {
        let err = parse_inputs(
            "0.973 0.0 -0.0035\n0.973 0.0 0.0\n",
            Path::new("inputs.dat"),
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "inputs.dat:2: time does not increase");
        let err = parse_measurements("1.0 2.0 x 0.3\n", Path::new("m.dat")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "m.dat:1: angle \"x\" is not a finite number"
        );
        let err = parse_gps("1.0 2.0\n", Path::new("gps.dat")).unwrap_err();
        assert_eq!(err.to_string(), "gps.dat:1: expected 3 columns, found 2");
    }
}
