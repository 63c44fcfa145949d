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

#[cfg(test)]
mod tests {
    use super::*;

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
