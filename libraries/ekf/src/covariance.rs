//! The state covariance, stored as its lower triangle.
//!
//! P is symmetric, so only `P[i][j]` with `i ≥ j` is kept: column-major with a leading dimension
//! (`capacity`) that can exceed the state dimension, so column `j` holds rows `j..dim` at
//! `data[j·capacity + j ..]`. Consequences:
//!
//! * an update pass touches each stored element once (half the full matrix), and P is symmetric
//!   by construction;
//! * the robot columns 0..3 are contiguous, so prediction streams 3 columns;
//! * a new landmark only writes its two rows and columns, O(N), until the capacity is reached
//!   (then the triangle is copied into a buffer half again as large, O(N²) once per growth);
//! * the upper part of the buffer is never read; its pages are never touched, so resident
//!   memory is about the triangle (`8·N²/2` bytes), not the allocation.

use nalgebra::{DMatrix, SMatrix};
use std::mem::MaybeUninit;

/// An element of an output buffer: plain (`f64`) or not yet initialised (a loaned
/// shared-memory sample's `MaybeUninit<f64>`).
pub trait Slot {
    fn set(&mut self, value: f64);
}

impl Slot for f64 {
    #[inline]
    fn set(&mut self, value: f64) {
        *self = value;
    }
}

impl Slot for MaybeUninit<f64> {
    #[inline]
    fn set(&mut self, value: f64) {
        self.write(value);
    }
}

/// Side of the square tiles [`SymmetricCov::write_row_major`] mirrors the lower part in: 32×32
/// f64 read and 32×32 written is 16 KiB, inside L1.
const MIRROR_TILE: usize = 32;

/// A symmetric matrix stored as its lower triangle (see the module docs).
pub struct SymmetricCov {
    data: Vec<f64>,
    dim: usize,
    capacity: usize,
}

