//! Modes and the semantics of switching between them at run time.

use super::{Ekf, UpdateOutcome};
use crate::association::provisional::Provisional;
use crate::map::{LandmarkMap, MapLandmark};
use nalgebra::Matrix2x3;

/// The estimator's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    Localization,
    Slam,
    PriorSlam,
}

crate::names::named_values!(Mode, UnknownMode, "mode", {
    Localization => "localization",
    Slam => "slam",
    PriorSlam => "prior-slam",
});

/// The result of an accepted switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeChange {
    pub previous: Mode,
    pub current: Mode,
    /// Landmarks that entered the state (from a map or from priors).
    pub landmarks_added: usize,
    /// Priors fused as direct observations of landmarks already in the state.
    pub priors_fused: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModeError {
    #[error("prior-slam needs priors, and none were given")]
    NoPriors,
    #[error("localization needs a map: none was given and the state holds no landmarks")]
    NoMap,
    #[error("a map can only be given when switching to or from localization")]
    MapNotApplicable,
    #[error("the prior for landmark {0} could not be fused (singular innovation covariance)")]
    PriorNotFused(u32),
}

/// The state's landmarks as a map: means with their 2×2 marginals.
pub(crate) fn map_from_state(
    landmarks: impl Iterator<Item = (u32, nalgebra::Vector2<f64>, nalgebra::Matrix2<f64>)>,
    provisional: &Provisional,
) -> LandmarkMap {
    let mut map = LandmarkMap::new();
    for (id, position_m, cov_m2) in landmarks.filter(|(id, _, _)| !provisional.is_tentative(*id)) {
        let cov_m2 = (cov_m2 + cov_m2.transpose()) * 0.5;
        // The marginal of a PSD matrix is PSD; if rounding says otherwise, keep the diagonal.
        let landmark = MapLandmark {
            id,
            position_m,
            cov_m2,
        };
        if map.insert(landmark).is_err() {
            let diagonal = nalgebra::Matrix2::from_diagonal(&cov_m2.diagonal().map(|v| v.max(0.0)));
            let _ = map.insert(MapLandmark {
                cov_m2: diagonal,
                ..landmark
            });
        }
    }
    map
}

impl Ekf {
    /// Whether a switch to localization given no map keeps the filter's own: the fixed map
    /// it already localizes against, or (from a SLAM mode) its state's landmarks, frozen.
    /// Otherwise the caller supplies the world's known map. The one rule every caller of
    /// [`Ekf::switch_mode`] (`kalmap eval`, the estimator's mode server) follows.
    pub fn keeps_its_map(&self) -> bool {
        if self.mode() == Mode::Localization {
            !self.fixed_map().is_empty()
        } else {
            self.state().landmark_count() > 0
        }
    }

    /// Installs the fixed map used in localization (and as the source of landmarks when
    /// switching from localization to a SLAM mode).
    pub fn set_fixed_map(&mut self, map: LandmarkMap) {
        self.fixed_map = map;
    }

    /// Switches mode between two updates. The pose mean and covariance are kept; what happens
    /// to the map depends on the transition:
    ///
    /// * `→ localization`: the fixed map becomes `map` if one is given, otherwise the current
    ///   SLAM map estimate (means and 2×2 marginals) is frozen as the fixed map. The state is cut
    ///   to the pose. From localization without a map nothing changes.
    /// * `localization → slam | prior-slam`: the fixed map's landmarks (or `map`'s) enter the
    ///   state with the map's covariance, uncorrelated with the pose.
    /// * `slam ↔ prior-slam`: the state is kept.
    /// * `→ prior-slam`, after the above: each prior for a landmark not yet in the state adds it
    ///   with the prior's mean and covariance, uncorrelated with everything; a prior for a
    ///   landmark already in the state is fused as a direct observation of its position (this
    ///   moves the pose too, through the correlations, like a loop closure).
    ///
    /// A refused switch leaves the filter unchanged.
    pub fn switch_mode(
        &mut self,
        target: Mode,
        map: Option<&LandmarkMap>,
        priors: Option<&LandmarkMap>,
    ) -> Result<ModeChange, ModeError> {
        self.settle();
        let previous = self.mode;
        let from_localization = previous == Mode::Localization;
        if map.is_some() && !from_localization && target != Mode::Localization {
            return Err(ModeError::MapNotApplicable);
        }
        if target == Mode::PriorSlam && priors.is_none_or(|p| p.is_empty()) {
            return Err(ModeError::NoPriors);
        }
        let mut change = ModeChange {
            previous,
            current: target,
            landmarks_added: 0,
            priors_fused: 0,
        };
        match target {
            Mode::Localization => {
                let frozen = match map {
                    Some(m) => m.clone(),
                    None if from_localization => self.fixed_map.clone(),
                    None => map_from_state(self.landmarks_now(), &self.provisional),
                };
                if frozen.is_empty() {
                    return Err(ModeError::NoMap);
                }
                self.fixed_map = frozen;
                self.state.truncate_to_pose();
                self.provisional.clear();
                self.first_estimates.landmarks.clear();
                self.seen_together.clear();
            }
            Mode::Slam | Mode::PriorSlam => {
                if from_localization {
                    let source = map.cloned().unwrap_or_else(|| self.fixed_map.clone());
                    change.landmarks_added += self.add_uncorrelated(&source);
                }
                if let (Mode::PriorSlam, Some(priors)) = (target, priors) {
                    // Fusion can fail part-way: restore the state so a refusal changes nothing.
                    let (state, counters) = (self.state.clone(), self.counters);
                    match self.fuse_priors(priors) {
                        Ok((added, fused)) => {
                            change.landmarks_added += added;
                            change.priors_fused += fused;
                        }
                        Err(e) => {
                            self.state = state;
                            self.counters = counters;
                            return Err(e);
                        }
                    }
                }
            }
        }
        self.mode = target;
        Ok(change)
    }

    /// Adds every landmark of `map` not yet in the state, uncorrelated with the rest.
    fn add_uncorrelated(&mut self, map: &LandmarkMap) -> usize {
        let mut added = 0;
        self.state
            .reserve_landmarks(self.state.landmark_count() + map.len());
        for landmark in map.iter() {
            if self.state.contains(landmark.id) {
                continue;
            }
            self.state.push_landmark(
                landmark.id,
                landmark.position_m,
                landmark.cov_m2,
                &Matrix2x3::zeros(),
            );
            self.first_estimates
                .landmarks
                .insert(landmark.id, landmark.position_m);
            added += 1;
        }
        added
    }

    /// Priors: new landmarks enter uncorrelated; known ones get a direct position observation.
    fn fuse_priors(&mut self, priors: &LandmarkMap) -> Result<(usize, usize), ModeError> {
        let mut fused = 0;
        for prior in priors.iter() {
            if let Some(index) = self.state.landmark_index(prior.id) {
                match self.fuse_position_prior(index, &prior.position_m, &prior.cov_m2) {
                    UpdateOutcome::Used { .. } => {
                        fused += 1;
                        self.counters.priors_fused += 1;
                    }
                    _ => return Err(ModeError::PriorNotFused(prior.id)),
                }
            }
        }
        let added = self.add_uncorrelated(priors);
        Ok((added, fused))
    }
}
