//! Rigid 2-D alignment (rotation + translation, no scale) of an estimated map to the truth,
//! in closed form (2-D Kabsch / Umeyama without scale).

use nalgebra::{Matrix2, Vector2};

/// The rotation angle and translation that map `estimated` onto `truth` in the least-squares
/// sense, and the RMSE after applying them. `None` with fewer than two pairs.
pub fn rigid_align(pairs: &[(Vector2<f64>, Vector2<f64>)]) -> Option<(f64, Vector2<f64>, f64)> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean_e = pairs.iter().map(|p| p.0).sum::<Vector2<f64>>() / n;
    let mean_t = pairs.iter().map(|p| p.1).sum::<Vector2<f64>>() / n;
    let (mut sin_acc, mut cos_acc) = (0.0, 0.0);
    for (e, t) in pairs {
        let (a, b) = (e - mean_e, t - mean_t);
        cos_acc += a.dot(&b);
        sin_acc += a[0] * b[1] - a[1] * b[0];
    }
    let angle = sin_acc.atan2(cos_acc);
    let (s, c) = angle.sin_cos();
    let rot = Matrix2::new(c, -s, s, c);
    let translation = mean_t - rot * mean_e;
    let sse: f64 = pairs
        .iter()
        .map(|(e, t)| (rot * e + translation - t).norm_squared())
        .sum();
    Some((angle, translation, (sse / n).sqrt()))
}

/// How an estimated map sits against the truth: what a rigid alignment takes out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapAlignment {
    /// How far the estimated map is turned against the truth, about its centroid (counter-
    /// clockwise positive, wrapped to (−π, π]).
    pub rotation_rad: f64,
    /// The estimated map's centroid minus the truth's.
    pub offset_m: Vector2<f64>,
    /// The RMSE left after the alignment.
    pub aligned_rmse_m: f64,
}

/// [`rigid_align`] as the map's rotation and offset against the truth; `None` with fewer than
/// two pairs.
pub fn map_alignment(pairs: &[(Vector2<f64>, Vector2<f64>)]) -> Option<MapAlignment> {
    let (angle, _, aligned_rmse_m) = rigid_align(pairs)?;
    let n = pairs.len() as f64;
    let offset_sum: Vector2<f64> = pairs.iter().map(|(e, t)| e - t).sum();
    Some(MapAlignment {
        // The alignment turns the estimate onto the truth: the estimate is turned the other way.
        rotation_rad: kalmap_ekf::angle::wrap_angle(-angle),
        offset_m: offset_sum / n,
        aligned_rmse_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_turned_and_moved_reports_by_how_much() {
        let truth = [
            Vector2::new(0.0, 0.0),
            Vector2::new(4.0, 0.0),
            Vector2::new(2.0, 3.0),
        ];
        let centroid = (truth[0] + truth[1] + truth[2]) / 3.0;
        // The estimate: the truth turned 5° counter-clockwise about its centroid, then moved.
        let (s, c) = 5f64.to_radians().sin_cos();
        let rot = Matrix2::new(c, -s, s, c);
        let moved = Vector2::new(0.3, -0.4);
        let pairs: Vec<_> = truth
            .iter()
            .map(|t| (rot * (t - centroid) + centroid + moved, *t))
            .collect();
        let a = map_alignment(&pairs).expect("three pairs");
        assert!((a.rotation_rad - 5f64.to_radians()).abs() < 1e-12);
        assert!((a.offset_m - moved).norm() < 1e-12);
        assert!(a.aligned_rmse_m < 1e-12);
        assert!(map_alignment(&pairs[..1]).is_none());
    }

    #[test]
    fn recovers_a_rigid_motion_exactly() {
        let truth = [
            Vector2::new(0.0, 0.0),
            Vector2::new(3.0, 1.0),
            Vector2::new(-1.0, 4.0),
        ];
        let (s, c) = 0.7f64.sin_cos();
        let rot = Matrix2::new(c, -s, s, c);
        let shift = Vector2::new(2.0, -5.0);
        // estimated = R⁻¹ (truth − shift)
        let pairs: Vec<_> = truth
            .iter()
            .map(|t| (rot.transpose() * (t - shift), *t))
            .collect();
        let (angle, translation, rmse) = rigid_align(&pairs).expect("three pairs");
        assert!((angle - 0.7).abs() < 1e-12);
        assert!((translation - shift).norm() < 1e-12);
        assert!(rmse < 1e-12);
        assert!(rigid_align(&pairs[..1]).is_none());
    }
}
