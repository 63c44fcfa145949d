//! Covariance downdates `P ← P − U Vᵀ` over the stored lower triangle.
//!
//! Both kernels make one pass over the triangle, each element read and written once. A sequence
//! of rank-2 downdates (one observation each, possibly several held back over a scan) applies
//! them element by element in their order, so it equals the separate passes bit for bit; rank 2m
//! of a batch (m observations linearised together) goes through a blocked matrix product
//! (nalgebra's `gemm`, which calls `matrixmultiply` with runtime SIMD dispatch) column panel by
//! column panel. On x86-64 the sequence runs in an AVX-512 kernel written with intrinsics
//! ([`avx512`]), else the generic kernel compiled for AVX2 or the baseline.

#[cfg(target_arch = "x86_64")]
mod avx512;

use crate::covariance::SymmetricCov;
use nalgebra::{DMatrixView, DMatrixViewMut};

/// `P[i][j] −= a[i]·va[j] + b[i]·vb[j]` for `i ≥ j`. The caller makes `a vaᵀ + b vbᵀ` symmetric.
pub(crate) fn rank2(p: &mut SymmetricCov, a: &[f64], b: &[f64], va: &[f64], vb: &[f64]) {
    let n = p.dim();
    rank2_sequence(p, Rank2Terms::new(n, 1, a, b, va, vb, &[n]));
}

/// `m` rank-2 downdates `(a_k, b_k, va_k, vb_k)`, each a column-major `n × m` buffer (term `k`
/// at `k·n..(k+1)·n`). Term `k` covers the leading `lens[k]` rows and columns (a landmark added
/// while downdates are held comes after the terms before it), and `lens` never decreases.
///
/// A kernel applies terms `first_term..m` to the elements `(i, j)`, `j ≤ i`, of rows
/// `rows_lo..rows_hi`, all of which those terms cover; [`rank2_sequence`] splits the triangle
/// into such row bands.
#[derive(Clone, Copy)]
pub(crate) struct Rank2Terms<'a> {
    pub n: usize,
    pub m: usize,
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub va: &'a [f64],
    pub vb: &'a [f64],
    pub lens: &'a [usize],
    pub rows_lo: usize,
    pub rows_hi: usize,
    pub first_term: usize,
}

impl<'a> Rank2Terms<'a> {
    /// All `m` terms over all rows.
    pub fn new(
        n: usize,
        m: usize,
        a: &'a [f64],
        b: &'a [f64],
        va: &'a [f64],
        vb: &'a [f64],
        lens: &'a [usize],
    ) -> Self {
        Self {
            n,
            m,
            a,
            b,
            va,
            vb,
            lens,
            rows_lo: 0,
            rows_hi: n,
            first_term: 0,
        }
    }
}

impl Rank2Terms<'_> {
    /// What the terms make of the stored element `x = P[i][j]`, `i ≥ j`: for each term in order
    /// that covers it, `x −= a[i]·va[j] + b[i]·vb[j]`. Every kernel below applies exactly this
    /// sequence, so the result is the same bit for bit as `m` separate [`rank2`] passes.
    #[inline(always)]
    pub fn apply(&self, mut x: f64, i: usize, j: usize) -> f64 {
        for k in 0..self.m {
            if i >= self.lens[k] {
                continue;
            }
            let o = k * self.n;
            x -= self.a[o + i] * self.va[o + j] + self.b[o + i] * self.vb[o + j];
        }
        x
    }
}

/// The terms applied in order to every stored element, in one pass over the triangle: each
/// element is loaded and stored once and takes all `m` terms in registers, so a scan's updates
/// cost one memory pass instead of `m` (the arithmetic per element is unchanged).
pub(crate) fn rank2_sequence(p: &mut SymmetricCov, terms: Rank2Terms<'_>) {
    let n = p.dim();
    assert!(terms.n == n, "terms of length n");
    let len = n * terms.m;
    assert!(terms.a.len() >= len && terms.b.len() >= len);
    assert!(terms.va.len() >= len && terms.vb.len() >= len);
    assert!(terms.lens.len() >= terms.m, "a length per term");
    assert!(
        terms.lens[..terms.m].windows(2).all(|w| w[0] <= w[1])
            && terms.lens[..terms.m].iter().all(|&l| l <= n),
        "term lengths never decrease and fit the state"
    );
    if n == 0 || terms.m == 0 {
        return;
    }
    let (data, cap) = p.storage_mut();
    for_each_band(&terms, |band| sequence_band(data, cap, band));
}

