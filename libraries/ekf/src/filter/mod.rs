//! The EKF serving all three modes: localization, SLAM and prior-SLAM.
//!
//! * `localization`: the state is the pose only; landmarks come from a fixed map whose 2×2
//!   covariance is added to the innovation covariance (the map is uncertain but not estimated).
//! * `slam`: a landmark enters the state the first time it is seen (undelayed initialisation
//!   with the full cross-covariance).
//! * `prior-slam`: SLAM where landmarks with a prior start in the state, uncorrelated with the
//!   pose; a prior for a landmark already in the state is fused as a direct observation of its
//!   position, which acts like a loop closure.
//!
//! Mode switches are described on [`Ekf::switch_mode`].

mod batch;
mod compressed;
#[allow(unsafe_code)] // AVX2 / AVX-512 kernels behind runtime feature checks
mod downdate;
mod first_estimates;
pub mod iterated;
mod mode;
#[allow(unsafe_code)] // AVX2 / AVX-512 kernels behind runtime feature checks
mod pending;
mod predict;
#[allow(unsafe_code)] // AVX2 / AVX-512 kernels behind runtime feature checks
mod update;

pub use first_estimates::Linearisation;
pub use mode::{Mode, ModeChange, ModeError};
pub use update::UpdateOutcome;
pub(crate) use update::innovation;

/// The id of an observation whose landmark is not known (ids hidden, clutter).
pub const UNKNOWN_ID: u32 = u32::MAX;

use crate::association::provisional::Provisional;
use crate::association::{AssociationConfig, AssociationMethod, FIRST_CREATED_ID};
use crate::chi2;
use crate::map::LandmarkMap;
use crate::motion::MotionModel;
use crate::observation::{RangeBearing, RangeBearingModel};
use crate::state::EkfState;
use nalgebra::{Matrix2, Matrix3, Vector3};

/// Sensor noise, gate and sensor geometry.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FilterConfig {
    /// σ of a range at zero range, metres (see `range_sigma_per_m`).
    pub range_sigma_m: f64,
    /// Growth of the range σ with range, metres per metre: σ_r(r) = `range_sigma_m` +
    /// `range_sigma_per_m`·r (a camera's depth error grows with depth). 0: a constant σ.
    #[serde(default)]
    pub range_sigma_per_m: f64,
    pub bearing_sigma_rad: f64,
    /// Probability mass inside the χ²(2) innovation gate; observations outside are rejected.
    pub gate_probability: f64,
    pub sensor: RangeBearingModel,
    /// σ of a measurement's time stamp, seconds: while the robot turns at ω, a stamp error
    /// of σₜ is a bearing error of ω·σₜ, so R's bearing variance gains (ω σₜ)². 0: off.
    pub stamp_sigma_s: f64,
    /// Gauss–Newton iterations of a known-association update (1: the plain EKF; see
    /// [`iterated`]).
    pub update_iterations: u32,
    /// Where Jacobians are evaluated in slam and prior-slam (see `first_estimates`; the
    /// iterated update always relinearises at its iterates).
    #[serde(default)]
    pub linearisation: Linearisation,
    /// A Cauchy loss on observations: one of NIS d² (at the prior) is fused with weight
    /// 1 / (1 + d²/c), R divided by it, where c is this value (the NIS at which the weight is
    /// one half). 0: off, every observation inside the gate fused at full weight.
    #[serde(default)]
    pub cauchy_half_weight_nis: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            range_sigma_m: 0.1,
            range_sigma_per_m: 0.0,
            bearing_sigma_rad: 0.01,
            gate_probability: 0.999,
            sensor: RangeBearingModel::default(),
            update_iterations: 1,
            stamp_sigma_s: 0.0,
            linearisation: Linearisation::Current,
            cauchy_half_weight_nis: 0.0,
        }
    }
}

impl FilterConfig {
    /// σ of a range of `range_m`.
    pub fn range_sigma_at(&self, range_m: f64) -> f64 {
        self.range_sigma_m + self.range_sigma_per_m * range_m.abs()
    }

