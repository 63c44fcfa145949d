//! Filter health: a windowed NIS χ² test on the innovations, the "lost" flag.
//!
//! For a consistent filter each innovation's NIS `νᵀS⁻¹ν` is χ²(2), independent across
//! innovations, so the sum over the last `W` innovations is χ²(2W). The test compares that
//! sum with two quantiles of χ²(2n) (`n ≤ W` innovations in the window):
//!
//! * `ok` up to the `degraded_probability` quantile (1 − 1e-4: a consistent filter leaves it
//!   about once per 10 000 independent windows; a 150 s simulated run holds about 75 of them,
//!   so fewer than 1 % of healthy runs see a false `degraded`. At 0.999 it was 8 % of runs in
//!   a 12-seed survey, as χ² predicts, which is too many to call the flag trustworthy);
//! * `degraded` above it: the innovations are larger than the covariance claims (an
//!   over-confident filter, noise worse than configured, a few wrong associations);
//! * `lost` above the `lost_probability` quantile (1 − 1e-12, where consistency is not in
//!   question any more: a kidnapped robot or a wrong map), or when observations keep coming
//!   and none has been fused for `lost_after_s` (everything gated out or unmatched).
//!
//! Innovations that were gated out count with their NIS: leaving them out would hide exactly
//! the innovations that say the filter is lost. The window is over innovations, not time, so
//! the test's power does not depend on how many landmarks are in view.

use crate::association::Fate;
use crate::chi2;
use std::collections::VecDeque;

/// Degrees of freedom of one range-bearing innovation.
pub const DOF_PER_INNOVATION: u32 = 2;

/// Window and thresholds of the test.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HealthConfig {
    /// Innovations in the window.
    pub window: usize,
    /// χ²(2n) probability above which the filter is `degraded`.
    pub degraded_probability: f64,
    /// χ²(2n) probability above which it is `lost`.
    pub lost_probability: f64,
    /// `lost` when no observation was fused for this long (sim time) ...
    pub lost_after_s: f64,
    /// ... while at least this many observations were offered.
    pub lost_after_offered: u64,
    /// Re-acquire when lost that way: after each further scan whose observations are all
    /// gated out, the pose covariance is scaled by this factor (1 = off), so the gate widens
    /// until the observations fit again. A filter that fused bad data (a sensor fault, a
    /// kidnap) is confidently wrong and would otherwise gate out every good observation after
    /// it and dead-reckon for ever.
    pub lost_pose_inflation: f64,
    /// ... until the position σ (√(σx² + σy²)) reaches this, m: beyond it the widened gate
    /// takes anything, and the next fit can throw the pose anywhere.
    #[serde(default = "default_lost_position_sigma_max_m")]
    pub lost_position_sigma_max_m: f64,
    /// ... or the heading σ reaches this, rad (45°: past it a linearised bearing means nothing).
    #[serde(default = "default_lost_heading_sigma_max_rad")]
    pub lost_heading_sigma_max_rad: f64,
}

fn default_lost_position_sigma_max_m() -> f64 {
    10.0
}

fn default_lost_heading_sigma_max_rad() -> f64 {
    std::f64::consts::FRAC_PI_4
}

impl Default for HealthConfig {
    fn default() -> Self {
        Self {
            window: 50,
            degraded_probability: 1.0 - 1e-4,
            lost_probability: 1.0 - 1e-12,
            lost_after_s: 5.0,
            lost_after_offered: 10,
            lost_pose_inflation: 2.0,
            lost_position_sigma_max_m: default_lost_position_sigma_max_m(),
            lost_heading_sigma_max_rad: default_lost_heading_sigma_max_rad(),
        }
    }
}

/// The verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Health {
    Ok,
    Degraded,
    Lost,
}

impl Health {
    pub fn as_str(self) -> &'static str {
        match self {
            Health::Ok => "ok",
            Health::Degraded => "degraded",
            Health::Lost => "lost",
        }
    }
}