/// Row bands: rows `lo..lens[k]` are covered by terms `k..` (and no earlier one). Each element
/// is in one band, so the bands together are still one pass over the triangle.
fn for_each_band(terms: &Rank2Terms<'_>, mut f: impl FnMut(&Rank2Terms<'_>)) {
    let (mut lo, mut k) = (0, 0);
    while k < terms.m {
        let hi = terms.lens[k];
        if hi > lo {
            f(&Rank2Terms {
                rows_lo: lo,
                rows_hi: hi,
                first_term: k,
                ..*terms
            });
            lo = hi;
        }
        while k < terms.m && terms.lens[k] <= lo {
            k += 1;
        }
    }
}

/// One band of [`rank2_sequence`] in the widest kernel the CPU runs.
fn sequence_band(data: &mut [f64], cap: usize, band: &Rank2Terms<'_>) {
    // Lane-wise vector arithmetic is the scalar arithmetic (no fused multiply-add is formed),
    // so the wider kernels give the same bits as the baseline one.
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the feature (checked just above).
            return unsafe { avx512::sequence(data, cap, band) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { sequence_avx2(data, cap, band) };
        }
    }
    sequence_kernel::<2>(data, cap, band);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sequence_avx2(data: &mut [f64], cap: usize, terms: &Rank2Terms<'_>) {
    sequence_kernel::<2>(data, cap, terms);
}

/// Four columns at a time, taking up to `T` terms per sweep down the group's rows: each row's
/// four elements are loaded once per sweep, take the sweep's terms in order in registers, and
/// are stored once; each load of `a[i]`, `b[i]` serves the four columns. (`T` = 2 keeps the
/// sweep's multipliers in AVX-512 registers.)
#[inline(always)]
fn sequence_kernel<const T: usize>(data: &mut [f64], cap: usize, t: &Rank2Terms<'_>) {
    const GROUP: usize = 4;
    let (n, m) = (t.n, t.m);
    let (lo, hi) = (t.rows_lo, t.rows_hi);
    let term = |k: usize| {
        let o = k * n;
        (
            &t.a[o..o + n],
            &t.b[o..o + n],
            &t.va[o..o + n],
            &t.vb[o..o + n],
        )
    };
    let mut j = 0;
    while j + GROUP <= hi {
        let [c0, c1, c2, c3] = data[j * cap..(j + GROUP) * cap]
            .get_disjoint_mut([0..cap, cap..2 * cap, 2 * cap..3 * cap, 3 * cap..4 * cap])
            .expect("four whole columns");
        // Rows from the group's first column down, for all four columns: the group's own small
        // triangle included, whose entries above the diagonal are storage the triangle never
        // reads (what lands there is never used).
        let below = j.max(lo)..hi;
        let len = below.len();
        let (c0, c1) = (&mut c0[below.clone()], &mut c1[below.clone()]);
        let (c2, c3) = (&mut c2[below.clone()], &mut c3[below.clone()]);
        let mut k = t.first_term;
        while k < m {
            let sweep = T.min(m - k);
            let mut a: [&[f64]; T] = [&[]; T];
            let mut b: [&[f64]; T] = [&[]; T];
            let mut v = [[0.0; GROUP]; T];
            let mut w = [[0.0; GROUP]; T];
            for s in 0..sweep {
                let (ak, bk, vak, vbk) = term(k + s);
                a[s] = &ak[below.clone()];
                b[s] = &bk[below.clone()];
                v[s].copy_from_slice(&vak[j..j + GROUP]);
                w[s].copy_from_slice(&vbk[j..j + GROUP]);
            }
            if sweep == T {
                for r in 0..len {
                    let mut x = [c0[r], c1[r], c2[r], c3[r]];
                    for s in 0..T {
                        let (ai, bi) = (a[s][r], b[s][r]);
                        for g in 0..GROUP {
                            x[g] -= ai * v[s][g] + bi * w[s][g];
                        }
                    }
                    (c0[r], c1[r], c2[r], c3[r]) = (x[0], x[1], x[2], x[3]);
                }
            } else {
                for s in 0..sweep {
                    let rows = c0
                        .iter_mut()
                        .zip(c1.iter_mut())
                        .zip(c2.iter_mut())
                        .zip(c3.iter_mut())
                        .zip(a[s])
                        .zip(b[s]);
                    let (v, w) = (&v[s], &w[s]);
                    for (((((x0, x1), x2), x3), &ai), &bi) in rows {
                        *x0 -= ai * v[0] + bi * w[0];
                        *x1 -= ai * v[1] + bi * w[1];
                        *x2 -= ai * v[2] + bi * w[2];
                        *x3 -= ai * v[3] + bi * w[3];
                    }
                }
            }
            k += sweep;
        }
        j += GROUP;
    }
    // The band's last columns (fewer than four), element by element: terms before
    // `first_term` do not cover these rows, so `apply` skips them.
    for j in j..hi {
        for i in j.max(lo)..hi {
            let x = &mut data[j * cap + i];
            *x = t.apply(*x, i, j);
        }
    }
}

