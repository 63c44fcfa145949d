//! The start heading from GPS: the rotation that best lays the estimated trajectory of a
//! start-up window onto the GPS fixes of that window.
//!
//! SLAM cannot observe the global heading: the map is rotated by whatever the start heading is
//! wrong by, and a position 300 m from the start is off by 5 m per degree. A chord between two
//! early fixes is only as good as those two fixes (about 1 m of GPS error over a few tens of
//! metres: degrees). The filter's own trajectory is locally consistent (the landmarks hold its
//! drift), so fitting it to every fix of the window averages the GPS error down, and the window
//! can be long enough for the fit to be certain, however the vehicle turned in it.
//!
//! The fit is a 2-D Procrustes fit (rotation and translation, no scale), trimmed once per
//! iteration of residuals beyond 3× the median (GPS glitches, multipath). Only the rotation is
//! used: the start position is the fix at the start.

use nalgebra::{Rotation2, Vector2};

/// A fitted rotation of the trajectory onto the fixes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingAlignment {
    /// Rotation to add to the start heading, rad.
    pub rotation_rad: f64,
    /// Its standard deviation from the residuals and the trajectory's extent, rad (white GPS
    /// error assumed, so optimistic when the GPS error is correlated in time).
    pub sigma_rad: f64,
    /// Fixes kept after trimming, of `fixes`.
    pub kept: usize,
    pub fixes: usize,
    /// RMS residual of the kept fixes, m.
    pub rms_m: f64,
}

/// Fewer fixes than this, or a trajectory spanning less than [`MIN_EXTENT_M`], fix nothing.
const MIN_FIXES: usize = 10;
const MIN_EXTENT_M: f64 = 10.0;
const TRIM_FACTOR: f64 = 3.0;
const ITERATIONS: usize = 3;

/// Fits the rotation taking `estimated[i]` onto `gps[i]` (pairs at the same stamps); `None`
/// when there are too few pairs or the trajectory barely moved.
pub fn fit(estimated: &[Vector2<f64>], gps: &[Vector2<f64>]) -> Option<HeadingAlignment> {
    let n = estimated.len().min(gps.len());
    if n < MIN_FIXES {
        return None;
    }
    let mut keep = vec![true; n];
    let mut result = None;
    for _ in 0..ITERATIONS {
        let kept: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
        if kept.len() < MIN_FIXES {
            break;
        }
        let mean = |v: &[Vector2<f64>]| {
            kept.iter().map(|&i| v[i]).sum::<Vector2<f64>>() / kept.len() as f64
        };
        let (x_mean, g_mean) = (mean(estimated), mean(gps));
        let (mut dot, mut cross, mut spread) = (0.0, 0.0, 0.0);
        for &i in &kept {
            let (x, g) = (estimated[i] - x_mean, gps[i] - g_mean);
            dot += x.dot(&g);
            cross += x[0] * g[1] - x[1] * g[0];
            spread += x.norm_squared();
        }
        if spread.sqrt() < MIN_EXTENT_M {
            return None;
        }
        let rotation = Rotation2::new(cross.atan2(dot));
        // Every pair's, the trimmed ones too: the next iteration may take them back.
        let residuals: Vec<f64> = (0..n)
            .map(|i| ((gps[i] - g_mean) - rotation * (estimated[i] - x_mean)).norm())
            .collect();
        let sum_sq: f64 = kept.iter().map(|&i| residuals[i].powi(2)).sum();
        let rms_m = (sum_sq / kept.len() as f64).sqrt();
        result = Some(HeadingAlignment {
            rotation_rad: rotation.angle(),
            // Per-axis σ of a fix over the trajectory's RMS lever arm.
            sigma_rad: (rms_m / std::f64::consts::SQRT_2) / spread.sqrt(),
            kept: kept.len(),
            fixes: n,
            rms_m,
        });
        let mut sorted: Vec<f64> = kept.iter().map(|&i| residuals[i]).collect();
        sorted.sort_by(f64::total_cmp);
        let limit = TRIM_FACTOR * sorted[sorted.len() / 2];
        for (k, r) in keep.iter_mut().zip(&residuals) {
            *k = *r <= limit;
        }
    }
    result
}

