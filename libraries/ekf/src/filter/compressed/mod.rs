//! The compressed EKF (Guivant & Nebot 2001, "Optimization of the simultaneous localization and
//! map-building algorithm for real-time implementation", on Victoria Park): between two global
//! updates only the active part A of the state, the pose and the landmarks observed since, is
//! kept current; the rest, B, is brought up to date in one rank-|A₀| product at the next global
//! update. The estimate is the full EKF's in exact arithmetic (not bit for bit).
//!
//! With S the covariance stored at the last global update and A₀ ⊆ A the basis (the pose and
//! the old landmarks activated since), every operation of the interval touches only A, so
//!
//! * `P_AA` is kept explicitly (dense, small);
//! * `P_aB = φ_a S_{A₀B}` for `a ∈ A`: predictions and updates act on φ (|A| × |A₀|) instead of
//!   the |A| long rows;
//! * `P_BB = S_BB − S_{BA₀} ψ S_{A₀B}`: an update adds `(Hφ)ᵀ S⁻¹ (Hφ)` to ψ (|A₀| × |A₀|)
//!   instead of a rank-2 downdate of the whole triangle.
//!
//! An update still costs O(|B|·|A₀|) for what must stay current everywhere: the mean of B (the
//! association reads every landmark's) and the 2×2 marginals of B's landmarks (their gates).
//! The global update writes `S_BB − U ψ Uᵀ` (U = `S_{BA₀}`, a blocked product), `φ Uᵀ` and
//! `P_AA` into S: O(N²·|A₀|) flops once per interval instead of O(N²) memory traffic per scan.
//!
//! A landmark of B observed in the interval joins A and the basis: its row of `P_·B` is
//! `S_jB − S_{jA₀} ψ S_{A₀B}`, which is φ over the basis extended by j. A landmark started in the
//! interval joins A with φ row `G_r φ_pose`.

mod ekf;
mod global;
#[allow(unsafe_code)] // AVX2 / AVX-512 kernels behind runtime feature checks
mod update;

use crate::covariance::SymmetricCov;
use crate::state::POSE_DIM;
use nalgebra::{DMatrix, Matrix2, Matrix2x3, Matrix3};

/// Not in A.
const NOT_ACTIVE: u32 = u32::MAX;

/// Global update once the basis exceeds this many state indices (at the next scan): the
/// interval's per-update cost grows with the basis, the global update's with N²·|A₀|.
pub(crate) const DEFAULT_BASIS_CAP: usize = 64;
/// ... or A this many (the dense `P_AA` and φ updates grow with |A|²).
pub(crate) const DEFAULT_ACTIVE_CAP: usize = 128;

/// The compressed representation of P between two global updates (see the module docs).
#[derive(Debug)]
pub(crate) struct Compressed {
    /// Whether slam scans start intervals ([`crate::filter::Ekf::set_compressed`]).
    pub enabled: bool,
    /// Whether an interval is going on.
    on: bool,
    /// State dimension at the last global update: B ⊆ `0..n0`, landmarks added since are in A.
    n0: usize,
    /// State indices of A, in slot order (the pose's three first).
    active: Vec<usize>,
    /// Slot in A of every state index (`NOT_ACTIVE` for B).
    slot: Vec<u32>,
    /// `P_AA` (|A| × |A|; the lower triangle is kept, read through [`sym`]).
    paa: DMatrix<f64>,
    /// Number of basis indices; `u` is `n0 × basis` column-major, column c the stored column of
    /// basis index c with the rows of A zeroed (so products with it touch only B).
    basis: usize,
    u: Vec<f64>,
    phi: DMatrix<f64>,
    /// ψ (lower triangle kept, like `paa`).
    psi: DMatrix<f64>,
    /// Current `P[i][i]` and `P[i+1][i]` for `i < n0` (meaningful in B).
    diag: Vec<f64>,
    sub: Vec<f64>,
    pub basis_cap: usize,
    pub active_cap: usize,
    /// Global updates so far.
    pub global_updates: u64,
    // Working memory.
    g: [Vec<f64>; 2],
    wb: [Vec<f64>; 2],
    vb: [Vec<f64>; 2],
    wa: [Vec<f64>; 2],
    ka: [Vec<f64>; 2],
}

