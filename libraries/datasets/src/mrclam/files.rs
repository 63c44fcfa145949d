//! The per-robot MRCLAM files: odometry, measurements, ground truth.

use crate::error::DatasetError;
use crate::interp::PoseTrack;
use crate::text::{Rows, read_text};
use kalmap_ekf::angle::wrap_angle;
use nalgebra::{Vector2, Vector3};
use std::path::Path;

/// Odometry commands `(v_mps, ω_radps)` at non-decreasing stamps, with what was repaired.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OdometryLog {
    /// `(stamp_ns, (v, ω))`; repeated stamps are kept (the later row supersedes).
    pub rows: Vec<(u64, Vector2<f64>)>,
    /// Rows dropped because they were older than the row before them (Dataset9's first row).
    pub out_of_order_dropped: usize,
    /// Rows with the same stamp as the row before them.
    pub repeated_stamps: usize,
}

/// Parses `time v ω` rows. A row older than its predecessor is dropped and counted: in the
/// published files this only happens to the first row (Dataset9, robots 1–4), so more than
/// a handful is treated as a broken file.
pub fn parse_odometry(text: &str, path: &Path) -> Result<OdometryLog, DatasetError> {
    let rows = Rows::new(path);
    let mut log = OdometryLog::default();
    let parsed = rows.split(text, 3)?;
    for (k, row) in parsed.iter().enumerate() {
        let stamp = rows.stamp_ns(row, 0)?;
        let v = rows.number(row, 1, "v")?;
        let w = rows.number(row, 2, "omega")?;
        // The first row is out of order when the second is older.
        if k == 0 && parsed.len() > 1 && rows.stamp_ns(&parsed[1], 0)? < stamp {
            log.out_of_order_dropped += 1;
            continue;
        }
        if let Some(&(last, _)) = log.rows.last() {
            if stamp < last {
                return Err(rows.error(
                    row.line,
                    format!("time goes backwards ({stamp} ns after {last} ns)"),
                ));
            }
            if stamp == last {
                log.repeated_stamps += 1;
            }
        }
        log.rows.push((stamp, Vector2::new(v, w)));
    }
    if log.rows.is_empty() {
        return Err(DatasetError::Invalid {
            path: path.to_path_buf(),
            reason: "no odometry rows".into(),
        });
    }
    Ok(log)
}

pub fn read_odometry(path: &Path) -> Result<OdometryLog, DatasetError> {
    parse_odometry(&read_text(path)?, path)
}

/// One measurement row: `time barcode range bearing`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementRow {
    pub stamp_ns: u64,
    pub barcode: u32,
    pub range_m: f64,
    pub bearing_rad: f64,
}

/// Parses measurement rows; stamps must not decrease. Bearings are wrapped to (−π, π].
pub fn parse_measurements(text: &str, path: &Path) -> Result<Vec<MeasurementRow>, DatasetError> {
    let rows = Rows::new(path);
    let mut out: Vec<MeasurementRow> = Vec::new();
    for row in rows.split(text, 4)? {
        let m = MeasurementRow {
            stamp_ns: rows.stamp_ns(&row, 0)?,
            barcode: rows.integer(&row, 1, "barcode")?,
            range_m: rows.number(&row, 2, "range")?,
            bearing_rad: wrap_angle(rows.number(&row, 3, "bearing")?),
        };
        if m.range_m <= 0.0 {
            return Err(rows.error(row.line, format!("range {} m is not positive", m.range_m)));
        }
        if let Some(last) = out.last()
            && m.stamp_ns < last.stamp_ns
        {
            return Err(rows.error(row.line, "time goes backwards"));
        }
        out.push(m);
    }
    Ok(out)
}

pub fn read_measurements(path: &Path) -> Result<Vec<MeasurementRow>, DatasetError> {
    parse_measurements(&read_text(path)?, path)
}