/// Column panel width of the blocked downdate: wide enough that the diagonal blocks' wasted
/// upper halves are a few per cent, narrow enough to keep the packed operand in cache.
const PANEL: usize = 128;

/// `P −= U Uᵀ` for `U` given column-major (`n × k`, leading dimension `n`).
pub(crate) fn symmetric_rank_k(p: &mut SymmetricCov, u: &[f64], k: usize) {
    let n = p.dim();
    assert!(u.len() >= n * k, "U is n × k");
    let u = DMatrixView::from_slice(&u[..n * k], n, k);
    lower_product(p, n, u, u);
}

/// `P[i][j] −= (A Bᵀ)[i][j]` for `j ≤ i < n` (A, B `n × k`; the caller makes `A Bᵀ` symmetric),
/// column panel by column panel with a blocked matrix product.
pub(crate) fn lower_product(
    p: &mut SymmetricCov,
    n: usize,
    a: DMatrixView<f64>,
    b: DMatrixView<f64>,
) {
    let k = a.ncols();
    assert!(n <= p.dim() && a.nrows() == n && b.nrows() == n && b.ncols() == k);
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
        c.gemm(-1.0, &a.rows(j0, rows), &b.rows(j0, width).transpose(), 1.0);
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

    type Kernel = fn(&mut [f64], usize, &Rank2Terms<'_>);

    #[test]
    fn a_sequence_equals_its_terms_one_by_one_bit_for_bit() {
        // Every remainder of the kernels: sweeps of 3, 2 and 1 terms (m), a last group and a
        // partial vector of rows (n), spare capacity; terms over all of P, and terms of which
        // the earlier ones cover fewer rows (landmarks added while they were held).
        for m in 1..=7 {
            for n in [1_usize, 3, 4, 7, 8, 9, 37, 64, 131] {
                for grown in [false, true] {
                    let lens: Vec<usize> = (0..m)
                        .map(|k| {
                            if grown {
                                n.saturating_sub(2 * (m - 1 - k)).max(1)
                            } else {
                                n
                            }
                        })
                        .collect();
                    sequence_case(n, m, &lens);
                }
            }
        }
    }

    fn sequence_case(n: usize, m: usize, lens: &[usize]) {
        let mut p = spd(n);
        let mut reference = p.clone();
        let col = |s: usize| {
            (0..n * m)
                .map(|i| (((i * s) % 13) as f64 - 6.0) * 0.037)
                .collect::<Vec<_>>()
        };
        let (a, b, va, vb) = (col(3), col(5), col(7), col(11));
        for (k, &len) in lens.iter().enumerate() {
            let o = k * n;
            for j in 0..len {
                for i in j..len {
                    let x = reference.get(i, j);
                    reference.set(i, j, x - (a[o + i] * va[o + j] + b[o + i] * vb[o + j]));
                }
            }
        }
        let terms = Rank2Terms::new(n, m, &a, &b, &va, &vb, lens);
        // Every kernel this CPU can run, and the one it dispatches to.
        let mut kernels: Vec<(&str, Kernel)> = vec![("baseline", sequence_kernel::<2>)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2.
                kernels.push(("avx2", |d, c, t| unsafe { sequence_avx2(d, c, t) }));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F.
                kernels.push(("avx512", |d, c, t| unsafe { avx512::sequence(d, c, t) }));
            }
        }
        for (name, kernel) in kernels {
            let mut q = p.clone();
            let (data, cap) = q.storage_mut();
            for_each_band(&terms, |band| kernel(data, cap, band));
            assert_eq!(q, reference, "{name} kernel, n {n}, m {m}, lens {lens:?}");
        }
        rank2_sequence(&mut p, terms);
        assert_eq!(p, reference, "n {n}, m {m}, lens {lens:?}");
    }
}