impl std::fmt::Display for Health {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The verdict with its statistic and thresholds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HealthStatus {
    pub health: Health,
    /// Innovations in the window.
    pub window_observations: usize,
    /// Sum of their NIS.
    pub nis_sum: f64,
    /// Degrees of freedom of `nis_sum` (2 per innovation).
    pub dof: u32,
    pub degraded_above: f64,
    pub lost_above: f64,
    /// Sim time since an observation was last fused (since the first scan if none was).
    pub since_accepted_s: f64,
    pub lost_after_s: f64,
}

/// The windowed test, fed with the fates of every scan.
#[derive(Debug, Clone)]
pub struct HealthMonitor {
    config: HealthConfig,
    window: VecDeque<f64>,
    /// `(degraded_above, lost_above)` for `n` = 1..=window innovations (index n − 1).
    thresholds: Vec<(f64, f64)>,
    first_scan_ns: Option<u64>,
    last_scan_ns: Option<u64>,
    last_accepted_ns: Option<u64>,
    offered_since_accepted: u64,
}

impl Default for HealthMonitor {
    fn default() -> Self {
        Self::new(HealthConfig::default())
    }
}

impl HealthMonitor {
    /// Panics on a window of 0 or probabilities outside (0, 1) (configuration, not input).
    pub fn new(config: HealthConfig) -> Self {
        assert!(
            config.window > 0,
            "the health window needs at least one innovation"
        );
        let thresholds = (1..=config.window)
            .map(|n| {
                let dof = f64::from(DOF_PER_INNOVATION) * n as f64;
                (
                    chi2::quantile(config.degraded_probability, dof),
                    chi2::quantile(config.lost_probability, dof),
                )
            })
            .collect();
        Self {
            config,
            window: VecDeque::with_capacity(config.window),
            thresholds,
            first_scan_ns: None,
            last_scan_ns: None,
            last_accepted_ns: None,
            offered_since_accepted: 0,
        }
    }

    pub fn config(&self) -> &HealthConfig {
        &self.config
    }

    /// Nothing fused for `lost_after_s` although observations keep coming.
    pub fn starved(&self) -> bool {
        self.since_accepted_s() >= self.config.lost_after_s
            && self.offered_since_accepted >= self.config.lost_after_offered
    }

    /// Sim time since an observation was last fused (since the first scan if none was).
    fn since_accepted_s(&self) -> f64 {
        let since_ns = match (
            self.last_scan_ns,
            self.last_accepted_ns.or(self.first_scan_ns),
        ) {
            (Some(now), Some(then)) => now.saturating_sub(then),
            _ => 0,
        };
        since_ns as f64 * 1e-9
    }

    /// Takes in the fates of one scan processed at `stamp_ns`.
    pub fn observe_scan(&mut self, stamp_ns: u64, fates: &[Fate]) {
        self.first_scan_ns.get_or_insert(stamp_ns);
        self.last_scan_ns = Some(stamp_ns);
        for fate in fates {
            let nis = match *fate {
                Fate::Matched { nis, .. } => {
                    self.last_accepted_ns = Some(stamp_ns);
                    self.offered_since_accepted = 0;
                    Some(nis)
                }
                Fate::Rejected { nis } | Fate::Confirming { nis, .. } => Some(nis),
                Fate::NewLandmark { .. } => None,
                Fate::Ambiguous | Fate::Unmatched | Fate::Degenerate => None,
            };
            if !matches!(fate, Fate::Matched { .. }) {
                self.offered_since_accepted += 1;
            }
            // A NaN NIS (singular S) says nothing either way; +∞ is kept (it is huge).
            if let Some(nis) = nis.filter(|v| !v.is_nan()) {
                if self.window.len() == self.config.window {
                    self.window.pop_front();
                }
                self.window.push_back(nis);
            }
        }
    }

