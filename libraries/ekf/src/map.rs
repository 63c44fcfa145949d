//! Landmark maps and prior files.
//!
//! Text format: whitespace-separated, `#` starts a comment, one landmark per line:
//! `id x_m y_m var_xx var_xy var_yy` (covariance in m²). MRCLAM's `Landmark_Groundtruth.dat`
//! lines `id x_m y_m sigma_x_m sigma_y_m` are accepted too (σ are standard deviations).

use nalgebra::{Matrix2, Vector2};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One landmark of a map or prior: position and its 2×2 covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapLandmark {
    pub id: u32,
    pub position_m: Vector2<f64>,
    pub cov_m2: Matrix2<f64>,
}

/// A set of landmarks keyed by id (ordered, so iteration is deterministic).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LandmarkMap {
    landmarks: BTreeMap<u32, MapLandmark>,
}

#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read map file {path}: {reason}")]
    Io {
        path: PathBuf,
        reason: std::io::Error,
    },
    #[error("{path}:{line}: {reason}")]
    Malformed {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("landmark {id}: covariance [{xx}, {xy}; {xy}, {yy}] is not positive semi-definite")]
    NotPsd { id: u32, xx: f64, xy: f64, yy: f64 },
}

/// Checks that a 2×2 covariance is finite and positive semi-definite.
pub fn check_covariance(id: u32, cov: &Matrix2<f64>) -> Result<(), MapError> {
    let (xx, xy, yy) = (cov[(0, 0)], cov[(0, 1)], cov[(1, 1)]);
    let symmetric = (cov[(0, 1)] - cov[(1, 0)]).abs() <= 1e-12 * (xx.abs() + yy.abs()).max(1e-300);
    let finite = cov.iter().all(|v| v.is_finite());
    // A tiny negative determinant from rounding of a rank-deficient matrix is still PSD.
    let det_ok = xx * yy - xy * xy >= -1e-12 * (xx * yy).abs().max(1e-300);
    if !(finite && symmetric && xx >= 0.0 && yy >= 0.0 && det_ok) {
        return Err(MapError::NotPsd { id, xx, xy, yy });
    }
    Ok(())
}

impl LandmarkMap {
    pub fn new() -> Self {
        Self::default()
    }

    /// Inserts or replaces a landmark; refuses a covariance that is not PSD.
    pub fn insert(&mut self, landmark: MapLandmark) -> Result<(), MapError> {
        check_covariance(landmark.id, &landmark.cov_m2)?;
        if !(landmark.position_m.iter().all(|v| v.is_finite())) {
            return Err(MapError::NotPsd {
                id: landmark.id,
                xx: f64::NAN,
                xy: f64::NAN,
                yy: f64::NAN,
            });
        }
        self.landmarks.insert(landmark.id, landmark);
        Ok(())
    }

    pub fn get(&self, id: u32) -> Option<&MapLandmark> {
        self.landmarks.get(&id)
    }

    pub fn len(&self) -> usize {
        self.landmarks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = &MapLandmark> {
        self.landmarks.values()
    }

    /// Keeps only the landmarks whose id is in `ids`.
    pub fn retain_ids(&mut self, ids: &[u32]) {
        self.landmarks.retain(|id, _| ids.contains(id));
    }

    /// Reads a map or prior file.
    pub fn load(path: &Path) -> Result<Self, MapError> {
        let text = std::fs::read_to_string(path).map_err(|reason| MapError::Io {
            path: path.to_path_buf(),
            reason,
        })?;
        Self::parse(&text, path)
    }

    /// Parses map text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, MapError> {
        let mut map = Self::new();
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let malformed = |reason: String| MapError::Malformed {
                path: path.to_path_buf(),
                line,
                reason,
            };
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let fields: Vec<&str> = content.split_whitespace().collect();
            let id: u32 = fields[0].parse().map_err(|_| {
                malformed(format!(
                    "landmark id {:?} is not a non-negative integer",
                    fields[0]
                ))
            })?;
            let mut numbers = Vec::with_capacity(5);
            for field in &fields[1..] {
                let value: f64 = field
                    .parse()
                    .map_err(|_| malformed(format!("{field:?} is not a number")))?;
                if !value.is_finite() {
                    return Err(malformed(format!("{field:?} is not finite")));
                }
                numbers.push(value);
            }
            let cov = match numbers.as_slice() {
                [_, _, xx, xy, yy] => Matrix2::new(*xx, *xy, *xy, *yy),
                [_, _, sx, sy] => {
                    if *sx < 0.0 || *sy < 0.0 {
                        return Err(malformed("standard deviations must be non-negative".into()));
                    }
                    Matrix2::new(sx * sx, 0.0, 0.0, sy * sy)
                }
                _ => {
                    return Err(malformed(format!(
                        "expected `id x_m y_m var_xx var_xy var_yy` or `id x_m y_m sigma_x sigma_y`, found {} fields",
                        fields.len()
                    )));
                }
            };
            if map.landmarks.contains_key(&id) {
                return Err(malformed(format!("landmark {id} appears twice")));
            }
            let position_m = Vector2::new(numbers[0], numbers[1]);
            check_covariance(id, &cov).map_err(|e| malformed(e.to_string()))?;
            map.landmarks.insert(
                id,
                MapLandmark {
                    id,
                    position_m,
                    cov_m2: cov,
                },
            );
        }
        Ok(map)
    }

    /// Writes the map in the six-column format; floats in shortest round-trip form.
    pub fn to_text(&self) -> String {
        let mut out = String::from("# id x_m y_m var_xx var_xy var_yy\n");
        for l in self.iter() {
            let c = &l.cov_m2;
            let _ = writeln!(
                out,
                "{} {:?} {:?} {:?} {:?} {:?}",
                l.id,
                l.position_m[0],
                l.position_m[1],
                c[(0, 0)],
                0.5 * (c[(0, 1)] + c[(1, 0)]),
                c[(1, 1)]
            );
        }
        out
    }

    pub fn save(&self, path: &Path) -> Result<(), MapError> {
        std::fs::write(path, self.to_text()).map_err(|reason| MapError::Io {
            path: path.to_path_buf(),
            reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_formats_and_round_trips() {
        let text = "# comment\n1 1.5 -2 0.01 0.001 0.02\n\n7 3 4 0.1 0.2 # mrclam style\n";
        let map = LandmarkMap::parse(text, Path::new("m.txt")).expect("valid map");
        assert_eq!(map.len(), 2);
        assert!((map.get(7).expect("id 7").cov_m2[(1, 1)] - 0.04).abs() < 1e-15);
        let again = LandmarkMap::parse(&map.to_text(), Path::new("again")).expect("round trip");
        assert_eq!(map, again);
    }

    #[test]
    fn errors_name_file_line_and_reason() {
        let err =
            LandmarkMap::parse("1 0 0 1 0 1\n2 0 zero 1 0 1\n", Path::new("bad.txt")).unwrap_err();
        assert_eq!(err.to_string(), "bad.txt:2: \"zero\" is not a number");
        let err = LandmarkMap::parse("3 0 0 1 2 1\n", Path::new("npsd.txt")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("npsd.txt:1: landmark 3: covariance"),
            "{err}"
        );
        let err = LandmarkMap::parse("3 0 0 1\n", Path::new("short.txt")).unwrap_err();
        assert!(err.to_string().contains("found 4 fields"), "{err}");
        let err = LandmarkMap::parse("-3 0 0 1 0 1\n", Path::new("neg.txt")).unwrap_err();
        assert!(
            err.to_string().contains("not a non-negative integer"),
            "{err}"
        );
    }
}
