//! `Barcodes.dat`: subject id → barcode number; it differs between datasets.

use crate::error::DatasetError;
use crate::text::{Rows, read_text};
use std::collections::HashMap;
use std::path::Path;

/// The barcode → subject mapping of one dataset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Barcodes {
    subject_of: HashMap<u32, u32>,
}

impl Barcodes {
    pub fn load(path: &Path) -> Result<Self, DatasetError> {
        Self::parse(&read_text(path)?, path)
    }

    /// Parses `subject barcode` rows; a subject or barcode listed twice is an error.
    pub fn parse(text: &str, path: &Path) -> Result<Self, DatasetError> {
        let rows = Rows::new(path);
        let mut subject_of = HashMap::new();
        let mut subjects = std::collections::HashSet::new();
        for row in rows.split(text, 2)? {
            let subject = rows.integer(&row, 0, "subject")?;
            let barcode = rows.integer(&row, 1, "barcode")?;
            if !subjects.insert(subject) {
                return Err(rows.error(row.line, format!("subject {subject} listed twice")));
            }
            if subject_of.insert(barcode, subject).is_some() {
                return Err(rows.error(row.line, format!("barcode {barcode} listed twice")));
            }
        }
        if subject_of.is_empty() {
            return Err(DatasetError::Invalid {
                path: path.to_path_buf(),
                reason: "no barcodes".into(),
            });
        }
        Ok(Self { subject_of })
    }

    /// The subject carrying `barcode`, if any.
    pub fn subject(&self, barcode: u32) -> Option<u32> {
        self.subject_of.get(&barcode).copied()
    }

    /// Every (subject, barcode) pair, in no particular order.
    pub fn pairs(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.subject_of
            .iter()
            .map(|(&barcode, &subject)| (subject, barcode))
    }

    /// Gives subject `a`'s barcode to `b` and `b`'s to `a` (an erratum's correction).
    pub fn swap_subjects(&mut self, a: u32, b: u32) {
        for subject in self.subject_of.values_mut() {
            if *subject == a {
                *subject = b;
            } else if *subject == b {
                *subject = a;
            }
        }
    }

    pub fn len(&self) -> usize {
        self.subject_of.len()
    }

    pub fn is_empty(&self) -> bool {
        self.subject_of.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_barcodes_to_subjects_and_refuses_duplicates() {
        let text = "# c\r\n# c\r\n  1 \t   5 \r\n  6 \t  90 \r\n";
        let b = Barcodes::parse(text, Path::new("Barcodes.dat")).expect("valid");
        assert_eq!(b.subject(90), Some(6));
        assert_eq!(b.subject(5), Some(1));
        assert_eq!(b.subject(34), None);
        let err = Barcodes::parse("1 5\n2 5\n", Path::new("B.dat")).unwrap_err();
        assert_eq!(err.to_string(), "B.dat:2: barcode 5 listed twice");
        let err = Barcodes::parse("1 5\n1 6\n", Path::new("B.dat")).unwrap_err();
        assert_eq!(err.to_string(), "B.dat:2: subject 1 listed twice");
        let err = Barcodes::parse("1 x\n", Path::new("B.dat")).unwrap_err();
        assert!(err.to_string().contains("B.dat:1: barcode \"x\""), "{err}");
    }
}
