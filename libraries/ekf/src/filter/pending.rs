//! Held-back covariance downdates: the rank-2 downdates of one scan's observations, applied to P
//! in one pass at the end of the scan ([`downdate::rank2_sequence`]) instead of one pass each.
//!
//! While downdates are held back, P is read through [`PendingDowndates::entry`] and
//! [`PendingDowndates::column`], which apply the held-back terms to the stored value in the order
//! the passes would have. Every read, and so the whole filter, is then the same bit for bit as
//! downdating P after each observation; only the memory traffic changes.

use super::downdate::{self, Rank2Terms};
use crate::covariance::SymmetricCov;
use nalgebra::Matrix2;

/// Rows ahead [`PendingDowndates::columns`] prefetches when it reads a row of the triangle.
const FETCH_AHEAD: usize = 8;

/// The largest trace of the 2×2 blocks at `first`, `first + 2`, … (`blocks` of them) of the
/// diagonal `diagonal`, at least 0; infinite if any trace is NaN. Four running maxima instead of
/// one (a maximum is exact, so the order does not matter).
pub(crate) fn largest_block_trace(
    first: usize,
    blocks: usize,
    diagonal: impl Fn(usize) -> f64,
) -> f64 {
    let mut largest = [0.0_f64; 4];
    let mut nan = false;
    for k in 0..blocks {
        let i = first + 2 * k;
        let trace = diagonal(i) + diagonal(i + 1);
        nan |= trace.is_nan();
        largest[k % 4] = largest[k % 4].max(trace);
    }
    if nan {
        f64::INFINITY
    } else {
        largest.into_iter().fold(0.0, f64::max)
    }
}

/// Rank-2 downdates not yet applied to the stored P, oldest first.
#[derive(Debug, Default)]
pub(crate) struct PendingDowndates {
    /// State dimension the terms were computed for (fixed while any is held back).
    n: usize,
    /// Number of terms.
    m: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    va: Vec<f64>,
    vb: Vec<f64>,
    /// Rows (and columns) each term covers: the state dimension when it was held back.
    lens: Vec<usize>,
    /// P's diagonal and first sub-diagonal (`P[i][i]`, `P[i+1][i]`) with the terms applied:
    /// every landmark's 2×2 block, read for every landmark by every association, kept current
    /// at O(N) per term instead of O(m) per read.
    diagonal: Vec<f64>,
    sub_diagonal: Vec<f64>,
    /// `P[2][0]`, the one robot-block entry off those two diagonals.
    p20: f64,
}

