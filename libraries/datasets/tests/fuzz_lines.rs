//! A million random and adversarial lines through every reader (MRCLAM odometry,
//! measurements and ground truth; Victoria Park controls, detections and GPS; landmark maps):
//! no panic, and every file is either read or refused with an error that names the file and,
//! for a bad line, its number and the reason.

use kalmap_datasets::DatasetError;
use kalmap_datasets::{mrclam, victoria_park};
use kalmap_ekf::map::{LandmarkMap, MapError};
use std::collections::BTreeMap;
use std::path::Path;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

const NASTY: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "x",
    "0x10",
    "+1",
    "-0",
    "1.",
    ".5",
    ".",
    "99999999999999999999",
    "18446744073709551616",
    "1.0000000001",
    "½",
    "１",
    "1,5",
    "--1",
    "1e",
    "4294967296",
    "-1",
    "0",
    "1e-400",
    "#",
    "\u{0}",
    "\u{feff}1",
];

/// A token: mostly a plausible number for the column (a time stamp first), sometimes anything.
fn token(rng: &mut Rng, stamp: &mut u64, column: usize) -> String {
    match rng.below(40) {
        0 => NASTY[rng.below(NASTY.len() as u64) as usize].to_owned(),
        1 => format!("{}", f64::from_bits(rng.next())),
        2 => format!("{}", rng.next() as i64),
        3 => format!("{}", rng.below(30)),
        _ if column == 0 => {
            *stamp += rng.below(2_000);
            format!("{}.{:03}", *stamp / 1000, *stamp % 1000)
        }
        _ => format!("{:.4}", (rng.below(20_000) as f64 - 10_000.0) / 100.0),
    }
}

/// A line, mostly `width` columns wide.
fn line(rng: &mut Rng, stamp: &mut u64, width: usize) -> String {
    let fields = match rng.below(40) {
        0 => 0,
        1 => rng.below(9) as usize,
        _ => width,
    };
    let sep = [" ", "\t", "  ", " \t "][rng.below(4) as usize];
    let mut l: Vec<String> = (0..fields).map(|c| token(rng, stamp, c)).collect();
    if rng.below(30) == 0 {
        l.insert(0, "#".into());
    }
    let mut text = l.join(sep);
    match rng.below(20) {
        0 => text.push('\r'),
        1 => text.push_str(" # comment"),
        _ => {}
    }
    text
}

/// A reader, its file name and its column count.
type Reader = fn(&str, &Path) -> Result<usize, String>;

fn dataset<T>(r: Result<T, DatasetError>, rows: impl Fn(&T) -> usize) -> Result<usize, String> {
    match r {
        Ok(v) => Ok(rows(&v)),
        Err(e) => {
            // Every refusal names the file; a bad line also its number.
            match &e {
                DatasetError::Malformed { line, .. } => assert!(*line >= 1),
                DatasetError::Invalid { .. } => {}
                other => panic!("unexpected error kind from text: {other}"),
            }
            Err(e.to_string())
        }
    }
}

const READERS: &[(&str, usize, Reader)] = &[
    ("Robot1_Odometry.dat", 3, |t, p| {
        dataset(mrclam::parse_odometry(t, p), |l| l.rows.len())
    }),
    ("Robot1_Measurement.dat", 4, |t, p| {
        dataset(mrclam::parse_measurements(t, p), |m| m.len())
    }),
    ("Robot1_Groundtruth.dat", 4, |t, p| {
        dataset(mrclam::parse_ground_truth(t, p), |g| g.len())
    }),
    ("DRS.txt", 3, |t, p| {
        dataset(victoria_park::parse_inputs(t, p), |v| v.len())
    }),
    ("LASER.txt", 4, |t, p| {
        dataset(victoria_park::parse_measurements(t, p), |v| v.len())
    }),
    ("GPS.txt", 3, |t, p| {
        dataset(victoria_park::parse_gps(t, p), |v| v.len())
    }),
    ("map.txt", 6, |t, p| match LandmarkMap::parse(t, p) {
        Ok(m) => Ok(m.len()),
        Err(e) => {
            assert!(
                matches!(e, MapError::Malformed { line, .. } if line >= 1),
                "{e}"
            );
            Err(e.to_string())
        }
    }),
];

#[test]
fn a_million_dataset_and_map_lines() {
    let started = std::time::Instant::now();
    let mut rng = Rng(0xda7a);
    let mut lines_total = 0u64;
    let mut outcomes: BTreeMap<&str, (u64, u64, u64)> = BTreeMap::new();
    let mut reasons: BTreeMap<String, u64> = BTreeMap::new();
    let mut stamp = 1_248_272_272_000u64;
    while lines_total < 1_000_000 {
        let (name, width, reader) = READERS[rng.below(READERS.len() as u64) as usize];
        let n = 1 + rng.below(30) as usize;
        // Maps also come with 5 columns (MRCLAM's landmark file).
        let width = if width == 6 && rng.below(2) == 0 {
            5
        } else {
            width
        };
        let lines: Vec<String> = (0..n).map(|_| line(&mut rng, &mut stamp, width)).collect();
        lines_total += n as u64;
        let text = lines.join(if rng.below(2) == 0 { "\n" } else { "\r\n" });
        let path = Path::new(name);
        let entry = outcomes.entry(name).or_default();
        match reader(&text, path) {
            Ok(rows) => {
                assert!(rows <= n, "{name}: more rows than lines");
                entry.0 += 1;
            }
            Err(message) => {
                entry.1 += 1;
                assert!(message.starts_with(name), "{message}");
                // `file:line: reason`: the line exists and the reason is not empty.
                let prefix = format!("{name}:");
                if let Some(rest) = message.strip_prefix(&prefix)
                    && let Some((number, reason)) = rest.split_once(": ")
                    && let Ok(line) = number.parse::<usize>()
                {
                    assert!(line <= n, "{message}: line {line} of {n}");
                    assert!(!reason.trim().is_empty(), "{message}");
                    entry.2 += 1;
                    // Group reasons by their wording without the values.
                    let kind: String = reason
                        .split(['"', '('])
                        .next()
                        .unwrap_or("")
                        .trim()
                        .chars()
                        .filter(|c| !c.is_ascii_digit())
                        .collect();
                    *reasons.entry(kind).or_default() += 1;
                }
            }
        }
    }
    eprintln!(
        "{lines_total} lines in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    for (name, (ok, err, with_line)) in &outcomes {
        eprintln!("  {name}: {ok} files read, {err} refused ({with_line} naming a line)");
    }
    for (reason, n) in reasons.iter().filter(|(_, n)| **n >= 100) {
        eprintln!("  reason {reason:?}: {n}");
    }
    assert!(outcomes.values().all(|(ok, err, _)| *ok > 0 && *err > 0));
}