    /// R of a sighting at `range_m`.
    pub fn measurement_cov_at(&self, range_m: f64) -> Matrix2<f64> {
        Matrix2::new(
            self.range_sigma_at(range_m).powi(2),
            0.0,
            0.0,
            self.bearing_sigma_rad.powi(2),
        )
    }
}

/// What the filter has done so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub predictions: u64,
    pub observations_used: u64,
    pub observations_rejected: u64,
    pub observations_unknown: u64,
    pub observations_degenerate: u64,
    pub landmarks_initialised: u64,
    pub priors_fused: u64,
    /// Sum of the NIS of used observations (for the mean).
    pub nis_sum: f64,
    /// nn / jcbb: observations between the gates, dropped.
    pub observations_ambiguous: u64,
    /// Tentative landmarks removed for lack of confirmation.
    pub landmarks_removed: u64,
    /// Landmarks merged into another as its duplicate.
    #[serde(default)]
    pub landmarks_merged: u64,
}

/// One observation handed to the filter with its (known) association.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    pub landmark_id: u32,
    pub z: RangeBearing,
}

/// How [`Ekf::update_scan`] fuses a scan with known association.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ScanUpdate {
    /// One observation after the other, each linearised at the mean the previous one left
    /// (the default: relinearising is slightly more accurate, and cheap on small maps).
    #[default]
    Sequential,
    /// All observations of mapped landmarks folded into one pass over P
    /// ([`Ekf::update_batch`]): about 10× cheaper for a 10-observation scan on a large map.
    Batch,
}

/// How slam and prior-slam update P ([`Ekf::set_compressed`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceForm {
    /// All of P at every scan.
    #[default]
    Dense,
    /// The compressed EKF (`compressed`): the same estimate to rounding, much cheaper on
    /// large maps.
    Compressed,
}

crate::names::named_values!(CovarianceForm, UnknownCovarianceForm, "covariance form", {
    Dense => "dense",
    Compressed => "compressed",
});

/// Per-update working memory, kept between updates.
#[derive(Debug, Default)]
struct Scratch {
    /// `W = P Hᵀ` of one observation (two columns of length N) and the gain `K = W S⁻¹`.
    w0: Vec<f64>,
    w1: Vec<f64>,
    v0: Vec<f64>,
    v1: Vec<f64>,
    /// Columns of P read through held-back downdates: the robot's three, a landmark's two.
    robot_columns: [Vec<f64>; 3],
    landmark_columns: [Vec<f64>; 2],
    /// Batch: the linearised observations, `W` (N × 2m, column-major), S and its factor.
    rows: Vec<batch::Row>,
    w: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
}

/// The extended Kalman filter.
#[derive(Debug)]
pub struct Ekf {
    pub(crate) config: FilterConfig,
    gate_nis: f64,
    motion: Box<dyn MotionModel>,
    pub(crate) mode: Mode,
    pub(crate) state: EkfState,
    /// The fixed map used in localization.
    pub(crate) fixed_map: LandmarkMap,
    pub(crate) counters: Counters,
    /// Buffers reused by every update, so the hot path does not allocate.
    scratch: Scratch,
    /// Downdates of P held back while `hold_downdates` (nn over one scan), and P read through
    /// them: the same estimate bit for bit, with one pass over P per scan instead of one per
    /// observation.
    pub(crate) pending: pending::PendingDowndates,
    pub(crate) hold_downdates: bool,
    /// The compressed filter (see [`compressed`]), on between two global updates when enabled.
    pub(crate) compressed: compressed::Compressed,
    scan_update: ScanUpdate,
    pub(crate) association: AssociationConfig,
    /// Tentative landmarks (nn / jcbb with provisional landmarks on).
    pub(crate) provisional: Provisional,
    /// Id for the next landmark the filter creates itself.
    pub(crate) next_landmark_id: u32,
    /// Scans processed, and the scan at which each landmark was last matched or created.
    pub(crate) scans_seen: u64,
    pub(crate) last_matched_scan: std::collections::HashMap<u32, u64>,
    /// Re-acquisition votes: consecutive scans in which a long-unseen landmark would have been
    /// matched; enough of them in a row and it is matched like any other.
    pub(crate) reacquire_votes: std::collections::HashMap<u32, u32>,
    pub(crate) reacquire_votes_this_scan: Vec<u32>,
    /// Long-unseen landmarks withheld from this scan's association because more than one
    /// observation fits them: their votes are kept, neither counted nor reset.
    pub(crate) reacquire_held_this_scan: Vec<u32>,
    /// Consecutive scans each confirmed landmark went unseen while surely in view.
    pub(crate) misses_in_view: std::collections::HashMap<u32, u32>,
    /// Landmarks matched in one scan while merging is on: different landmarks, never merged.
    pub(crate) seen_together: crate::association::SeenTogether,
    /// Heading rate of the last prediction (for the time-stamp jitter term of R).
    pub(crate) heading_rate_radps: f64,
    /// Linearisation points of the first-estimates Jacobians (kept whether used or not).
    pub(crate) first_estimates: first_estimates::FirstEstimates,
}

