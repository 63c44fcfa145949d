//! The joint Gaussian: robot pose followed by landmark blocks, and the id registry.
//!
//! Layout: `x = [x, y, θ, l₁x, l₁y, l₂x, l₂y, …]`, `P` the matching covariance. Landmark slot `k`
//! occupies indices `3 + 2k` and `4 + 2k`. Slots are assigned in the order landmarks enter.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2, Vector3};
use std::collections::HashMap;

/// Dimension of the robot pose block.
pub const POSE_DIM: usize = 3;

/// The EKF state: mean, covariance and landmark registry.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfState {
    pub(crate) mean: DVector<f64>,
    pub(crate) cov: DMatrix<f64>,
    ids: Vec<u32>,
    slot_of: HashMap<u32, usize>,
}

impl EkfState {
    pub fn new(pose: Vector3<f64>, pose_cov: Matrix3<f64>) -> Self {
        let mut cov = DMatrix::zeros(POSE_DIM, POSE_DIM);
        cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&pose_cov);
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
        self.cov.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// Mean and 2×2 marginal covariance of landmark `id`.
    pub fn landmark(&self, id: u32) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        let i = self.landmark_index(id)?;
        Some((
            self.mean.fixed_rows::<2>(i).into_owned(),
            self.cov.fixed_view::<2, 2>(i, i).into_owned(),
        ))
    }

    /// `(id, mean, marginal covariance)` for every landmark in slot order.
    pub fn landmarks(&self) -> impl Iterator<Item = (u32, Vector2<f64>, Matrix2<f64>)> + '_ {
        self.ids.iter().enumerate().map(|(slot, &id)| {
            let i = POSE_DIM + 2 * slot;
            (
                id,
                self.mean.fixed_rows::<2>(i).into_owned(),
                self.cov.fixed_view::<2, 2>(i, i).into_owned(),
            )
        })
    }

    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// Appends landmark `id`: mean `position`, its covariance `cov_ll` and its cross-covariance
    /// `cross` with every existing state element (2 × N). Returns the new landmark's index.
    pub(crate) fn push_landmark(
        &mut self,
        id: u32,
        position: Vector2<f64>,
        cov_ll: Matrix2<f64>,
        cross: &nalgebra::Matrix2xX<f64>,
    ) -> usize {
        let n = self.dim();
        debug_assert_eq!(cross.ncols(), n);
        debug_assert!(!self.contains(id));
        let mean = std::mem::replace(&mut self.mean, DVector::zeros(0));
        self.mean = mean.resize_vertically(n + 2, 0.0);
        self.mean[n] = position[0];
        self.mean[n + 1] = position[1];
        self.cov.resize_mut(n + 2, n + 2, 0.0);
        for j in 0..n {
            for r in 0..2 {
                self.cov[(n + r, j)] = cross[(r, j)];
                self.cov[(j, n + r)] = cross[(r, j)];
            }
        }
        let sym = 0.5 * (cov_ll[(0, 1)] + cov_ll[(1, 0)]);
        self.cov[(n, n)] = cov_ll[(0, 0)];
        self.cov[(n + 1, n + 1)] = cov_ll[(1, 1)];
        self.cov[(n, n + 1)] = sym;
        self.cov[(n + 1, n)] = sym;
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
        let cov = std::mem::replace(&mut self.cov, DMatrix::zeros(0, 0));
        self.cov = cov.remove_columns(i, 2).remove_rows(i, 2);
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
        self.cov.resize_mut(POSE_DIM, POSE_DIM, 0.0);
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
        Ok(Self {
            mean,
            cov,
            ids,
            slot_of,
        })
    }

    /// Largest |P_ij − P_ji|.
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
        let sym = (&self.cov + self.cov.transpose()) * 0.5;
        sym.symmetric_eigenvalues().min()
    }
}
