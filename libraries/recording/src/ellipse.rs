//! Confidence ellipses of 2-D Gaussians (landmark and robot position marginals), shared by
//! the logger's Foxglove scene and `kalmap plot`.

/// `k²` for a 95 % region of a 2-D Gaussian: the χ²(2) 0.95 quantile, `−2 ln 0.05`.
pub const CHI2_2DOF_95: f64 = 5.991_464_547_107_979;

/// The axes of the `k²` ellipse `{x : xᵀ Σ⁻¹ x ≤ k²}` of a symmetric 2×2 covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    pub center_m: [f64; 2],
    /// Semi-axes (major, minor), m.
    pub semi_axes_m: [f64; 2],
    /// Angle of the major axis from +x, rad.
    pub angle_rad: f64,
}

impl Ellipse {
    /// From a row-major 2×2 covariance (`[xx, xy, yx, yy]`, m²) and `k²`. `None` when a
    /// value is not finite or the matrix is not (numerically) positive semi-definite.
    pub fn from_cov(center_m: [f64; 2], cov_m2: [f64; 4], k2: f64) -> Option<Self> {
        let [a, b1, b2, c] = cov_m2;
        let b = 0.5 * (b1 + b2);
        if !(center_m.iter().chain(&cov_m2).all(|v| v.is_finite()) && k2.is_finite()) {
            return None;
        }
        let mean = 0.5 * (a + c);
        let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let (l1, l2) = (mean + radius, mean - radius);
        // Tiny negative eigenvalues are rounding; clearly negative ones are a broken matrix.
        let tolerance = 1e-12 * l1.abs().max(1e-30);
        if l2 < -tolerance {
            return None;
        }
        Some(Self {
            center_m,
            semi_axes_m: [(k2 * l1).sqrt(), (k2 * l2.max(0.0)).sqrt()],
            angle_rad: 0.5 * (2.0 * b).atan2(a - c),
        })
    }

    /// `n` points on the outline, counter-clockwise, not closing (draw as a loop).
    pub fn outline(&self, n: usize) -> Vec<[f64; 2]> {
        let (s, c) = self.angle_rad.sin_cos();
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                let (u, v) = (self.semi_axes_m[0] * t.cos(), self.semi_axes_m[1] * t.sin());
                [
                    self.center_m[0] + c * u - s * v,
                    self.center_m[1] + s * u + c * v,
                ]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_aligned_and_rotated() {
        let e = Ellipse::from_cov([1.0, 2.0], [4.0, 0.0, 0.0, 1.0], 1.0).expect("psd");
        assert!((e.semi_axes_m[0] - 2.0).abs() < 1e-12);
        assert!((e.semi_axes_m[1] - 1.0).abs() < 1e-12);
        assert!(e.angle_rad.abs() < 1e-12);
        // Covariance of a 2:1 ellipse rotated by 45°.
        let e = Ellipse::from_cov([0.0, 0.0], [2.5, 1.5, 1.5, 2.5], CHI2_2DOF_95).expect("psd");
        assert!((e.angle_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((e.semi_axes_m[0] - (4.0 * CHI2_2DOF_95).sqrt()).abs() < 1e-12);
        // Every outline point lies on xᵀ Σ⁻¹ x = k².
        let det = 2.5 * 2.5 - 1.5 * 1.5;
        for [x, y] in e.outline(16) {
            let q = (2.5 * x * x - 3.0 * x * y + 2.5 * y * y) / det;
            assert!((q - CHI2_2DOF_95).abs() < 1e-9, "{q}");
        }
    }

    #[test]
    fn refuses_broken_matrices() {
        assert!(Ellipse::from_cov([0.0, 0.0], [1.0, 2.0, 2.0, 1.0], 1.0).is_none());
        assert!(Ellipse::from_cov([0.0, f64::NAN], [1.0, 0.0, 0.0, 1.0], 1.0).is_none());
    }
}
