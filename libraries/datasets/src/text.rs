//! Reading whitespace-separated numeric text files, gzip or plain.

use crate::error::DatasetError;
use crate::stamp::parse_seconds_ns;
use flate2::read::GzDecoder;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Finds `dir/name`, else `dir/name.gz`.
pub fn locate(dir: &Path, name: &str) -> Result<PathBuf, DatasetError> {
    let plain = dir.join(name);
    if plain.is_file() {
        return Ok(plain);
    }
    let gz = dir.join(format!("{name}.gz"));
    if gz.is_file() {
        return Ok(gz);
    }
    Err(DatasetError::Missing {
        dir: dir.to_path_buf(),
        name: name.to_string(),
    })
}

/// The whole text of a file, decompressed when its name ends in `.gz`. A truncated or corrupt
/// gzip stream is an error, never a shorter text.
pub fn read_text(path: &Path) -> Result<String, DatasetError> {
    let io = |reason| DatasetError::Io {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    let mut text = String::new();
    if path.extension().is_some_and(|e| e == "gz") {
        GzDecoder::new(bytes.as_slice())
            .read_to_string(&mut text)
            .map_err(io)?;
    } else {
        text = String::from_utf8(bytes)
            .map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
    }
    Ok(text)
}

/// One data line: its 1-based number and its fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Row<'a> {
    pub line: usize,
    pub fields: Vec<&'a str>,
}

/// Cursor over the data lines of one file, for parse errors that name the file and line.
pub struct Rows<'a> {
    path: &'a Path,
}

impl<'a> Rows<'a> {
    pub fn new(path: &'a Path) -> Self {
        Self { path }
    }

    pub fn error(&self, line: usize, reason: impl Into<String>) -> DatasetError {
        DatasetError::Malformed {
            path: self.path.to_path_buf(),
            line,
            reason: reason.into(),
        }
    }

    /// Splits `text` into data rows of exactly `columns` fields. `#` lines and blank lines
    /// (including CR LF endings and trailing blanks) are skipped.
    pub fn split<'t>(&self, text: &'t str, columns: usize) -> Result<Vec<Row<'t>>, DatasetError> {
        let mut rows = Vec::new();
        for (index, raw) in text.lines().enumerate() {
            let content = raw.trim();
            if content.is_empty() || content.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = content.split_whitespace().collect();
            if fields.len() != columns {
                return Err(self.error(
                    index + 1,
                    format!("expected {columns} columns, found {}", fields.len()),
                ));
            }
            rows.push(Row {
                line: index + 1,
                fields,
            });
        }
        Ok(rows)
    }

    /// A finite number in column `col` (0-based) named `what`.
    pub fn number(&self, row: &Row<'_>, col: usize, what: &str) -> Result<f64, DatasetError> {
        let field = row.fields[col];
        match field.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(row.line, format!("{what} {field:?} is not a finite number"))),
        }
    }

    /// A non-negative integer in column `col`.
    pub fn integer(&self, row: &Row<'_>, col: usize, what: &str) -> Result<u32, DatasetError> {
        let field = row.fields[col];
        field.parse::<u32>().map_err(|_| {
            self.error(
                row.line,
                format!("{what} {field:?} is not a non-negative integer"),
            )
        })
    }

    /// A time stamp in decimal seconds in column `col`, as nanoseconds.
    pub fn stamp_ns(&self, row: &Row<'_>, col: usize) -> Result<u64, DatasetError> {
        parse_seconds_ns(row.fields[col]).map_err(|reason| self.error(row.line, reason))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_crlf_blank_tab_lines_and_skips_comments() {
        let rows = Rows::new(Path::new("f.dat"));
        let text = "# header\r\n1248272272.841 \t  0.074 \t  0.229 \r\n\r\n  2 \t 3 \t 4 \r\n";
        let parsed = rows.split(text, 3).expect("valid");
        assert_eq!(parsed.len(), 2);
        assert_eq!(parsed[0].line, 2);
        assert_eq!(parsed[1].fields, vec!["2", "3", "4"]);
        let err = rows.split("1 2 3\n1 2\n", 3).unwrap_err();
        assert_eq!(err.to_string(), "f.dat:2: expected 3 columns, found 2");
    }

    #[test]
    fn numbers_must_be_finite() {
        let rows = Rows::new(Path::new("f.dat"));
        let parsed = rows.split("1 nan x\n", 3).expect("three fields");
        assert!(rows.number(&parsed[0], 1, "v").is_err());
        let err = rows.number(&parsed[0], 2, "omega").unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.dat:1: omega \"x\" is not a finite number"
        );
    }

    #[test]
    fn truncated_gzip_is_an_error() {
        use std::io::Write;
        let dir = std::env::temp_dir().join(format!("kalmap-datasets-gz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("t.dat.gz");
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        enc.write_all("1 2 3\n".repeat(1000).as_bytes())
            .expect("compress");
        let bytes = enc.finish().expect("finish");
        std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("write");
        assert!(read_text(&path).is_err());
        std::fs::write(&path, &bytes).expect("write");
        assert_eq!(read_text(&path).expect("whole").lines().count(), 1000);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