/// The trajectory's positions at `stamps_ns`, linearly interpolated between `track` samples
/// (stamp order); stamps outside the track are skipped, with their fixes.
pub fn pairs_at(
    track: &[(u64, Vector2<f64>)],
    fixes: &[(u64, Vector2<f64>)],
) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let mut estimated = Vec::new();
    let mut gps = Vec::new();
    for &(t, g) in fixes {
        let k = track.partition_point(|s| s.0 < t);
        let Some(&(t1, p1)) = track.get(k) else {
            continue;
        };
        let p = if t1 == t {
            p1
        } else if let Some(&(t0, p0)) = k.checked_sub(1).and_then(|j| track.get(j)) {
            p0 + (p1 - p0) * ((t - t0) as f64 / (t1 - t0) as f64)
        } else {
            continue;
        };
        estimated.push(p);
        gps.push(g);
    }
    (estimated, gps)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path that turns, rotated by `angle` and shifted, with ±`noise_m` of deterministic
    /// "GPS" error and one glitch.
    fn rotated_path(angle: f64, noise_m: f64) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
        let rotation = Rotation2::new(angle);
        let path: Vec<Vector2<f64>> = (0..200)
            .map(|i| {
                let s = i as f64 * 0.5;
                Vector2::new(s, 0.02 * s * s)
            })
            .collect();
        let mut gps: Vec<Vector2<f64>> = path
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let wiggle = if i % 2 == 0 { noise_m } else { -noise_m };
                rotation * p + Vector2::new(3.0 + wiggle, -1.0 - wiggle)
            })
            .collect();
        gps[50] += Vector2::new(40.0, -25.0);
        (path, gps)
    }

    #[test]
    fn finds_the_rotation_through_noise_and_a_glitch() {
        let (path, gps) = rotated_path(0.05, 0.8);
        let fit = fit(&path, &gps).expect("fits");
        assert!((fit.rotation_rad - 0.05).abs() < 2e-3, "{fit:?}");
        assert!(fit.kept < fit.fixes, "the glitch is trimmed: {fit:?}");
        assert!(fit.sigma_rad > 0.0 && fit.sigma_rad < 0.01, "{fit:?}");
    }

    #[test]
    fn exact_data_give_the_exact_rotation() {
        let (path, mut gps) = rotated_path(-0.3, 0.0);
        gps[50] = Rotation2::new(-0.3) * path[50] + Vector2::new(3.0, -1.0);
        let fit = fit(&path, &gps).expect("fits");
        assert!((fit.rotation_rad + 0.3).abs() < 1e-12, "{fit:?}");
        assert!(fit.rms_m < 1e-9);
    }

    #[test]
    fn a_standing_vehicle_fixes_nothing() {
        let still = vec![Vector2::new(1.0, 2.0); 50];
        let gps: Vec<_> = (0..50)
            .map(|i| Vector2::new(1.0 + 0.1 * i as f64 % 0.7, 2.0))
            .collect();
        assert_eq!(fit(&still, &gps), None);
        assert_eq!(fit(&still[..5], &gps[..5]), None);
    }

    #[test]
    fn pairs_interpolate_inside_the_track_only() {
        let track = [(10, Vector2::new(0.0, 0.0)), (20, Vector2::new(10.0, 2.0))];
        let fixes = [
            (5, Vector2::new(9.0, 9.0)),
            (15, Vector2::new(1.0, 1.0)),
            (20, Vector2::new(2.0, 2.0)),
            (25, Vector2::new(3.0, 3.0)),
        ];
        let (estimated, gps) = pairs_at(&track, &fixes);
        assert_eq!(
            estimated,
            vec![Vector2::new(5.0, 1.0), Vector2::new(10.0, 2.0)]
        );
        assert_eq!(gps, vec![Vector2::new(1.0, 1.0), Vector2::new(2.0, 2.0)]);
    }
}
