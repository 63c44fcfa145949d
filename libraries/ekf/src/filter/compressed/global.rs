//! The global update: P brought up to date everywhere, `S_BB − (U ψ) Uᵀ`, `φ Uᵀ` and `P_AA`.

use super::{Compressed, sym};
use crate::covariance::SymmetricCov;
use nalgebra::{DMatrix, DMatrixView};

impl Compressed {
    /// The global update: writes P into `cov` and ends the interval.
    pub fn flush(&mut self, cov: &mut SymmetricCov) {
        if !self.on {
            return;
        }
        self.write_into(cov);
        self.on = false;
        self.global_updates += 1;
    }

    /// P now, in a copy of `cov` (the interval goes on).
    pub fn materialise(&self, cov: &SymmetricCov) -> SymmetricCov {
        let mut now = cov.clone();
        if self.on {
            self.write_into(&mut now);
        }
        now
    }

    /// Writes P now into `cov` (the stored P of the interval's start, grown by its landmarks).
    fn write_into(&self, cov: &mut SymmetricCov) {
        let (n0, k) = (self.n0, self.basis);
        let psi = DMatrix::from_fn(k, k, |r, c| sym(&self.psi, r, c));
        let u = DMatrixView::from_slice(&self.u, n0, k);
        // S_BB −= (U ψ) Uᵀ over the lower triangle, column panel by column panel (rows and
        // columns of A get zero: their rows of U are zero).
        let t = u * &psi;
        crate::filter::downdate::lower_product(cov, n0, t.as_view(), u);
        // P_AB = φ Uᵀ, and P_AA.
        let x = u * self.phi.transpose();
        for i in 0..n0 {
            if self.is_active(i) {
                continue;
            }
            for (s, &a) in self.active.iter().enumerate() {
                cov.set(a, i, x[(i, s)]);
            }
        }
        for (s, &a) in self.active.iter().enumerate() {
            for (t, &b) in self.active.iter().enumerate().take(s + 1) {
                cov.set(a, b, self.paa[(s, t)]);
            }
        }
    }
}