/// Parses ground truth `time x y θ`; stamps strictly increasing (a repeated stamp with the
/// same pose is skipped, with a different pose it is an error).
pub fn parse_ground_truth(text: &str, path: &Path) -> Result<PoseTrack, DatasetError> {
    let rows = Rows::new(path);
    let mut samples: Vec<(u64, Vector3<f64>)> = Vec::new();
    for row in rows.split(text, 4)? {
        let stamp = rows.stamp_ns(&row, 0)?;
        let pose = Vector3::new(
            rows.number(&row, 1, "x")?,
            rows.number(&row, 2, "y")?,
            wrap_angle(rows.number(&row, 3, "theta")?),
        );
        if let Some(&(last, last_pose)) = samples.last() {
            if stamp < last || (stamp == last && pose != last_pose) {
                return Err(rows.error(row.line, "time does not increase"));
            }
            if stamp == last {
                continue;
            }
        }
        samples.push((stamp, pose));
    }
    if samples.is_empty() {
        return Err(DatasetError::Invalid {
            path: path.to_path_buf(),
            reason: "no ground-truth rows".into(),
        });
    }
    Ok(PoseTrack::new(samples))
}

pub fn read_ground_truth(path: &Path) -> Result<PoseTrack, DatasetError> {
    parse_ground_truth(&read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "# UTIAS\r\n# by\r\n# Data Fomat:\r\n# Time [s] ...\r\n";

    #[test]
    fn odometry_drops_an_out_of_order_first_row_and_counts_repeats() {
        let text = format!(
            "{HEADER}1288971814.620 \t  0.294 \t  0.000 \r\n1288971814.520 \t  0.000 \t  0.000 \r\n\
             1288971814.641 \t  0.1 \t  0.2 \r\n1288971814.641 \t  0.1 \t  0.3 \r\n"
        );
        let log = parse_odometry(&text, Path::new("Robot1_Odometry.dat")).expect("valid");
        assert_eq!(log.out_of_order_dropped, 1);
        assert_eq!(log.repeated_stamps, 1);
        assert_eq!(log.rows.len(), 3);
        assert_eq!(log.rows[0].0, 1_288_971_814_520_000_000);
    }

    #[test]
    fn odometry_refuses_time_going_backwards_later_and_bad_numbers() {
        let err = parse_odometry("1.0 0 0\n2.0 0 0\n1.5 0 0\n", Path::new("o.dat")).unwrap_err();
        assert!(
            err.to_string().starts_with("o.dat:3: time goes backwards"),
            "{err}"
        );
        let err = parse_odometry("1.0 0 0\n2.0 0.1\n", Path::new("o.dat")).unwrap_err();
        assert_eq!(err.to_string(), "o.dat:2: expected 3 columns, found 2");
        let err = parse_odometry("1.0 0 zz\n", Path::new("o.dat")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "o.dat:1: omega \"zz\" is not a finite number"
        );
        let err = parse_odometry("-1.0 0 0\n", Path::new("o.dat")).unwrap_err();
        assert!(
            err.to_string().starts_with("o.dat:1: time \"-1.0\""),
            "{err}"
        );
        assert!(
            parse_odometry(HEADER, Path::new("o.dat")).is_err(),
            "empty file"
        );
    }

    #[test]
    fn measurements_parse_and_refuse_nonpositive_range() {
        let text = format!("{HEADER}1248444189.599 \t  14 \t  3.787 \t -0.257 \r\n");
        let m = parse_measurements(&text, Path::new("m.dat")).expect("valid");
        assert_eq!(m[0].barcode, 14);
        assert_eq!(m[0].stamp_ns, 1_248_444_189_599_000_000);
        let err = parse_measurements("1.0 14 0 0\n", Path::new("m.dat")).unwrap_err();
        assert!(err.to_string().starts_with("m.dat:1: range 0 m"), "{err}");
        let err = parse_measurements("1.0 1.5 2 0\n", Path::new("m.dat")).unwrap_err();
        assert!(err.to_string().contains("barcode \"1.5\""), "{err}");
    }

    #[test]
    fn ground_truth_wraps_and_refuses_disorder() {
        let gt = parse_ground_truth("1.0 0 0 3.5\n1.5 1 1 0\n", Path::new("g.dat")).expect("ok");
        assert!(
            (gt.at(1_000_000_000).expect("in span")[2] - (3.5 - std::f64::consts::TAU)).abs()
                < 1e-12
        );
        let err = parse_ground_truth("1.0 0 0 0\n0.5 0 0 0\n", Path::new("g.dat")).unwrap_err();
        assert_eq!(err.to_string(), "g.dat:2: time does not increase");
    }
}