impl Ekf {
    /// A filter in `slam` mode with the given initial pose.
    pub fn new(
        config: FilterConfig,
        motion: Box<dyn MotionModel>,
        pose: Vector3<f64>,
        pose_cov: Matrix3<f64>,
    ) -> Self {
        Self {
            gate_nis: chi2::quantile(config.gate_probability, 2.0),
            config,
            motion,
            mode: Mode::Slam,
            state: EkfState::new(pose, pose_cov),
            fixed_map: LandmarkMap::new(),
            counters: Counters::default(),
            scratch: Scratch::default(),
            pending: pending::PendingDowndates::default(),
            hold_downdates: false,
            compressed: compressed::Compressed::default(),
            scan_update: ScanUpdate::default(),
            association: AssociationConfig::default(),
            provisional: Provisional::default(),
            next_landmark_id: FIRST_CREATED_ID,
            scans_seen: 0,
            last_matched_scan: std::collections::HashMap::new(),
            reacquire_votes: std::collections::HashMap::new(),
            misses_in_view: std::collections::HashMap::new(),
            seen_together: crate::association::SeenTogether::default(),
            reacquire_votes_this_scan: Vec::new(),
            reacquire_held_this_scan: Vec::new(),
            heading_rate_radps: 0.0,
            first_estimates: first_estimates::FirstEstimates::default(),
        }
    }

    /// R for an observation at `range_m` now: the sensor's noise plus the bearing error a
    /// time-stamp error makes while turning.
    pub(crate) fn measurement_cov(&self, range_m: f64) -> Matrix2<f64> {
        let bearing_var = self.config.bearing_sigma_rad.powi(2)
            + (self.heading_rate_radps * self.config.stamp_sigma_s).powi(2);
        Matrix2::new(self.range_sigma_at(range_m).powi(2), 0.0, 0.0, bearing_var)
    }

    /// σ of a range of `range_m` under the association in force (see
    /// [`AssociationConfig::range_noise`]).
    pub(crate) fn range_sigma_at(&self, range_m: f64) -> f64 {
        match self.association.range_noise {
            Some(noise) if self.association.method != AssociationMethod::Known => {
                noise.sigma_at(range_m)
            }
            _ => self.config.range_sigma_at(range_m),
        }
    }

    /// Whether Jacobians are taken at first estimates now.
    pub(crate) fn uses_first_estimates(&self) -> bool {
        self.config.linearisation != Linearisation::Current && self.mode != Mode::Localization
    }

    /// Applies the held-back downdates to P (before anything reads P directly or changes its
    /// dimension).
    pub(crate) fn flush_downdates(&mut self) {
        self.pending.flush(&mut self.state.cov);
    }

    /// Brings P up to date everywhere: applies held-back downdates and ends a compressed
    /// interval with its global update. Before anything reads the landmarks' covariances from
    /// [`Ekf::state`] while compression is on (the mean and the pose covariance are always
    /// current).
    pub fn settle(&mut self) {
        self.flush_downdates();
        self.compressed.flush(&mut self.state.cov);
    }

