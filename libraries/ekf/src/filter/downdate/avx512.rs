//! The AVX-512 kernel of [`super::rank2_sequence`], written with intrinsics so every multiplier
//! stays in a register.
//!
//! The arithmetic per element is the scalar one, lane by lane: for each term in order,
//! `x − (a·va + b·vb)` as a multiply, a multiply, an add and a subtract, each rounded (no fused
//! multiply-add), so the result equals [`super::Rank2Terms::apply`] bit for bit.
//!
//! Layout: four columns at a time, down their rows from the group's first column, in sweeps of
//! three terms. A sweep holds its 24 broadcast multipliers (`va`, `vb` of four columns, three
//! terms) in 24 of the 32 vector registers; each 8-row step loads the four columns' elements
//! once, applies the three terms and stores them once, and each load of `a`, `b` serves four
//! columns. The autovectorised generic kernel kept a third of the multipliers on the stack
//! and swept two terms at a time; this one is about a third faster on Victoria Park's sizes.

use super::Rank2Terms;
use std::arch::x86_64::{
    __m512d, _mm512_add_pd, _mm512_loadu_pd, _mm512_mask_storeu_pd, _mm512_maskz_loadu_pd,
    _mm512_mul_pd, _mm512_set1_pd, _mm512_setzero_pd, _mm512_storeu_pd, _mm512_sub_pd,
};

/// Columns per group.
const GROUP: usize = 4;
/// Lanes of a vector.
const LANES: usize = 8;

/// The terms applied in order to the stored lower triangle (`data` column-major with leading
/// dimension `cap`).
///
/// # Safety
/// The CPU must support AVX-512F.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn sequence(data: &mut [f64], cap: usize, t: &Rank2Terms<'_>) {
    let (n, m) = (t.n, t.m);
    let (lo, hi) = (t.rows_lo, t.rows_hi);
    let len = n * m;
    assert!(t.a.len() >= len && t.b.len() >= len && t.va.len() >= len && t.vb.len() >= len);
    assert!(lo < hi && hi <= n && t.first_term < m);
    // The band's columns 0..hi, in groups of four; the last ones element by element.
    let groups_end = hi / GROUP * GROUP;
    if groups_end > 0 {
        // The last group's last column ends at row hi.
        assert!(
            data.len() >= (groups_end - 1) * cap + hi,
            "storage holds the triangle"
        );
    }
    let p = data.as_mut_ptr();
    for j in (0..groups_end).step_by(GROUP) {
        let first = j.max(lo);
        let rows = hi - first;
        // SAFETY: columns j..j+4, rows first..hi lie inside `data` (asserted above), and each
        // term's rows first..hi and columns j..j+4 inside its slice (k·n + n ≤ len); the
        // pointers do not overlap `data`.
        unsafe {
            let cols: [*mut f64; GROUP] = std::array::from_fn(|g| p.add((j + g) * cap + first));
            let term = |k: usize| Term {
                a: t.a.as_ptr().add(k * n + first),
                b: t.b.as_ptr().add(k * n + first),
                va: t.va.as_ptr().add(k * n + j),
                vb: t.vb.as_ptr().add(k * n + j),
            };
            let mut k = t.first_term;
            while k + 3 <= m {
                sweep::<3>(cols, rows, [term(k), term(k + 1), term(k + 2)]);
                k += 3;
            }
            match m - k {
                2 => sweep::<2>(cols, rows, [term(k), term(k + 1)]),
                1 => sweep::<1>(cols, rows, [term(k)]),
                _ => {}
            }
        }
    }
    // The last hi mod 4 columns, element by element (`apply` skips the terms that do not
    // cover these rows).
    for j in groups_end..hi {
        for i in j.max(lo)..hi {
            let x = &mut data[j * cap + i];
            *x = t.apply(*x, i, j);
        }
    }
}

/// One term at a column group: `a`, `b` from the group's first row, `va`, `vb` at its first
/// column.
#[derive(Clone, Copy)]
struct Term {
    a: *const f64,
    b: *const f64,
    va: *const f64,
    vb: *const f64,
}

/// `T` terms, in order, on rows `0..rows` of the group's columns (pointers at the first row).
///
/// # Safety
/// AVX-512F; `cols[g]` valid for `rows` elements, `a`, `b` for `rows`, `va`, `vb` for 4.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn sweep<const T: usize>(cols: [*mut f64; GROUP], rows: usize, terms: [Term; T]) {
    // SAFETY: every access is inside the ranges the caller guarantees; the tail uses masked
    // loads and stores, which touch only the selected lanes.
    unsafe {
        let mut v = [[_mm512_setzero_pd(); GROUP]; T];
        let mut w = [[_mm512_setzero_pd(); GROUP]; T];
        for s in 0..T {
            for g in 0..GROUP {
                v[s][g] = _mm512_set1_pd(*terms[s].va.add(g));
                w[s][g] = _mm512_set1_pd(*terms[s].vb.add(g));
            }
        }
        let step = |x: &mut [__m512d; GROUP], a: [__m512d; T], b: [__m512d; T]| {
            for s in 0..T {
                for g in 0..GROUP {
                    let d =
                        _mm512_add_pd(_mm512_mul_pd(a[s], v[s][g]), _mm512_mul_pd(b[s], w[s][g]));
                    x[g] = _mm512_sub_pd(x[g], d);
                }
            }
        };
        let mut r = 0;
        while r + LANES <= rows {
            let mut x: [__m512d; GROUP] = std::array::from_fn(|g| _mm512_loadu_pd(cols[g].add(r)));
            let a = std::array::from_fn(|s| _mm512_loadu_pd(terms[s].a.add(r)));
            let b = std::array::from_fn(|s| _mm512_loadu_pd(terms[s].b.add(r)));
            step(&mut x, a, b);
            for g in 0..GROUP {
                _mm512_storeu_pd(cols[g].add(r), x[g]);
            }
            r += LANES;
        }
        if r < rows {
            let mask = (1u8 << (rows - r)) - 1;
            let mut x: [__m512d; GROUP] =
                std::array::from_fn(|g| _mm512_maskz_loadu_pd(mask, cols[g].add(r)));
            let a = std::array::from_fn(|s| _mm512_maskz_loadu_pd(mask, terms[s].a.add(r)));
            let b = std::array::from_fn(|s| _mm512_maskz_loadu_pd(mask, terms[s].b.add(r)));
            step(&mut x, a, b);
            for g in 0..GROUP {
                _mm512_mask_storeu_pd(cols[g].add(r), mask, x[g]);
            }
        }
    }
}