impl Default for Compressed {
    fn default() -> Self {
        Self {
            enabled: false,
            on: false,
            n0: 0,
            active: Vec::new(),
            slot: Vec::new(),
            paa: DMatrix::zeros(0, 0),
            basis: 0,
            u: Vec::new(),
            phi: DMatrix::zeros(0, 0),
            psi: DMatrix::zeros(0, 0),
            diag: Vec::new(),
            sub: Vec::new(),
            basis_cap: DEFAULT_BASIS_CAP,
            active_cap: DEFAULT_ACTIVE_CAP,
            global_updates: 0,
            g: Default::default(),
            wb: Default::default(),
            vb: Default::default(),
            wa: Default::default(),
            ka: Default::default(),
        }
    }
}

/// `m[r][c]` of a symmetric matrix of which the lower triangle is kept.
#[inline(always)]
fn sym(m: &DMatrix<f64>, r: usize, c: usize) -> f64 {
    if r >= c { m[(r, c)] } else { m[(c, r)] }
}

/// An observation's H restricted to A: the pose block and the landmark block's slot.
pub(crate) struct ActiveH {
    pub pose: Option<Matrix2x3<f64>>,
    pub landmark: Option<(usize, Matrix2<f64>)>,
}

impl ActiveH {
    /// `(slot, H[row][that column])` over H's non-zero columns.
    fn columns(&self, row: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let pose = self
            .pose
            .iter()
            .flat_map(move |h| (0..POSE_DIM).map(move |c| (c, h[(row, c)])));
        let landmark = self
            .landmark
            .iter()
            .flat_map(move |(s, h)| (0..2).map(move |c| (s + c, h[(row, c)])));
        pose.chain(landmark)
    }
}

impl Compressed {
    pub fn is_on(&self) -> bool {
        self.on
    }

    /// Whether the interval has grown past its caps (time for a global update).
    pub fn is_full(&self) -> bool {
        self.on && (self.basis > self.basis_cap || self.active.len() > self.active_cap)
    }

    /// Starts an interval at `cov` (the pose active, nothing else).
    pub fn begin(&mut self, cov: &SymmetricCov) {
        let n0 = cov.dim();
        assert!(!self.on && n0 >= POSE_DIM);
        self.on = true;
        self.n0 = n0;
        self.active.clear();
        self.active.extend(0..POSE_DIM);
        self.slot.clear();
        self.slot.resize(n0, NOT_ACTIVE);
        for (s, slot) in self.slot.iter_mut().take(POSE_DIM).enumerate() {
            *slot = s as u32;
        }
        self.paa = DMatrix::from_fn(POSE_DIM, POSE_DIM, |r, c| cov.get(r, c));
        self.basis = POSE_DIM;
        self.u.clear();
        self.u.resize(n0 * POSE_DIM, 0.0);
        for c in 0..POSE_DIM {
            // Rows 3.. of the robot columns (contiguous); the pose rows stay zero.
            let column = &cov.lower_column(c)[POSE_DIM - c..];
            self.u[c * n0 + POSE_DIM..(c + 1) * n0].copy_from_slice(column);
        }
        self.phi = DMatrix::identity(POSE_DIM, POSE_DIM);
        self.psi = DMatrix::zeros(POSE_DIM, POSE_DIM);
        self.diag.clear();
        self.diag.extend((0..n0).map(|i| cov.get(i, i)));
        self.sub.clear();
        self.sub
            .extend((0..n0).map(|i| if i + 1 < n0 { cov.get(i + 1, i) } else { 0.0 }));
    }

    fn slot_of(&self, i: usize) -> Option<usize> {
        match self.slot.get(i) {
            Some(&s) if s != NOT_ACTIVE => Some(s as usize),
            _ => None,
        }
    }

    /// Whether state index `i` is in A.
    pub fn is_active(&self, i: usize) -> bool {
        self.slot_of(i).is_some()
    }

    /// `P_{a,i}` for slot `s` of A and `i` in B: φ_s · U_i.
    fn cross(&self, s: usize, i: usize) -> f64 {
        let n0 = self.n0;
        (0..self.basis)
            .map(|c| self.phi[(s, c)] * self.u[c * n0 + i])
            .sum()
    }