    /// P now: the stored one, or in a compressed interval a copy brought up to date (O(N²·|A₀|),
    /// the interval going on, so the estimate is the same whether or not this is called).
    pub fn covariance_now(&self) -> std::borrow::Cow<'_, crate::state::SymmetricCov> {
        debug_assert!(self.pending.is_empty(), "read between scans");
        if self.compressed.is_on() {
            std::borrow::Cow::Owned(self.compressed.materialise(&self.state.cov))
        } else {
            std::borrow::Cow::Borrowed(&self.state.cov)
        }
    }

    /// Whether slam scans run the compressed filter (see [`Ekf::set_compressed`]).
    pub fn compressed(&self) -> bool {
        self.compressed.enabled
    }

    /// Runs slam and prior-slam scans (known association one observation at a time, or nn)
    /// with the compressed EKF: the same estimate in exact arithmetic, with the O(N²) work
    /// done once per interval of scans instead of once per scan. Turning it off settles P.
    pub fn set_compressed(&mut self, on: bool) {
        if !on {
            self.settle();
        }
        self.compressed.enabled = on;
    }

    /// When a compressed interval ends (at the next scan): once its basis exceeds `basis`
    /// state indices or A exceeds `active` (defaults 64 and 128, the fastest on Victoria Park).
    pub fn set_compressed_caps(&mut self, basis: usize, active: usize) {
        self.compressed.basis_cap = basis;
        self.compressed.active_cap = active;
    }

    /// Global updates of the compressed filter so far.
    pub fn global_updates(&self) -> u64 {
        self.compressed.global_updates
    }

    /// Starts (or, past its caps, renews) a compressed interval, if enabled, at a scan.
    pub(crate) fn begin_compressed_scan(&mut self) {
        if !self.compressed.enabled || self.mode == Mode::Localization {
            return;
        }
        if self.compressed.is_full() {
            self.settle();
        }
        if !self.compressed.is_on() {
            self.flush_downdates();
            self.compressed.begin(&self.state.cov);
        }
    }

    /// `P[r][c]`, through any held-back downdates.
    pub(crate) fn cov_entry(&self, r: usize, c: usize) -> f64 {
        if self.compressed.is_on() {
            return self.compressed.entry(&self.state.cov, r, c);
        }
        self.pending.entry(&self.state.cov, r, c)
    }

    /// `P[0..3][i..i + 2]`, the robot's rows against landmark index `i`, through any
    /// held-back downdates.
    pub(crate) fn cov_pose_landmark_block(&self, i: usize) -> nalgebra::Matrix3x2<f64> {
        if self.compressed.is_on() {
            return self.compressed.pose_landmark_block(&self.state.cov, i);
        }
        nalgebra::Matrix3x2::from_fn(|r, c| self.pending.entry(&self.state.cov, r, i + c))
    }

    /// `P[i.., i..]` (2×2), through any held-back downdates.
    pub(crate) fn cov_diagonal_block(&self, i: usize) -> Matrix2<f64> {
        if self.compressed.is_on() {
            return self.compressed.diagonal_block(&self.state.cov, i);
        }
        self.pending.diagonal_block(&self.state.cov, i)
    }

    /// The largest trace of a landmark's 2×2 marginal, through any held-back downdates (at
    /// least 0; infinite if one is NaN).
    pub(crate) fn largest_landmark_trace(&self) -> f64 {
        let first = crate::state::POSE_DIM;
        let blocks = self.state.landmark_count();
        if self.compressed.is_on() {
            return pending::largest_block_trace(first, blocks, |i| self.compressed.diagonal(i));
        }
        self.pending
            .largest_block_trace(&self.state.cov, first, blocks)
    }

    /// Makes room for `landmarks` in the state, so initialising one up to there is O(N) (beyond
    /// it the covariance storage grows by half, an O(N²) copy).
    pub fn reserve_landmarks(&mut self, landmarks: usize) {
        self.state.reserve_landmarks(landmarks);
    }

    /// How scans with known association are fused.
    pub fn scan_update(&self) -> ScanUpdate {
        self.scan_update
    }

    pub fn set_scan_update(&mut self, scan_update: ScanUpdate) {
        self.scan_update = scan_update;
    }

    /// The association in use.
    pub fn association(&self) -> &AssociationConfig {
        &self.association
    }

    /// Changes the association (between two scans). Switching to `known` confirms every
    /// tentative landmark.
    pub fn set_association(&mut self, config: AssociationConfig) {
        if config.method == AssociationMethod::Known || !config.provisional.enabled {
            self.provisional.clear();
        }
        self.association = config;
    }

    /// Whether matching `id` now would re-acquire it after a long absence.
    pub(crate) fn is_reacquisition(&self, id: u32) -> bool {
        let votes = self.reacquire_votes.get(&id).copied().unwrap_or(0);
        self.is_long_unseen(id) && votes < self.association.reacquire_votes
    }

    /// Whether `id` has not been matched for `reacquire_after_scans` scans (votes aside).
    pub(crate) fn is_long_unseen(&self, id: u32) -> bool {
        let last = self.last_matched_scan.get(&id).copied().unwrap_or(0);
        self.scans_seen.saturating_sub(last) > self.association.reacquire_after_scans
    }

    /// Whether a landmark of the state is confirmed (not tentative).
    pub fn is_confirmed(&self, id: u32) -> bool {
        self.state.contains(id) && !self.provisional.is_tentative(id)
    }

    /// Tentative landmarks currently in the state.
    pub fn tentative_count(&self) -> usize {
        self.provisional.len()
    }

    /// `(id, mean, marginal covariance)` of the confirmed landmarks, in slot order.
    pub fn confirmed_landmarks(
        &self,
    ) -> impl Iterator<Item = (u32, nalgebra::Vector2<f64>, Matrix2<f64>)> + '_ {
        self.landmarks_now()
            .filter(|(id, _, _)| !self.provisional.is_tentative(*id))
    }

    /// `(id, mean, marginal covariance)` of every landmark of the state, in slot order, current
    /// in a compressed interval too (unlike [`EkfState::landmarks`], which reads the stored P).
    pub fn landmarks_now(
        &self,
    ) -> impl Iterator<Item = (u32, nalgebra::Vector2<f64>, Matrix2<f64>)> + '_ {
        let ids = self.state.landmark_ids().iter().enumerate();
        ids.map(|(slot, &id)| {
            let i = crate::state::POSE_DIM + 2 * slot;
            let mean = self.state.mean.fixed_rows::<2>(i).into_owned();
            (id, mean, self.cov_diagonal_block(i))
        })
    }

    /// Mean and marginal covariance of landmark `id` now (see [`Ekf::landmarks_now`]).
    pub fn landmark_now(&self, id: u32) -> Option<(nalgebra::Vector2<f64>, Matrix2<f64>)> {
        let i = self.state.landmark_index(id)?;
        let mean = self.state.mean.fixed_rows::<2>(i).into_owned();
        Some((mean, self.cov_diagonal_block(i)))
    }

    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Scales the pose block of P by `factor` ≥ 1, cross-covariances unchanged: P plus
    /// (factor − 1)·P_pose in the corner, a sum of two PSD matrices, so P stays PSD.
    /// Places the robot at `pose` with covariance `pose_cov`, uncorrelated with the map: a
    /// re-localization, after which the old pose and its correlations say nothing.
    pub fn reset_pose(&mut self, pose: Vector3<f64>, pose_cov: Matrix3<f64>) {
        self.settle();
        for i in 0..3 {
            self.state.mean[i] = pose[i];
        }
        let cov = &mut self.state.cov;
        for row in 0..3 {
            for col in 0..=row {
                cov.set(row, col, pose_cov[(row, col)]);
            }
        }
        for row in 3..cov.dim() {
            for col in 0..3 {
                cov.set(row, col, 0.0);
            }
        }
        // The propagation restarts from the new pose.
        self.first_estimates.predicted_pose = None;
    }

    /// Moves the pose estimate by `(dx_m, dy_m, dtheta_rad)` in the map frame and leaves the
    /// covariance as it is: an injected fault (a kidnapped robot), for testing recovery.
    pub fn displace_pose(&mut self, offset: Vector3<f64>) {
        self.settle();
        for i in 0..3 {
            self.state.mean[i] += offset[i];
        }
        self.state.mean[2] = crate::angle::wrap_angle(self.state.mean[2]);
        self.first_estimates.predicted_pose = None;
    }

    /// Adds `terms` (landmark id, 2 × 3) to the landmarks' cross-covariance with the pose
    /// (what a state outside the filter, the odometry's scales, adds to a prediction). Dense
    /// P only; ids not in the state are skipped.
    pub fn add_to_pose_cross_covariance(&mut self, terms: &[(u32, nalgebra::Matrix2x3<f64>)]) {
        debug_assert!(!self.compressed.is_on() && self.pending.is_empty());
        for (id, m) in terms {
            let Some(i) = self.state.landmark_index(*id) else {
                continue;
            };
            for r in 0..2 {
                for c in 0..3 {
                    let value = self.state.cov.get(i + r, c) + m[(r, c)];
                    self.state.cov.set(i + r, c, value);
                }
            }
        }
    }

    /// The motion model the filter predicts with.
    pub fn motion(&self) -> &dyn MotionModel {
        self.motion.as_ref()
    }

    pub fn inflate_pose_covariance(&mut self, factor: f64) {
        self.settle();
        let cov = &mut self.state.cov;
        for row in 0..3 {
            for col in 0..=row {
                cov.set(row, col, cov.get(row, col) * factor);
            }
        }
    }

    pub fn state(&self) -> &EkfState {
        &self.state
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The fixed map used in localization (empty otherwise).
    pub fn fixed_map(&self) -> &LandmarkMap {
        &self.fixed_map
    }

    /// The NIS threshold of the gate.
    pub fn gate_nis(&self) -> f64 {
        self.gate_nis
    }

    /// The landmarks the filter currently believes in: the state's in SLAM modes, the fixed map
    /// in localization.
    pub fn current_map(&self) -> LandmarkMap {
        match self.mode {
            Mode::Localization => self.fixed_map.clone(),
            Mode::Slam | Mode::PriorSlam => {
                mode::map_from_state(self.landmarks_now(), &self.provisional)
            }
        }
    }
}

