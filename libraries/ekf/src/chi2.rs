//! χ² distribution: CDF and quantiles, for gates and consistency bands.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const COEF: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection keeps the approximation in its accurate range.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = COEF[0];
    for (i, c) in COEF.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// Regularised lower incomplete gamma P(a, x).
fn lower_gamma_regularised(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum * log_prefactor.exp()).min(1.0)
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - log_prefactor.exp() * h).max(0.0)
    }
}

/// P(X ≤ x) for X ~ χ²(dof).
pub fn cdf(x: f64, dof: f64) -> f64 {
    lower_gamma_regularised(0.5 * dof, 0.5 * x)
}

/// The `p` quantile of χ²(dof), for 0 < p < 1.
pub fn quantile(p: f64, dof: f64) -> f64 {
    assert!(
        p > 0.0 && p < 1.0 && dof > 0.0,
        "chi2::quantile needs 0 < p < 1 and dof > 0"
    );
    let mut lo = 0.0;
    let mut hi = dof.max(1.0);
    while cdf(hi, dof) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid, dof) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The two-sided band `[q(α/2), q(1 − α/2)] / runs` for the mean of `runs` χ²(dof) samples.
pub fn mean_band(confidence: f64, dof: f64, runs: usize) -> (f64, f64) {
    let alpha = 1.0 - confidence;
    let total = dof * runs as f64;
    (
        quantile(alpha / 2.0, total) / runs as f64,
        quantile(1.0 - alpha / 2.0, total) / runs as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_tabulated_quantiles() {
        // Values from standard χ² tables.
        for (p, dof, expected) in [
            (0.95, 2.0, 5.991_464_547),
            (0.99, 2.0, 9.210_340_372),
            (0.999, 2.0, 13.815_510_56),
            (0.975, 3.0, 9.348_403_61),
            (0.025, 3.0, 0.215_795_283),
            (0.5, 1.0, 0.454_936_423),
            (0.975, 300.0, 349.874_0),
        ] {
            let q = quantile(p, dof);
            assert!(
                (q - expected).abs() < 1e-4 * expected,
                "q({p}, {dof}) = {q}, want {expected}"
            );
        }
    }
}
