//! Prediction and the observation update within an interval: O(|A|²) on A, O(N·|A₀|) for B's
//! mean and marginals.

use super::{ActiveH, Compressed, POSE_DIM};
use nalgebra::{Matrix2, Matrix3};

impl Compressed {
    /// Prediction: `P_pA ← F P_pA`, `P_pp ← F P_pp Fᵀ + Q`, φ's pose rows ← F φ_pose.
    pub fn predict(&mut self, f: &Matrix3<f64>, q: &Matrix3<f64>) {
        let na = self.active.len();
        for s in POSE_DIM..na {
            let p = nalgebra::Vector3::new(self.paa[(s, 0)], self.paa[(s, 1)], self.paa[(s, 2)]);
            let moved = f * p;
            for r in 0..POSE_DIM {
                self.paa[(r, s)] = moved[r];
                self.paa[(s, r)] = moved[r];
            }
        }
        let p_rr = self.pose_block();
        let new_rr = f * p_rr * f.transpose() + q;
        for r in 0..POSE_DIM {
            for c in 0..POSE_DIM {
                self.paa[(r, c)] = 0.5 * (new_rr[(r, c)] + new_rr[(c, r)]);
            }
        }
        for c in 0..self.basis {
            let p = nalgebra::Vector3::new(self.phi[(0, c)], self.phi[(1, c)], self.phi[(2, c)]);
            let moved = f * p;
            for r in 0..POSE_DIM {
                self.phi[(r, c)] = moved[r];
            }
        }
    }

    /// `W_A = P_AA Hᵀ` and `S = H W_A + R` for H on A.
    pub fn innovation_cov(&mut self, h: &ActiveH, r: &Matrix2<f64>) -> Matrix2<f64> {
        let na = self.active.len();
        for b in 0..2 {
            let w = &mut self.wa[b];
            w.clear();
            w.resize(na, 0.0);
            for (col, hv) in h.columns(b) {
                // Rows above `col` from row `col` of the kept triangle, the rest from its column.
                for (s, x) in w.iter_mut().enumerate().take(col) {
                    *x += self.paa[(col, s)] * hv;
                }
                let column = &self.paa.as_slice()[col * na + col..(col + 1) * na];
                for (x, &p) in w[col..].iter_mut().zip(column) {
                    *x += p * hv;
                }
            }
        }
        let mut s = *r;
        for a in 0..2 {
            for b in 0..2 {
                s[(a, b)] += h
                    .columns(a)
                    .map(|(col, hv)| hv * self.wa[b][col])
                    .sum::<f64>();
            }
        }
        s
    }

    /// The update with gain `S⁻¹` (after [`Self::innovation_cov`]): the mean (all of it) and
    /// every part of the representation.
    pub fn update(&mut self, h: &ActiveH, s_inv: &Matrix2<f64>, nu: &[f64; 2], mean: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { self.update_avx512(h, s_inv, nu, mean) };
        }
        self.update_body(h, s_inv, nu, mean)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn update_avx512(&mut self, h: &ActiveH, s_inv: &Matrix2<f64>, nu: &[f64; 2], m: &mut [f64]) {
        self.update_body(h, s_inv, nu, m)
    }