    /// `P[r][c]` now.
    pub fn entry(&self, cov: &SymmetricCov, r: usize, c: usize) -> f64 {
        match (self.slot_of(r), self.slot_of(c)) {
            (Some(a), Some(b)) => sym(&self.paa, a, b),
            (Some(a), None) => self.cross(a, c),
            (None, Some(b)) => self.cross(b, r),
            (None, None) => {
                let (i, j) = if r >= c { (r, c) } else { (c, r) };
                if i == j {
                    return self.diag[i];
                }
                if i == j + 1 {
                    return self.sub[j];
                }
                let n0 = self.n0;
                let mut quad = 0.0;
                for a in 0..self.basis {
                    let ui = self.u[a * n0 + i];
                    for b in 0..self.basis {
                        quad += ui * sym(&self.psi, a, b) * self.u[b * n0 + j];
                    }
                }
                cov.get(i, j) - quad
            }
        }
    }

    /// `P[0..3][i..i + 2]` now, the robot's rows against landmark index `i`: for a landmark
    /// in B one pass over the basis (six calls of [`Self::entry`] would make six), the same
    /// sums in the same order.
    pub fn pose_landmark_block(&self, cov: &SymmetricCov, i: usize) -> nalgebra::Matrix3x2<f64> {
        if self.slot_of(i).is_some() {
            return nalgebra::Matrix3x2::from_fn(|r, c| self.entry(cov, r, i + c));
        }
        let n0 = self.n0;
        let mut block = nalgebra::Matrix3x2::zeros();
        for c in 0..self.basis {
            let (u0, u1) = (self.u[c * n0 + i], self.u[c * n0 + i + 1]);
            for s in 0..POSE_DIM {
                let phi = self.phi[(s, c)];
                block[(s, 0)] += phi * u0;
                block[(s, 1)] += phi * u1;
            }
        }
        block
    }

    /// The 2×2 block `P[i.., i..]` of a landmark now.
    pub fn diagonal_block(&self, cov: &SymmetricCov, i: usize) -> Matrix2<f64> {
        Matrix2::from_fn(|r, c| self.entry(cov, i + r, i + c))
    }

    /// `P[i][i]` now.
    pub fn diagonal(&self, i: usize) -> f64 {
        match self.slot_of(i) {
            Some(s) => self.paa[(s, s)],
            None => self.diag[i],
        }
    }

    /// The slot of landmark index `i` in A, activating it first if it is in B.
    pub fn active_slot(&mut self, cov: &SymmetricCov, i: usize) -> usize {
        if let Some(s) = self.slot_of(i) {
            return s;
        }
        self.activate(cov, i);
        self.slot_of(i).expect("just activated")
    }

    /// Moves the landmark at state indices `j, j+1` (in B) into A and the basis.
    fn activate(&mut self, cov: &SymmetricCov, j: usize) {
        let (n0, k, na) = (self.n0, self.basis, self.active.len());
        assert!(j + 1 < n0 && !self.is_active(j) && !self.is_active(j + 1));
        let row = |u: &[f64], i: usize| (0..k).map(|c| u[c * n0 + i]).collect::<Vec<f64>>();
        let v = [row(&self.u, j), row(&self.u, j + 1)];
        // Its cross-covariances with A now, and its φ row over the old basis (−S_{jA₀} ψ).
        let cross: [Vec<f64>; 2] = std::array::from_fn(|e| {
            (0..na)
                .map(|s| (0..k).map(|c| self.phi[(s, c)] * v[e][c]).sum())
                .collect()
        });
        let phi_row: [Vec<f64>; 2] = std::array::from_fn(|e| {
            (0..k)
                .map(|c| -(0..k).map(|d| sym(&self.psi, c, d) * v[e][d]).sum::<f64>())
                .collect()
        });
        let block = Matrix2::new(self.diag[j], self.sub[j], self.sub[j], self.diag[j + 1]);
        // Its rows leave U (it is in A now) ...
        for c in 0..k {
            self.u[c * n0 + j] = 0.0;
            self.u[c * n0 + j + 1] = 0.0;
        }
        // ... and its stored columns enter it, rows of A (itself included) zeroed.
        for col in [j, j + 1] {
            let start = self.u.len();
            self.u.extend((0..n0).map(|i| cov.get(i, col)));
            for &a in self.active.iter().chain(&[j, j + 1]) {
                if a < n0 {
                    self.u[start + a] = 0.0;
                }
            }
        }
        self.basis = k + 2;
        self.psi.resize_mut(k + 2, k + 2, 0.0);
        self.push_active_pair(&cross, &block, &phi_row);
        self.phi[(na, k)] = 1.0;
        self.phi[(na + 1, k + 1)] = 1.0;
        self.active.extend([j, j + 1]);
        self.slot[j] = na as u32;
        self.slot[j + 1] = na as u32 + 1;
    }

