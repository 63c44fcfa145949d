//! The joint Gaussian: robot pose followed by landmark blocks, and the id registry.
//!
//! Layout: `x = [x, y, θ, l₁x, l₁y, l₂x, l₂y, …]`, `P` the matching covariance (stored as its
//! lower triangle, [`SymmetricCov`]). Landmark slot `k` occupies indices `3 + 2k` and `4 + 2k`.
//! Slots are assigned in the order landmarks enter.

pub use crate::covariance::SymmetricCov;
use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};
use std::collections::HashMap;

/// Dimension of the robot pose block.
pub const POSE_DIM: usize = 3;

/// The EKF state: mean, covariance and landmark registry.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfState {
    pub(crate) mean: DVector<f64>,
    pub(crate) cov: SymmetricCov,
    ids: Vec<u32>,
    slot_of: HashMap<u32, usize>,
}

impl EkfState {
    pub fn new(pose: Vector3<f64>, pose_cov: Matrix3<f64>) -> Self {
        let mut cov = SymmetricCov::zeros(POSE_DIM, POSE_DIM);
        for r in 0..POSE_DIM {
            for c in 0..=r {
                cov.set(r, c, 0.5 * (pose_cov[(r, c)] + pose_cov[(c, r)]));
            }
        }
        Self {
            mean: DVector::from_column_slice(pose.as_slice()),
            cov,
            ids: Vec::new(),
            slot_of: HashMap::new(),
        }
    }