    #[inline(always)]
    fn update_body(&mut self, h: &ActiveH, s_inv: &Matrix2<f64>, nu: &[f64; 2], m: &mut [f64]) {
        let (n0, k, na) = (self.n0, self.basis, self.active.len());
        let (i00, i01, i11) = (s_inv[(0, 0)], s_inv[(0, 1)], s_inv[(1, 1)]);
        // g = (H φ)ᵀ, |A₀| × 2.
        for b in 0..2 {
            let g = &mut self.g[b];
            g.clear();
            g.resize(k, 0.0);
            for (col, hv) in h.columns(b) {
                for (c, x) in g.iter_mut().enumerate() {
                    *x += hv * self.phi[(col, c)];
                }
            }
        }
        // W_B = U g (rows of A are zero in U), V_B = W_B S⁻¹, B's mean and marginals, a block
        // of rows at a time with its W_B in registers over all basis columns.
        const ROWS: usize = 32;
        for v in self.wb.iter_mut().chain(self.vb.iter_mut()) {
            v.clear();
            v.resize(n0, 0.0);
        }
        let [wb0, wb1] = &mut self.wb;
        let [vb0, vb1] = &mut self.vb;
        let (g0, g1) = (&self.g[0][..], &self.g[1][..]);
        let u = &self.u[..n0 * k];
        let mut r0 = 0;
        while r0 < n0 {
            let len = ROWS.min(n0 - r0);
            let (mut a, mut b) = ([0.0; ROWS], [0.0; ROWS]);
            // The same loop twice: with the block's length known when compiling, its 32 sums stay
            // in registers; the last block is shorter.
            if len == ROWS {
                for c in 0..k {
                    let column = &u[c * n0 + r0..c * n0 + r0 + ROWS];
                    let (x0, x1) = (g0[c], g1[c]);
                    for i in 0..ROWS {
                        a[i] += column[i] * x0;
                        b[i] += column[i] * x1;
                    }
                }
            } else {
                for c in 0..k {
                    let column = &u[c * n0 + r0..c * n0 + r0 + len];
                    let (x0, x1) = (g0[c], g1[c]);
                    for i in 0..len {
                        a[i] += column[i] * x0;
                        b[i] += column[i] * x1;
                    }
                }
            }
            wb0[r0..r0 + len].copy_from_slice(&a[..len]);
            wb1[r0..r0 + len].copy_from_slice(&b[..len]);
            r0 += len;
        }
        let rows = wb0
            .iter()
            .zip(wb1.iter())
            .zip(vb0.iter_mut().zip(vb1.iter_mut()));
        for ((((&a, &b), (v0, v1)), x), d) in rows.zip(m[..n0].iter_mut()).zip(&mut self.diag) {
            *v0 = a * i00 + b * i01;
            *v1 = a * i01 + b * i11;
            *x += *v0 * nu[0] + *v1 * nu[1];
            *d -= a * *v0 + b * *v1;
        }
        let next = wb0[1..].iter().zip(&wb1[1..]);
        for (((&a, &b), (&v0, &v1)), s) in next.zip(vb0.iter().zip(vb1.iter())).zip(&mut self.sub) {
            *s -= a * v0 + b * v1;
        }
        // A: K_A = W_A S⁻¹, the mean, P_AA −= K_A W_Aᵀ (lower triangle), φ −= K_A gᵀ.
        let [wa0, wa1] = &self.wa;
        let [ka0, ka1] = &mut self.ka;
        ka0.clear();
        ka1.clear();
        for s in 0..na {
            ka0.push(wa0[s] * i00 + wa1[s] * i01);
            ka1.push(wa0[s] * i01 + wa1[s] * i11);
        }
        for s in 0..na {
            m[self.active[s]] += ka0[s] * nu[0] + ka1[s] * nu[1];
        }
        let paa = self.paa.as_mut_slice();
        for t in 0..na {
            let column = &mut paa[t * na + t..(t + 1) * na];
            let (x0, x1) = (wa0[t], wa1[t]);
            for ((p, &c0), &c1) in column.iter_mut().zip(&ka0[t..]).zip(&ka1[t..]) {
                *p -= c0 * x0 + c1 * x1;
            }
        }
        let phi = self.phi.as_mut_slice();
        for c in 0..k {
            let column = &mut phi[c * na..(c + 1) * na];
            let (x0, x1) = (g0[c], g1[c]);
            for ((p, &c0), &c1) in column.iter_mut().zip(ka0.iter()).zip(ka1.iter()) {
                *p -= c0 * x0 + c1 * x1;
            }
        }
        // ψ += g S⁻¹ gᵀ (lower triangle).
        let psi = self.psi.as_mut_slice();
        for d in 0..k {
            let (e0, e1) = (g0[d] * i00 + g1[d] * i01, g0[d] * i01 + g1[d] * i11);
            let column = &mut psi[d * k + d..(d + 1) * k];
            for ((p, &a), &b) in column.iter_mut().zip(&g0[d..]).zip(&g1[d..]) {
                *p += a * e0 + b * e1;
            }
        }
    }
}