impl PendingDowndates {
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    fn terms(&self) -> Rank2Terms<'_> {
        let len = self.n * self.m;
        Rank2Terms::new(
            self.n,
            self.m,
            &self.a[..len],
            &self.b[..len],
            &self.va[..len],
            &self.vb[..len],
            &self.lens[..self.m],
        )
    }

    /// Holds back `P −= a vaᵀ + b vbᵀ` (lower triangle, as [`downdate::rank2`]).
    #[inline(always)]
    pub fn push(&mut self, p: &SymmetricCov, a: &[f64], b: &[f64], va: &[f64], vb: &[f64]) {
        let n = p.dim();
        assert!(a.len() == n && b.len() == n && va.len() == n && vb.len() == n);
        if self.m == 0 {
            self.n = n;
            for v in [&mut self.a, &mut self.b, &mut self.va, &mut self.vb] {
                v.clear();
            }
            self.lens.clear();
            self.diagonal.clear();
            self.diagonal.extend((0..n).map(|i| p.get(i, i)));
            self.sub_diagonal.clear();
            self.sub_diagonal
                .extend((0..n.saturating_sub(1)).map(|i| p.get(i + 1, i)));
            self.p20 = if n > 2 { p.get(2, 0) } else { 0.0 };
        }
        assert_eq!(
            n, self.n,
            "the state dimension is fixed while downdates are held"
        );
        self.a.extend_from_slice(a);
        self.b.extend_from_slice(b);
        self.va.extend_from_slice(va);
        self.vb.extend_from_slice(vb);
        self.lens.push(n);
        // The new term on the cached entries, in the same arithmetic as `Rank2Terms::apply`.
        for (i, x) in self.diagonal.iter_mut().enumerate() {
            *x -= a[i] * va[i] + b[i] * vb[i];
        }
        for (i, x) in self.sub_diagonal.iter_mut().enumerate() {
            *x -= a[i + 1] * va[i] + b[i + 1] * vb[i];
        }
        if n > 2 {
            self.p20 -= a[2] * va[0] + b[2] * vb[0];
        }
        self.m += 1;
    }

    /// After P grew (a landmark added while downdates are held): the held terms keep covering
    /// the rows and columns they had, zero-padded to the new dimension so every term has the same
    /// stride, and the kept diagonals take the new elements, which no held term covers.
    pub fn grow(&mut self, p: &SymmetricCov) {
        let (old, n) = (self.n, p.dim());
        if self.m == 0 || n == old {
            return;
        }
        assert!(n > old, "held downdates only see the state grow");
        for v in [&mut self.a, &mut self.b, &mut self.va, &mut self.vb] {
            v.truncate(old * self.m);
            v.resize(n * self.m, 0.0);
            // From the last term down, so no term overwrites one not yet moved.
            for k in (1..self.m).rev() {
                v.copy_within(k * old..(k + 1) * old, k * n);
                v[k * n - (n - old)..k * n].fill(0.0);
            }
        }
        self.diagonal.extend((old..n).map(|i| p.get(i, i)));
        self.sub_diagonal
            .extend((old.saturating_sub(1)..n - 1).map(|i| p.get(i + 1, i)));
        self.n = n;
    }

    /// `P[r][c]` as the held-back downdates leave it.
    pub fn entry(&self, p: &SymmetricCov, r: usize, c: usize) -> f64 {
        if self.m == 0 {
            return p.get(r, c);
        }
        debug_assert_eq!(p.dim(), self.n);
        let (i, j) = if r >= c { (r, c) } else { (c, r) };
        match i - j {
            0 => self.diagonal[i],
            1 => self.sub_diagonal[j],
            2 if j == 0 => self.p20,
            _ => self.terms().apply(p.get(i, j), i, j),
        }
    }

    /// The 2×2 block `P[i.., i..]` as the held-back downdates leave it (from the kept diagonals).
    pub fn diagonal_block(&self, p: &SymmetricCov, i: usize) -> Matrix2<f64> {
        if self.m == 0 {
            return p.block::<2, 2>(i, i);
        }
        let (d0, s, d1) = (self.diagonal[i], self.sub_diagonal[i], self.diagonal[i + 1]);
        Matrix2::new(d0, s, s, d1)
    }

    /// [`largest_block_trace`] of P as the held-back downdates leave it.
    pub fn largest_block_trace(&self, p: &SymmetricCov, first: usize, blocks: usize) -> f64 {
        largest_block_trace(first, blocks, |i| {
            if self.m == 0 {
                p.get(i, i)
            } else {
                self.diagonal[i]
            }
        })
    }

    /// Columns `cols` of P (all `dim` rows each) as the held-back downdates leave them, into
    /// `out`. Term by term over whole columns (vectorised), each element taking the terms in
    /// the order of [`Rank2Terms::apply`].
    #[inline(always)]
    pub fn columns<const C: usize>(&self, p: &SymmetricCov, first: usize, out: &mut [Vec<f64>; C]) {
        debug_assert!(self.m == 0 || p.dim() == self.n);
        let n = p.dim();
        for v in out.iter_mut() {
            v.clear();
            v.resize(n, 0.0);
        }
        // Rows above `first`: row `first + c` of the stored triangle (elements (first + c, j) at
        // j·cap + first + c), read together since they share cache lines.
        let (data, cap) = p.storage();
        for (j, row) in data[first..].chunks(cap).take(first).enumerate() {
            // One cache line (and page) per row: ask for the one a few rows on early.
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a prefetch is a hint (SSE, in every x86-64): it reads nothing and cannot
            // fault, whatever the address.
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    row.as_ptr().wrapping_add(FETCH_AHEAD * cap).cast(),
                );
            }
            for (c, v) in out.iter_mut().enumerate() {
                v[j] = row[c];
            }
        }
        for (c, v) in out.iter_mut().enumerate() {
            let col = first + c;
            // Rows first..col: row `col` of the triangle; then the stored column.
            for (j, x) in v.iter_mut().enumerate().take(col).skip(first) {
                *x = p.get(col, j);
            }
            v[col..].copy_from_slice(p.lower_column(col));
        }
        let t = self.terms();
        for k in 0..self.m {
            let o = k * n;
            let (a, b) = (&t.a[o..o + n], &t.b[o..o + n]);
            let (va, vb) = (&t.va[o..o + n], &t.vb[o..o + n]);
            // The term covers elements (i, j) with i, j < len.
            let len = t.lens[k];
            for (c, v) in out.iter_mut().enumerate() {
                let col = first + c;
                if col >= len {
                    continue;
                }
                let (above, below) = v[..len].split_at_mut(col);
                let (c, d) = (a[col], b[col]);
                for ((x, &vaj), &vbj) in above.iter_mut().zip(&va[..col]).zip(&vb[..col]) {
                    *x -= c * vaj + d * vbj;
                }
                let (c, d) = (va[col], vb[col]);
                for ((x, &ai), &bi) in below.iter_mut().zip(&a[col..]).zip(&b[col..]) {
                    *x -= ai * c + bi * d;
                }
            }
        }
    }

    /// Applies the held-back downdates to P, in one pass.
    pub fn flush(&mut self, p: &mut SymmetricCov) {
        if self.m == 0 {
            return;
        }
        downdate::rank2_sequence(p, self.terms());
        self.m = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(n: usize) -> SymmetricCov {
        let mut p = SymmetricCov::zeros(n, n + 3);
        for r in 0..n {
            for c in 0..=r {
                p.set(
                    r,
                    c,
                    if r == c {
                        5.0
                    } else {
                        0.3 / (1 + r - c) as f64
                    },
                );
            }
        }
        p
    }

    fn largest_trace(p: &SymmetricCov, first: usize, blocks: usize) -> f64 {
        (0..blocks)
            .map(|k| p.block::<2, 2>(first + 2 * k, first + 2 * k).trace())
            .fold(0.0, f64::max)
    }

    #[test]
    fn largest_block_trace_is_the_largest_and_infinite_with_a_nan() {
        let mut p = filled(11);
        let pending = PendingDowndates::default();
        p.set(7, 7, 9.0);
        assert_eq!(pending.largest_block_trace(&p, 3, 4), 14.0);
        assert_eq!(largest_trace(&p, 3, 4), 14.0);
        p.set(10, 10, f64::NAN);
        assert_eq!(pending.largest_block_trace(&p, 3, 4), f64::INFINITY);
        assert_eq!(pending.largest_block_trace(&p, 3, 0), 0.0);
    }

    /// Every read through `pending` equals `passes`, element by element and column by column.
    fn assert_reads_equal(pending: &PendingDowndates, held: &SymmetricCov, passes: &SymmetricCov) {
        let n = held.dim();
        for r in 0..n {
            for c in 0..n {
                assert_eq!(pending.entry(held, r, c), passes.get(r, c), "({r}, {c})");
            }
        }
        let mut columns = [Vec::new(), Vec::new()];
        for first in [0, 4, n - 4, n - 2] {
            pending.columns(held, first, &mut columns);
            for (c, column) in columns.iter().enumerate() {
                let expected: Vec<f64> = (0..n).map(|r| passes.get(r, first + c)).collect();
                assert_eq!(*column, expected, "column {}", first + c);
            }
        }
        for i in (3..n - 1).step_by(2) {
            assert_eq!(pending.diagonal_block(held, i), passes.block::<2, 2>(i, i));
        }
    }

    #[test]
    fn a_landmark_added_while_held_leaves_reads_and_flush_equal_to_passes() {
        let n = 11;
        let mut held = filled(n);
        let mut passes = held.clone();
        let mut pending = PendingDowndates::default();
        let term = |n: usize, k: usize, s: usize| {
            (0..n)
                .map(|i| (((i + k) * s % 7) as f64 - 3.0) * 0.01)
                .collect::<Vec<_>>()
        };
        for k in 0..5 {
            // Two terms, then a landmark (rows n, n+1), then three terms over the larger state.
            if k == 2 {
                let grown = held.dim() + 2;
                for p in [&mut held, &mut passes] {
                    p.grow_to(grown);
                    for j in 0..grown {
                        for i in (grown - 2).max(j)..grown {
                            p.set(i, j, if i == j { 4.0 } else { 0.02 * (i + j) as f64 });
                        }
                    }
                }
                pending.grow(&held);
                assert_reads_equal(&pending, &held, &passes);
            }
            let m = held.dim();
            let (a, b, va, vb) = (term(m, k, 2), term(m, k, 3), term(m, k, 5), term(m, k, 1));
            pending.push(&held, &a, &b, &va, &vb);
            downdate::rank2(&mut passes, &a, &b, &va, &vb);
            assert_reads_equal(&pending, &held, &passes);
        }
        pending.flush(&mut held);
        assert_eq!(held, passes);
    }

    #[test]
    fn reads_while_held_and_the_flush_equal_passes_after_each_term_bit_for_bit() {
        let n = 11;
        let mut held = filled(n);
        let mut passes = held.clone();
        let mut pending = PendingDowndates::default();
        let mut columns = [Vec::new(), Vec::new()];
        let mut expected_column = Vec::new();
        for k in 0..4 {
            let v = |s: usize| {
                (0..n)
                    .map(|i| (((i + k) * s % 7) as f64 - 3.0) * 0.01)
                    .collect::<Vec<_>>()
            };
            let (a, b, va, vb) = (v(2), v(3), v(5), v(1));
            pending.push(&held, &a, &b, &va, &vb);
            downdate::rank2(&mut passes, &a, &b, &va, &vb);
            for r in 0..n {
                for c in 0..n {
                    assert_eq!(pending.entry(&held, r, c), passes.get(r, c), "({r}, {c})");
                }
            }
            for first in [0, 4, n - 2] {
                pending.columns(&held, first, &mut columns);
                for (c, column) in columns.iter().enumerate() {
                    expected_column.clear();
                    expected_column.extend((0..n).map(|r| passes.get(r, first + c)));
                    assert_eq!(*column, expected_column);
                }
            }
            for i in [3, 7] {
                assert_eq!(pending.diagonal_block(&held, i), passes.block::<2, 2>(i, i));
            }
            assert_eq!(
                pending.largest_block_trace(&held, 3, 4),
                largest_trace(&passes, 3, 4)
            );
        }
        pending.flush(&mut held);
        assert!(pending.is_empty());
        assert_eq!(held, passes);
    }
}