    /// State dimension N = 3 + 2n.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    pub fn landmark_count(&self) -> usize {
        self.ids.len()
    }

    /// Ids in slot order.
    pub fn landmark_ids(&self) -> &[u32] {
        &self.ids
    }

    /// The state index of landmark `id`'s x coordinate.
    pub fn landmark_index(&self, id: u32) -> Option<usize> {
        self.slot_of.get(&id).map(|slot| POSE_DIM + 2 * slot)
    }

    pub fn contains(&self, id: u32) -> bool {
        self.slot_of.contains_key(&id)
    }

    pub fn pose(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(0).into_owned()
    }

    pub fn pose_cov(&self) -> Matrix3<f64> {
        self.cov.block::<3, 3>(0, 0)
    }

    /// Mean and 2×2 marginal covariance of landmark `id` (from the stored P: in a compressed
    /// interval the covariance is the interval's start, see `Ekf::landmark_now`).
    pub fn landmark(&self, id: u32) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        let i = self.landmark_index(id)?;
        Some((
            self.mean.fixed_rows::<2>(i).into_owned(),
            self.cov.block::<2, 2>(i, i),
        ))
    }

    /// `(id, mean, marginal covariance)` for every landmark in slot order (the stored P, as
    /// [`Self::landmark`]; `Ekf::landmarks_now` is current in a compressed interval too).
    pub fn landmarks(&self) -> impl Iterator<Item = (u32, Vector2<f64>, Matrix2<f64>)> + '_ {
        self.ids.iter().enumerate().map(|(slot, &id)| {
            let i = POSE_DIM + 2 * slot;
            (
                id,
                self.mean.fixed_rows::<2>(i).into_owned(),
                self.cov.block::<2, 2>(i, i),
            )
        })
    }

    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The stored P (symmetric; index it with `(row, col)`, or `to_dense()` for a full copy).
    /// In a compressed interval only its pose block is current: `Ekf::covariance_now` reads P
    /// through the interval, `Ekf::settle` ends it.
    pub fn cov(&self) -> &SymmetricCov {
        &self.cov
    }

    /// Makes room for `landmarks` in total, so adding one up to there costs O(N) instead of a
    /// reallocation.
    pub fn reserve_landmarks(&mut self, landmarks: usize) {
        self.cov.reserve(POSE_DIM + 2 * landmarks);
        let extra = landmarks.saturating_sub(self.ids.len());
        self.ids.reserve(extra);
        self.slot_of.reserve(extra);
    }

    /// Appends landmark `id` with mean `position` and covariance `cov_ll`; its cross-covariance
    /// with every existing element is `gr · P[0..3, :]` (`gr` = ∂landmark/∂pose; zero for a
    /// landmark uncorrelated with the state). Returns the new landmark's index. O(N) while the
    /// capacity lasts: the landmark's cross-covariance with element `j` is row `n` of P, which
    /// is written strided; nothing else moves.
    pub(crate) fn push_landmark(
        &mut self,
        id: u32,
        position: Vector2<f64>,
        cov_ll: Matrix2<f64>,
        gr: &Matrix2x3<f64>,
    ) -> usize {
        self.push_landmark_with(id, position, cov_ll, gr, None)
    }

    /// [`Self::push_landmark`], with the robot's three columns of P (all rows) given when the
    /// stored ones are not current (downdates held back).
    pub(crate) fn push_landmark_with(
        &mut self,
        id: u32,
        position: Vector2<f64>,
        cov_ll: Matrix2<f64>,
        gr: &Matrix2x3<f64>,
        robot_columns: Option<&[Vec<f64>; 3]>,
    ) -> usize {
        let n = self.dim();
        debug_assert!(!self.contains(id));
        self.mean.resize_vertically_mut(n + 2, 0.0);
        self.mean[n] = position[0];
        self.mean[n + 1] = position[1];
        self.cov.grow_to(n + 2);
        if let Some(robot) = robot_columns.filter(|_| *gr != Matrix2x3::zeros()) {
            // P[n+r][j] = Σ_c gr[r][c] P[c][j], P[c][j] = robot[c][j] (as below, from the copy).
            let rows = robot[0].iter().zip(&robot[1]).zip(&robot[2]).take(n);
            for (j, ((&p0, &p1), &p2)) in rows.enumerate() {
                let cross = gr * Vector3::new(p0, p1, p2);
                self.cov.set(n, j, cross[0]);
                self.cov.set(n + 1, j, cross[1]);
            }
        } else if *gr != Matrix2x3::zeros() {
            // P[n+r][j] = Σ_c gr[r][c] P[c][j]; for j ≥ 3, P[c][j] is in robot column c (contiguous).
            for j in 0..POSE_DIM {
                let column =
                    Vector3::new(self.cov.get(0, j), self.cov.get(1, j), self.cov.get(2, j));
                let cross = gr * column;
                self.cov.set(n, j, cross[0]);
                self.cov.set(n + 1, j, cross[1]);
            }
            for j in POSE_DIM..n {
                let column =
                    Vector3::new(self.cov.get(j, 0), self.cov.get(j, 1), self.cov.get(j, 2));
                let cross = gr * column;
                self.cov.set(n, j, cross[0]);
                self.cov.set(n + 1, j, cross[1]);
            }
        }
        self.cov.set(n, n, cov_ll[(0, 0)]);
        self.cov.set(n + 1, n + 1, cov_ll[(1, 1)]);
        self.cov
            .set(n + 1, n, 0.5 * (cov_ll[(0, 1)] + cov_ll[(1, 0)]));
        self.slot_of.insert(id, self.ids.len());
        self.ids.push(id);
        n
    }

    /// Removes landmark `id` (its rows and columns); later slots move up. O(N²).
    pub(crate) fn remove_landmark(&mut self, id: u32) -> bool {
        let Some(slot) = self.slot_of.remove(&id) else {
            return false;
        };
        let i = POSE_DIM + 2 * slot;
        let mean = std::mem::replace(&mut self.mean, DVector::zeros(0));
        self.mean = mean.remove_rows(i, 2);
        self.cov.remove(i, 2);
        self.ids.remove(slot);
        for s in self.slot_of.values_mut() {
            if *s > slot {
                *s -= 1;
            }
        }
        true
    }

    /// Drops every landmark, keeping the pose mean and covariance.
    pub(crate) fn truncate_to_pose(&mut self) {
        let mean = std::mem::replace(&mut self.mean, DVector::zeros(0));
        self.mean = mean.resize_vertically(POSE_DIM, 0.0);
        self.cov.truncate(POSE_DIM);
        self.ids.clear();
        self.slot_of.clear();
    }

    /// A state from its parts (a checkpoint): `mean` of length 3 + 2n, `cov` its square,
    /// `ids` the n landmark ids in slot order, each once.
    pub(crate) fn from_parts(
        mean: DVector<f64>,
        cov: DMatrix<f64>,
        ids: Vec<u32>,
    ) -> Result<Self, &'static str> {
        let d = POSE_DIM + 2 * ids.len();
        if mean.len() != d || cov.nrows() != d || cov.ncols() != d {
            return Err("state dimensions do not match the landmark count");
        }
        let slot_of: HashMap<u32, usize> = ids.iter().enumerate().map(|(s, &id)| (id, s)).collect();
        if slot_of.len() != ids.len() {
            return Err("a landmark id appears twice");
        }
        // The lower triangle is the state (the file holds the full matrix, row-major).
        let mut triangle = SymmetricCov::zeros(d, d);
        for c in 0..d {
            for r in c..d {
                triangle.set(r, c, cov[(r, c)]);
            }
        }
        Ok(Self {
            mean,
            cov: triangle,
            ids,
            slot_of,
        })
    }

    /// Largest |P_ij − P_ji|: zero by construction (one stored value per pair), kept so checks
    /// can say so.
    pub fn asymmetry(&self) -> f64 {
        let n = self.dim();
        let mut worst: f64 = 0.0;
        for j in 0..n {
            for i in (j + 1)..n {
                worst = worst.max((self.cov[(i, j)] - self.cov[(j, i)]).abs());
            }
        }
        worst
    }

    /// Smallest eigenvalue of P (O(N³): for tests and checks, not the hot path).
    pub fn min_eigenvalue(&self) -> f64 {
        self.cov.to_dense().symmetric_eigenvalues().min()
    }
}