impl SymmetricCov {
    /// A `dim × dim` zero matrix with room for `capacity` rows and columns.
    pub fn zeros(dim: usize, capacity: usize) -> Self {
        let capacity = capacity.max(dim);
        Self {
            // Zeroed allocation: untouched pages cost no memory.
            data: vec![0.0; capacity * capacity],
            dim,
            capacity,
        }
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Rows and columns available before the storage must grow.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Bytes of the stored triangle (what a pass over P touches).
    pub fn triangle_bytes(&self) -> usize {
        self.dim * (self.dim + 1) / 2 * std::mem::size_of::<f64>()
    }

    #[inline]
    fn offset(&self, row: usize, col: usize) -> usize {
        let (r, c) = if row >= col { (row, col) } else { (col, row) };
        c * self.capacity + r
    }

    /// `P[row][col]` (either triangle).
    #[inline]
    pub fn get(&self, row: usize, col: usize) -> f64 {
        debug_assert!(row < self.dim && col < self.dim);
        self.data[self.offset(row, col)]
    }

    /// Sets `P[row][col]` and, by construction, `P[col][row]`.
    #[inline]
    pub fn set(&mut self, row: usize, col: usize, value: f64) {
        debug_assert!(row < self.dim && col < self.dim);
        let k = self.offset(row, col);
        self.data[k] = value;
    }

    /// A fixed-size block `P[r0.., c0..]`, read through the symmetry.
    pub fn block<const R: usize, const C: usize>(
        &self,
        r0: usize,
        c0: usize,
    ) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|r, c| self.get(r0 + r, c0 + c))
    }

    /// Rows `col..dim` of column `col` (the stored part, contiguous).
    #[inline]
    pub fn lower_column(&self, col: usize) -> &[f64] {
        let start = col * self.capacity;
        &self.data[start + col..start + self.dim]
    }

    /// Mutable rows `col..dim` of column `col`.
    #[inline]
    pub fn lower_column_mut(&mut self, col: usize) -> &mut [f64] {
        let start = col * self.capacity;
        &mut self.data[start + col..start + self.dim]
    }

    /// Rows `3..dim` of columns 0, 1 and 2 (the robot cross-covariances), mutable at once.
    pub fn robot_columns_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        assert!(self.dim >= 3 && self.capacity >= 3);
        let (cap, dim) = (self.capacity, self.dim);
        let (first, rest) = self.data.split_at_mut(cap);
        let (second, rest) = rest.split_at_mut(cap);
        (&mut first[3..dim], &mut second[3..dim], &mut rest[3..dim])
    }

    /// Adds `h0·P[:, col]` to `w0` and `h1·P[:, col]` to `w1` (full columns, length `dim`).
    /// Rows above `col` are read from row `col` (strided), the rest from the stored column.
    #[inline]
    pub fn add_scaled_column(&self, col: usize, h0: f64, h1: f64, w0: &mut [f64], w1: &mut [f64]) {
        let cap = self.capacity;
        for i in 0..col {
            let p = self.data[i * cap + col];
            w0[i] += p * h0;
            w1[i] += p * h1;
        }
        let column = self.lower_column(col);
        for ((p, a), b) in column.iter().zip(&mut w0[col..]).zip(&mut w1[col..]) {
            *a += p * h0;
            *b += p * h1;
        }
    }

    /// The raw column-major buffer and its leading dimension (element `(i, j)`, `i ≥ j`, at
    /// `j·capacity + i`), for readers of whole rows of the triangle.
    pub(crate) fn storage(&self) -> (&[f64], usize) {
        (&self.data, self.capacity)
    }

    /// The raw column-major buffer and its leading dimension, for blocked kernels that write the
    /// lower triangle (anything they write above the diagonal is ignored).
    pub(crate) fn storage_mut(&mut self) -> (&mut [f64], usize) {
        (&mut self.data, self.capacity)
    }

    /// Adds `P[:, col..col+2] · hᵀ` to `(w0, w1)`: `w_a += Σ_c h[a][c] P[:, col + c]` for a
    /// landmark's two columns, reading the strided part (rows above `col`) once for both.
    #[inline]
    pub fn add_scaled_column_pair(
        &self,
        col: usize,
        h: &nalgebra::Matrix2<f64>,
        w0: &mut [f64],
        w1: &mut [f64],
    ) {
        let cap = self.capacity;
        let (h00, h01, h10, h11) = (h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
        for i in 0..col {
            let (p0, p1) = (self.data[i * cap + col], self.data[i * cap + col + 1]);
            w0[i] += p0 * h00 + p1 * h01;
            w1[i] += p0 * h10 + p1 * h11;
        }
        for i in col..(col + 2).min(self.dim) {
            let (p0, p1) = (self.get(i, col), self.get(i, col + 1));
            w0[i] += p0 * h00 + p1 * h01;
            w1[i] += p0 * h10 + p1 * h11;
        }
        let first = col + 2;
        if first < self.dim {
            let c0 = &self.data[col * cap + first..col * cap + self.dim];
            let c1 = &self.data[(col + 1) * cap + first..(col + 1) * cap + self.dim];
            let rows = c0
                .iter()
                .zip(c1)
                .zip(&mut w0[first..])
                .zip(&mut w1[first..]);
            for (((p0, p1), a), b) in rows {
                *a += p0 * h00 + p1 * h01;
                *b += p0 * h10 + p1 * h11;
            }
        }
    }

    /// Writes the full `dim × dim` matrix row-major into `out` (exactly `dim²` elements, every
    /// one written), e.g. straight into a loaned shared-memory sample.
    ///
    /// Row `r`'s upper part (columns `r..dim`) is stored column `r`: one contiguous copy. Its
    /// lower part (columns `0..r`) is row `r` of the stored columns, a transpose: it is copied
    /// in square tiles so the strided reads stay in cache. The rows are written in order.
    pub fn write_row_major<S: Slot>(&self, out: &mut [S]) {
        let (d, cap) = (self.dim, self.capacity);
        assert_eq!(out.len(), d * d, "a row-major buffer of dim² elements");
        for r0 in (0..d).step_by(MIRROR_TILE) {
            let r1 = (r0 + MIRROR_TILE).min(d);
            let strip = &mut out[r0 * d..r1 * d];
            // Lower part of rows r0..r1 left of the diagonal tile: full tiles, column by
            // column (each stored column's rows r0..r1 are contiguous).
            for c in 0..r0 {
                let stored = &self.data[c * cap + r0..c * cap + r1];
                for (k, p) in stored.iter().enumerate() {
                    strip[k * d + c].set(*p);
                }
            }
            for r in r0..r1 {
                let row = &mut strip[(r - r0) * d..(r - r0 + 1) * d];
                // The diagonal tile's part left of the diagonal.
                for (c, o) in row.iter_mut().enumerate().take(r).skip(r0) {
                    o.set(self.data[c * cap + r]);
                }
                for (o, p) in row[r..].iter_mut().zip(self.lower_column(r)) {
                    o.set(*p);
                }
            }
        }
    }

    /// The full matrix (O(N²) allocation: for tests, checks and the dense reference).
    pub fn to_dense(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.dim, self.dim, |r, c| self.get(r, c))
    }

    /// Makes room for `capacity` rows and columns (never shrinks).
    pub fn reserve(&mut self, capacity: usize) {
        if capacity <= self.capacity {
            return;
        }
        let mut grown = Self::zeros(self.dim, capacity);
        for col in 0..self.dim {
            grown
                .lower_column_mut(col)
                .copy_from_slice(self.lower_column(col));
        }
        *self = grown;
    }

    /// Grows the dimension to `dim`; the new rows and columns are zero.
    pub fn grow_to(&mut self, dim: usize) {
        debug_assert!(dim >= self.dim);
        if dim > self.capacity {
            self.reserve(dim.max(self.capacity + self.capacity / 2).max(16));
        }
        let (old, cap) = (self.dim, self.capacity);
        // Stale values may sit below the old dimension after a shrink: clear the new rows.
        for col in 0..dim {
            let first = col.max(old);
            self.data[col * cap + first..col * cap + dim].fill(0.0);
        }
        self.dim = dim;
    }

    /// Drops rows and columns `index..index + count`; later ones move up. O(N²), in place.
    pub fn remove(&mut self, index: usize, count: usize) {
        debug_assert!(index + count <= self.dim);
        let cap = self.capacity;
        let dim = self.dim - count;
        // Column by column in increasing order: a column before `index` keeps its rows above
        // `index` and takes the rest from `count` rows further down; a later column takes the
        // column `count` to its right, shifted up by `count` rows. Destinations never pass their
        // sources, so every source is read before it is overwritten.
        for col in 0..dim {
            if col < index {
                let base = col * cap;
                self.data
                    .copy_within(base + index + count..base + dim + count, base + index);
            } else {
                let src = (col + count) * cap + col + count;
                self.data.copy_within(src..src + dim - col, col * cap + col);
            }
        }
        self.dim = dim;
    }

    /// Keeps the leading `dim × dim` block.
    pub fn truncate(&mut self, dim: usize) {
        self.dim = self.dim.min(dim);
    }
}

