//! A stamped pose track (ground truth) interpolated at arbitrary times: x, y linearly, θ on the
//! circle (along the shorter arc), across gaps of any length.

use kalmap_ekf::angle::wrap_angle;
use nalgebra::Vector3;

/// Poses `(x_m, y_m, θ_rad)` at strictly increasing stamps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseTrack {
    stamps_ns: Vec<u64>,
    poses: Vec<Vector3<f64>>,
}

impl PoseTrack {
    /// Builds a track; samples must be in strictly increasing stamp order (the readers check).
    pub fn new(samples: Vec<(u64, Vector3<f64>)>) -> Self {
        debug_assert!(samples.windows(2).all(|w| w[0].0 < w[1].0));
        let (stamps_ns, poses) = samples.into_iter().unzip();
        Self { stamps_ns, poses }
    }

    pub fn len(&self) -> usize {
        self.stamps_ns.len()
    }

    pub fn is_empty(&self) -> bool {
        self.stamps_ns.is_empty()
    }

    /// First and last stamp.
    pub fn span_ns(&self) -> Option<(u64, u64)> {
        Some((*self.stamps_ns.first()?, *self.stamps_ns.last()?))
    }

    /// The samples in order.
    pub fn samples(&self) -> impl Iterator<Item = (u64, Vector3<f64>)> + '_ {
        self.stamps_ns
            .iter()
            .copied()
            .zip(self.poses.iter().copied())
    }

    /// The largest gap between consecutive samples, in ns.
    pub fn largest_gap_ns(&self) -> u64 {
        self.stamps_ns
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0)
    }

    /// The pose at `stamp_ns`; `None` outside the span.
    pub fn at(&self, stamp_ns: u64) -> Option<Vector3<f64>> {
        let (first, last) = self.span_ns()?;
        if stamp_ns < first || stamp_ns > last {
            return None;
        }
        let i = self.stamps_ns.partition_point(|&s| s <= stamp_ns);
        // stamps[i-1] <= stamp_ns < stamps[i] (or i == len at the last sample).
        let lo = i - 1;
        if lo + 1 == self.len() || self.stamps_ns[lo] == stamp_ns {
            return Some(self.poses[lo]);
        }
        let (t0, t1) = (self.stamps_ns[lo], self.stamps_ns[lo + 1]);
        let u = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
        let (p0, p1) = (self.poses[lo], self.poses[lo + 1]);
        let dtheta = wrap_angle(p1[2] - p0[2]);
        Some(Vector3::new(
            p0[0] + u * (p1[0] - p0[0]),
            p0[1] + u * (p1[1] - p0[1]),
            wrap_angle(p0[2] + u * dtheta),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn interpolates_linearly_and_on_the_circle() {
        let track = PoseTrack::new(vec![
            (1_000, Vector3::new(0.0, 0.0, PI - 0.1)),
            (3_000, Vector3::new(2.0, -4.0, -PI + 0.1)),
        ]);
        let mid = track.at(2_000).expect("inside");
        assert!((mid[0] - 1.0).abs() < 1e-12 && (mid[1] + 2.0).abs() < 1e-12);
        // Across ±π the short way: the midpoint heading is π, not 0.
        assert!((mid[2] - PI).abs() < 1e-12, "{}", mid[2]);
        assert_eq!(track.at(999), None);
        assert_eq!(track.at(3_001), None);
        assert_eq!(track.at(3_000), Some(Vector3::new(2.0, -4.0, -PI + 0.1)));
        assert_eq!(track.largest_gap_ns(), 2_000);
    }
}