#[cfg(test)]
mod range_noise_tests {
    use super::*;
    use crate::association::RangeNoise;
    use crate::motion::{VelocityModel, VelocityNoise};

    #[test]
    fn the_association_in_force_decides_the_range_noise() {
        let config = FilterConfig {
            range_sigma_m: 0.5,
            range_sigma_per_m: 0.1,
            ..FilterConfig::default()
        };
        assert!((config.range_sigma_at(2.0) - 0.7).abs() < 1e-12);
        assert!((config.measurement_cov_at(2.0)[(0, 0)] - 0.49).abs() < 1e-12);
        let model = VelocityModel::new(VelocityNoise::default());
        let mut ekf = Ekf::new(
            config,
            Box::new(model),
            Vector3::zeros(),
            Matrix3::identity(),
        );
        let noise = RangeNoise {
            sigma_m: 0.01,
            sigma_per_m: 0.02,
        };
        // Known association keeps the filter's own noise, even with a range noise set.
        ekf.set_association(AssociationConfig {
            range_noise: Some(noise),
            ..AssociationConfig::default()
        });
        assert!((ekf.range_sigma_at(2.0) - 0.7).abs() < 1e-12);
        ekf.set_association(AssociationConfig {
            range_noise: Some(noise),
            ..AssociationConfig::with_method(AssociationMethod::Jcbb)
        });
        assert!((ekf.range_sigma_at(2.0) - 0.05).abs() < 1e-12);
        assert!((ekf.measurement_cov(2.0)[(0, 0)] - 0.0025).abs() < 1e-12);
    }
}
