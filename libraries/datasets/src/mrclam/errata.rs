//! Known errata of the MRCLAM copies, recognised by their content and corrected while reading
//! (unless asked for the files as published: `Calibration::fix_known_errata`).
//!
//! A copy is recognised by a fingerprint of what its `Barcodes.dat` and
//! `Landmark_Groundtruth.dat` say (the parsed values, so line endings and spacing do not
//! matter); a copy where the erratum has been fixed upstream has another fingerprint and is
//! read as it is.

use super::barcodes::Barcodes;
use kalmap_ekf::LandmarkMap;

/// One erratum: what is wrong, in which copy, and the correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Erratum {
    /// What it is, for reports.
    pub description: &'static str,
    fingerprint: u64,
    /// Two landmark subjects whose barcodes the copy's `Barcodes.dat` swaps.
    swapped_subjects: (u32, u32),
}

/// Dataset1 (2009-07-22) in `data/mrclam/Dataset1`: every robot's slam map matches
/// `Landmark_Groundtruth.dat` to 0.02–0.09 m after a rigid alignment with subjects 11 and 17
/// exchanged, and to 2.2 m without (data/README.md).
pub const KNOWN_ERRATA: &[Erratum] = &[Erratum {
    description: "Dataset1: landmark subjects 11 and 17 swapped between Barcodes.dat and \
                  Landmark_Groundtruth.dat (corrected in Barcodes.dat's mapping)",
    fingerprint: DATASET1_FINGERPRINT,
    swapped_subjects: (11, 17),
}];

const DATASET1_FINGERPRINT: u64 = 0xc13c_6274_de5b_f8e7;

/// FNV-1a over the mapping (sorted by subject) and the landmark truth (sorted by id, positions
/// in tenths of a millimetre).
pub fn fingerprint(barcodes: &Barcodes, landmarks: &LandmarkMap) -> u64 {
    let mut hash = Fnv1a::default();
    let mut pairs: Vec<(u32, u32)> = barcodes.pairs().collect();
    pairs.sort_unstable();
    for (subject, barcode) in pairs {
        hash.write(&subject.to_le_bytes());
        hash.write(&barcode.to_le_bytes());
    }
    let mut truth: Vec<(u32, i64, i64)> = landmarks
        .iter()
        .map(|l| {
            let tenth_mm = |v: f64| (v * 1e4).round() as i64;
            (l.id, tenth_mm(l.position_m[0]), tenth_mm(l.position_m[1]))
        })
        .collect();
    truth.sort_unstable();
    for (id, x, y) in truth {
        hash.write(&id.to_le_bytes());
        hash.write(&x.to_le_bytes());
        hash.write(&y.to_le_bytes());
    }
    hash.0
}

/// Applies the errata that match this copy to `barcodes`; returns them.
pub fn fix_known_errata(barcodes: &mut Barcodes, landmarks: &LandmarkMap) -> Vec<&'static Erratum> {
    let print = fingerprint(barcodes, landmarks);
    let matching: Vec<&'static Erratum> = KNOWN_ERRATA
        .iter()
        .filter(|e| e.fingerprint == print)
        .collect();
    for erratum in &matching {
        let (a, b) = erratum.swapped_subjects;
        barcodes.swap_subjects(a, b);
    }
    matching
}

struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn copy(barcodes: &str, truth: &str) -> (Barcodes, LandmarkMap) {
        (
            Barcodes::parse(barcodes, Path::new("Barcodes.dat")).expect("barcodes"),
            LandmarkMap::parse(truth, Path::new("Landmark_Groundtruth.dat")).expect("truth"),
        )
    }

    const BARCODES: &str = "# Subject #\tBarcode #\n11\t27\n17\t72\n6\t63\n";
    const TRUTH: &str = "11 1.2 3.4 0.001 0.001\n17 -2.5 0.75 0.001 0.001\n6 0 1 0.001 0.001\n";

    #[test]
    fn the_fingerprint_reads_values_not_bytes() {
        let (b, l) = copy(BARCODES, TRUTH);
        let crlf = |t: &str| t.replace('\n', " \r\n");
        let (b2, l2) = copy(&crlf(BARCODES), &crlf(TRUTH));
        assert_eq!(fingerprint(&b, &l), fingerprint(&b2, &l2));
        // A moved landmark or a changed barcode is another copy.
        let (_, moved) = copy(BARCODES, &TRUTH.replace("1.2 3.4", "1.2 3.5"));
        assert_ne!(fingerprint(&b, &l), fingerprint(&b, &moved));
        let (relabelled, _) = copy(&BARCODES.replace("6\t63", "6\t64"), TRUTH);
        assert_ne!(fingerprint(&b, &l), fingerprint(&relabelled, &l));
    }

    #[test]
    fn an_unknown_copy_is_read_as_it_is_and_a_swap_exchanges_two_subjects() {
        let (mut b, l) = copy(BARCODES, TRUTH);
        let before = b.clone();
        assert!(fix_known_errata(&mut b, &l).is_empty());
        assert_eq!(b, before);
        b.swap_subjects(11, 17);
        assert_eq!(
            (b.subject(27), b.subject(72), b.subject(63)),
            (Some(17), Some(11), Some(6))
        );
    }
}