impl std::ops::Index<(usize, usize)> for SymmetricCov {
    type Output = f64;

    fn index(&self, (row, col): (usize, usize)) -> &f64 {
        assert!(
            row < self.dim && col < self.dim,
            "index out of the covariance"
        );
        &self.data[self.offset(row, col)]
    }
}

impl Clone for SymmetricCov {
    /// Copies the triangle only (not the untouched rest of the allocation).
    fn clone(&self) -> Self {
        let mut copy = Self::zeros(self.dim, self.capacity);
        for col in 0..self.dim {
            copy.lower_column_mut(col)
                .copy_from_slice(self.lower_column(col));
        }
        copy
    }
}

impl PartialEq for SymmetricCov {
    fn eq(&self, other: &Self) -> bool {
        self.dim == other.dim
            && (0..self.dim).all(|c| self.lower_column(c) == other.lower_column(c))
    }
}

impl std::fmt::Debug for SymmetricCov {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SymmetricCov")
            .field("dim", &self.dim)
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(dim: usize, capacity: usize) -> SymmetricCov {
        let mut p = SymmetricCov::zeros(dim, capacity);
        for r in 0..dim {
            for c in 0..=r {
                p.set(r, c, (100 * r + c) as f64);
            }
        }
        p
    }

    #[test]
    fn reads_both_triangles_and_grows_without_changing_values() {
        let mut p = filled(5, 5);
        assert_eq!(p.get(1, 3), 301.0);
        assert_eq!(p[(3, 1)], 301.0);
        let before = p.to_dense();
        p.grow_to(9);
        assert!(p.capacity() >= 9);
        let after = p.to_dense();
        assert_eq!(after.view((0, 0), (5, 5)), before);
        assert_eq!(after.rows(5, 4).abs().sum(), 0.0);
        assert_eq!(p, p.clone());
    }

    #[test]
    fn remove_matches_removing_rows_and_columns_of_the_dense_matrix() {
        let mut p = filled(9, 12);
        let expected = p.to_dense().remove_columns(3, 2).remove_rows(3, 2);
        p.remove(3, 2);
        assert_eq!(p.to_dense(), expected);
        // Growing again after a shrink gives zeros, not stale values.
        p.grow_to(9);
        assert_eq!(p.to_dense().rows(7, 2).abs().sum(), 0.0);
    }

    #[test]
    fn row_major_output_equals_every_element() {
        // Sizes around the mirror tile, with spare capacity, and after a removal.
        let mut cases: Vec<SymmetricCov> = [1, 3, 31, 32, 33, 64, 65, 100]
            .into_iter()
            .map(|d| filled(d, d + 7))
            .collect();
        let mut shrunk = filled(70, 80);
        shrunk.remove(5, 2);
        cases.push(shrunk);
        for p in cases {
            let d = p.dim();
            // NaN: an element left unwritten fails the comparison.
            let mut out = vec![f64::NAN; d * d];
            p.write_row_major(&mut out);
            for r in 0..d {
                for c in 0..d {
                    assert_eq!(out[r * d + c], p.get(r, c), "dim {d}, ({r}, {c})");
                }
            }
        }
    }

    #[test]
    fn scaled_columns_match_the_dense_product() {
        let p = filled(7, 10);
        let (mut w0, mut w1) = (vec![0.0; 7], vec![0.0; 7]);
        p.add_scaled_column(4, 2.0, -1.0, &mut w0, &mut w1);
        let dense = p.to_dense();
        for i in 0..7 {
            assert_eq!(w0[i], 2.0 * dense[(i, 4)]);
            assert_eq!(w1[i], -dense[(i, 4)]);
        }
        let h = nalgebra::Matrix2::new(1.0, 2.0, -3.0, 0.5);
        let (mut w0, mut w1) = (vec![0.0; 7], vec![0.0; 7]);
        p.add_scaled_column_pair(3, &h, &mut w0, &mut w1);
        let expected = dense.columns(3, 2) * h.transpose();
        for i in 0..7 {
            assert_eq!(w0[i], expected[(i, 0)]);
            assert_eq!(w1[i], expected[(i, 1)]);
        }
    }
}