    /// Appends two rows to A: their cross-covariances with A, their 2×2 block and their φ rows
    /// (over the leading basis columns; the rest zero). The caller extends `active`.
    fn push_active_pair(
        &mut self,
        cross: &[Vec<f64>; 2],
        block: &Matrix2<f64>,
        phi_row: &[Vec<f64>; 2],
    ) {
        let na = self.active.len();
        self.phi.resize_mut(na + 2, self.basis, 0.0);
        self.paa.resize_mut(na + 2, na + 2, 0.0);
        for (e, (cross, phi_row)) in cross.iter().zip(phi_row).enumerate() {
            for (c, &x) in phi_row.iter().enumerate() {
                self.phi[(na + e, c)] = x;
            }
            for (s, &x) in cross.iter().enumerate() {
                self.paa[(na + e, s)] = x;
                self.paa[(s, na + e)] = x;
            }
            for f in 0..2 {
                self.paa[(na + e, na + f)] = 0.5 * (block[(e, f)] + block[(f, e)]);
            }
        }
    }

    /// A landmark started at state index `n` (the state grew by 2) from the pose: `P_{lA} =
    /// G_r P_{pose,A}`, φ rows `G_r φ_pose`, `cov_ll` its block.
    pub fn add_landmark(&mut self, n: usize, gr: &Matrix2x3<f64>, cov_ll: &Matrix2<f64>) {
        let (na, k) = (self.active.len(), self.basis);
        assert!(n >= self.n0 && self.slot.len() == n);
        let pose_rows = |m: &DMatrix<f64>, e: usize, c: usize| {
            (0..POSE_DIM).map(|p| gr[(e, p)] * m[(p, c)]).sum::<f64>()
        };
        let cross: [Vec<f64>; 2] = std::array::from_fn(|e| {
            (0..na)
                .map(|s| {
                    (0..POSE_DIM)
                        .map(|p| gr[(e, p)] * sym(&self.paa, p, s))
                        .sum()
                })
                .collect()
        });
        let phi_row: [Vec<f64>; 2] =
            std::array::from_fn(|e| (0..k).map(|c| pose_rows(&self.phi, e, c)).collect());
        self.push_active_pair(&cross, cov_ll, &phi_row);
        self.active.extend([n, n + 1]);
        self.slot.extend([na as u32, na as u32 + 1]);
    }

    /// Drops the landmark at state indices `i, i+1`, one started in this interval (`i ≥ n0`):
    /// later state indices move down by two. Returns false (nothing changed) for an older one.
    pub fn remove_new_landmark(&mut self, i: usize) -> bool {
        if i < self.n0 {
            return false;
        }
        let s = self
            .slot_of(i)
            .expect("a landmark started in the interval is active");
        debug_assert_eq!(self.slot_of(i + 1), Some(s + 1));
        let paa = std::mem::replace(&mut self.paa, DMatrix::zeros(0, 0));
        self.paa = paa.remove_rows(s, 2).remove_columns(s, 2);
        let phi = std::mem::replace(&mut self.phi, DMatrix::zeros(0, 0));
        self.phi = phi.remove_rows(s, 2);
        self.active.drain(s..s + 2);
        for a in &mut self.active {
            if *a > i {
                *a -= 2;
            }
        }
        self.slot.drain(i..i + 2);
        for slot in &mut self.slot {
            if *slot != NOT_ACTIVE && *slot as usize > s {
                *slot -= 2;
            }
        }
        true
    }

    /// The pose block of `P_AA` (what the stored pose block is kept equal to).
    pub fn pose_block(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| sym(&self.paa, r, c))
    }
}
