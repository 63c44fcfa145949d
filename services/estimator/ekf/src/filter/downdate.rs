//! Covariance downdates `P ← P − U Vᵀ` over the stored lower triangle.
//!
//! Both kernels make one pass over the triangle, each element read and written once. Rank 2 (one
//! observation) is a plain loop, memory-bound; rank 2m (a batch of m observations) is
//! compute-bound, so it goes through a blocked matrix product (nalgebra's `gemm`, which calls
//! `matrixmultiply` with runtime SIMD dispatch) column panel by column panel.

use crate::covariance::SymmetricCov;
use nalgebra::{DMatrixView, DMatrixViewMut};

/// `P[i][j] −= a[i]·va[j] + b[i]·vb[j]` for `i ≥ j`. The caller makes `a vaᵀ + b vbᵀ` symmetric.
///
/// Four columns at a time share each load of `a[i]`, `b[i]`, so the loop is bound by streaming
/// P rather than by re-reading the factors.
pub(crate) fn rank2(p: &mut SymmetricCov, a: &[f64], b: &[f64], va: &[f64], vb: &[f64]) {
    const GROUP: usize = 4;
    let n = p.dim();
    assert!(a.len() == n && b.len() == n && va.len() == n && vb.len() == n);
    let (data, cap) = p.storage_mut();
    let update = |column: &mut [f64], rows: std::ops::Range<usize>, j: usize| {
        let (cj, dj) = (va[j], vb[j]);
        let column = &mut column[rows.clone()];
        for ((x, &ai), &bi) in column.iter_mut().zip(&a[rows.clone()]).zip(&b[rows]) {
            *x -= ai * cj + bi * dj;
        }
    };
    let mut j = 0;
    while j + GROUP <= n {
        let [c0, c1, c2, c3] = data[j * cap..(j + GROUP) * cap]
            .get_disjoint_mut([0..cap, cap..2 * cap, 2 * cap..3 * cap, 3 * cap..4 * cap])
            .expect("four whole columns");
        // The group's own small triangle, then the rows below it for all four columns at once.
        for (k, column) in [&mut *c0, &mut *c1, &mut *c2, &mut *c3]
            .into_iter()
            .enumerate()
        {
            update(column, j + k..j + GROUP, j + k);
        }
        let below = j + GROUP..n;
        let (v, w) = (&va[j..j + GROUP], &vb[j..j + GROUP]);
        let rows = c0[below.clone()]
            .iter_mut()
            .zip(&mut c1[below.clone()])
            .zip(&mut c2[below.clone()])
            .zip(&mut c3[below.clone()])
            .zip(&a[below.clone()])
            .zip(&b[below]);
        for (((((x0, x1), x2), x3), &ai), &bi) in rows {
            *x0 -= ai * v[0] + bi * w[0];
            *x1 -= ai * v[1] + bi * w[1];
            *x2 -= ai * v[2] + bi * w[2];
            *x3 -= ai * v[3] + bi * w[3];
        }
        j += GROUP;
    }
    for j in j..n {
        update(&mut data[j * cap..(j + 1) * cap], j..n, j);
    }
}

/// Column panel width of the blocked downdate: wide enough that the diagonal blocks' wasted
/// upper halves are a few per cent, narrow enough to keep the packed operand in cache.
const PANEL: usize = 128;

/// `P −= U Uᵀ` for `U` given column-major (`n × k`, leading dimension `n`).
pub(crate) fn symmetric_rank_k(p: &mut SymmetricCov, u: &[f64], k: usize) {
    let n = p.dim();
    assert!(u.len() >= n * k, "U is n × k");
    if n == 0 || k == 0 {
        return;
    }
    let (data, cap) = p.storage_mut();
    let mut j0 = 0;
    while j0 < n {
        let width = PANEL.min(n - j0);
        let rows = n - j0;
        // Rows j0.. of columns j0..j0+width: the panel's triangle plus everything below it. The
        // product also fills the panel's upper corner, which the storage never reads.
        let mut c = DMatrixViewMut::from_slice_with_strides_mut(
            &mut data[j0 * cap + j0..],
            rows,
            width,
            1,
            cap,
        );
        let a = DMatrixView::from_slice_with_strides(&u[j0..n * k], rows, k, 1, n);
        let b = DMatrixView::from_slice_with_strides(&u[j0..n * k], k, width, n, 1);
        c.gemm(-1.0, &a, &b, 1.0);
        j0 += width;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn spd(n: usize) -> SymmetricCov {
        let mut p = SymmetricCov::zeros(n, n + 7);
        for r in 0..n {
            for c in 0..=r {
                p.set(
                    r,
                    c,
                    if r == c {
                        10.0
                    } else {
                        1.0 / (1 + r + c) as f64
                    },
                );
            }
        }
        p
    }

    #[test]
    fn rank_k_equals_the_dense_product() {
        for (n, k) in [(5, 2), (300, 6), (301, 20)] {
            let mut p = spd(n);
            let u: Vec<f64> = (0..n * k).map(|i| ((i * 37) % 11) as f64 * 0.01).collect();
            let um = DMatrix::from_column_slice(n, k, &u);
            let expected = p.to_dense() - &um * um.transpose();
            symmetric_rank_k(&mut p, &u, k);
            let err = (p.to_dense() - &expected).abs().max();
            assert!(err < 1e-12, "n {n} k {k}: {err:e}");
        }
    }

    #[test]
    fn rank2_equals_the_dense_product() {
        let n = 9;
        let mut p = spd(n);
        let col = |s: usize| {
            (0..n)
                .map(|i| ((i + s) % 5) as f64 * 0.1)
                .collect::<Vec<_>>()
        };
        let (a, b) = (col(1), col(3));
        let am =
            DMatrix::from_columns(&[DVector::from_vec(a.clone()), DVector::from_vec(b.clone())]);
        let expected = p.to_dense() - &am * am.transpose();
        rank2(&mut p, &a, &b, &a, &b);
        assert!((p.to_dense() - expected).abs().max() < 1e-12);
    }
}