    /// The verdict now.
    pub fn status(&self) -> HealthStatus {
        let n = self.window.len();
        let nis_sum: f64 = self.window.iter().sum();
        // An empty window has nothing to judge: sum 0 is not above thresholds of 0.
        let (degraded_above, lost_above) = match n {
            0 => (0.0, 0.0),
            n => self.thresholds[n - 1],
        };
        let health = if nis_sum > lost_above || self.starved() {
            Health::Lost
        } else if nis_sum > degraded_above {
            Health::Degraded
        } else {
            Health::Ok
        };
        HealthStatus {
            health,
            window_observations: n,
            nis_sum,
            dof: DOF_PER_INNOVATION * n as u32,
            degraded_above,
            lost_above,
            since_accepted_s: self.since_accepted_s(),
            lost_after_s: self.config.lost_after_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECOND: u64 = 1_000_000_000;

    fn matched(nis: f64) -> Fate {
        Fate::Matched {
            landmark_id: 1,
            nis,
        }
    }

    #[test]
    fn thresholds_are_the_chi2_quantiles_of_the_window() {
        let mut m = HealthMonitor::default();
        m.observe_scan(0, &[matched(2.0); 60]);
        let s = m.status();
        assert_eq!((s.window_observations, s.dof), (50, 100));
        assert!((s.nis_sum - 100.0).abs() < 1e-12);
        // χ²(100): 0.9999 quantile 161.3 (tables).
        assert!((s.degraded_above - 161.3).abs() < 0.1, "{s:?}");
        assert!((chi2::cdf(s.lost_above, 100.0) - (1.0 - 1e-12)).abs() < 1e-13);
        assert_eq!(s.health, Health::Ok);
    }

    #[test]
    fn large_innovations_degrade_then_lose() {
        let mut m = HealthMonitor::default();
        m.observe_scan(0, &[matched(2.0); 50]);
        let degraded = m.status().degraded_above;
        // Push the sum just past the degraded threshold with innovations that still fuse.
        let extra = (degraded - 100.0) / 10.0 + 1.0;
        m.observe_scan(SECOND, &[matched(2.0 + extra); 10]);
        assert_eq!(m.status().health, Health::Degraded, "{:?}", m.status());
        // Gated-out innovations count with their (large) NIS.
        m.observe_scan(2 * SECOND, &[Fate::Rejected { nis: 400.0 }; 5]);
        assert_eq!(m.status().health, Health::Lost, "{:?}", m.status());
        // The window forgets: 50 good innovations later it is ok again.
        m.observe_scan(3 * SECOND, &[matched(1.0); 50]);
        assert_eq!(m.status().health, Health::Ok);
    }

    #[test]
    fn nothing_fused_for_too_long_is_lost_but_silence_is_not() {
        let mut m = HealthMonitor::default();
        m.observe_scan(0, &[matched(1.0)]);
        // Empty scans for a minute: nothing offered, nothing to judge.
        for k in 1..60 {
            m.observe_scan(k * SECOND, &[]);
        }
        assert_eq!(m.status().health, Health::Ok);
        // Observations that never match (unknown ids, ambiguous).
        let mut m = HealthMonitor::default();
        m.observe_scan(0, &[matched(1.0)]);
        for k in 1..=4 {
            m.observe_scan(
                k * SECOND,
                &[Fate::Unmatched, Fate::Ambiguous, Fate::Unmatched],
            );
        }
        assert_eq!(m.status().health, Health::Ok, "4 s is not yet too long");
        m.observe_scan(5 * SECOND, &[Fate::Unmatched]);
        let s = m.status();
        assert_eq!(s.health, Health::Lost, "{s:?}");
        assert!((s.since_accepted_s - 5.0).abs() < 1e-12);
        m.observe_scan(6 * SECOND, &[matched(1.0)]);
        assert_eq!(m.status().health, Health::Ok);
    }

    #[test]
    fn an_empty_window_is_ok_and_nan_is_ignored() {
        let mut m = HealthMonitor::default();
        assert_eq!(m.status().health, Health::Ok);
        m.observe_scan(0, &[Fate::Rejected { nis: f64::NAN }, Fate::Degenerate]);
        assert_eq!(m.status().window_observations, 0);
        m.observe_scan(0, &[Fate::Rejected { nis: f64::INFINITY }]);
        assert_eq!(m.status().health, Health::Lost);
    }
}
