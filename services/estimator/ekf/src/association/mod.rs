//! Data association: which landmark (if any) caused each observation of a scan.
//!
//! * `known`: the observation's id (simulator ids, MRCLAM barcodes).
//! * `nn`: maximum likelihood per observation — the candidate minimising NIS + ln det S inside
//!   the match gate; a new landmark only when every candidate is beyond the (wider) new-landmark
//!   gate; in between the observation is ambiguous and dropped.
//! * `jcbb`: joint compatibility branch and bound over the whole scan, with mutual exclusion,
//!   individual-compatibility pre-filtering and a node budget.
//!
//! Candidates are pre-filtered by a cheap distance test in the map frame, so the cost per
//! observation is linear in the map with a small constant, and the O(1) innovation
//! covariances are computed only for the few landmarks near the observation. Bearings are
//! wrapped in every comparison. New landmarks start tentative (see [`provisional`]).

mod candidates;
mod jcbb;
mod nn;
pub mod provisional;

pub use candidates::Candidate;
pub use provisional::ProvisionalConfig;

use crate::chi2;

/// Which association method the filter uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum AssociationMethod {
    Known,
    NearestNeighbor,
    Jcbb,
}

impl AssociationMethod {
    pub fn as_str(self) -> &'static str {
        match self {
            AssociationMethod::Known => "known",
            AssociationMethod::NearestNeighbor => "nn",
            AssociationMethod::Jcbb => "jcbb",
        }
    }
}

impl std::fmt::Display for AssociationMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown association {0:?} (expected known, nn or jcbb)")]
pub struct UnknownAssociation(pub String);

impl std::str::FromStr for AssociationMethod {
    type Err = UnknownAssociation;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "known" => Ok(Self::Known),
            "nn" => Ok(Self::NearestNeighbor),
            "jcbb" => Ok(Self::Jcbb),
            other => Err(UnknownAssociation(other.to_string())),
        }
    }
}

/// Gates, search region and budget of the association.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AssociationConfig {
    pub method: AssociationMethod,
    /// χ²(2) probability of the match gate (individual compatibility).
    pub match_probability: f64,
    /// χ²(2) probability beyond which an observation may start a new landmark.
    pub new_landmark_probability: f64,
    /// χ²(2k) probability of JCBB's joint compatibility test.
    pub joint_probability: f64,
    /// Slack added to the uncertainty-based search radius, metres.
    pub search_margin_m: f64,
    /// JCBB stops refining after this many search nodes (keeps a scan's cost bounded).
    pub jcbb_max_nodes: usize,
    pub provisional: ProvisionalConfig,
}

impl Default for AssociationConfig {
    fn default() -> Self {
        Self {
            method: AssociationMethod::Known,
            match_probability: 0.99,
            new_landmark_probability: 0.999_999,
            joint_probability: 0.99,
            search_margin_m: 1.0,
            jcbb_max_nodes: 20_000,
            provisional: ProvisionalConfig::default(),
        }
    }
}

impl AssociationConfig {
    pub fn with_method(method: AssociationMethod) -> Self {
        Self {
            method,
            ..Self::default()
        }
    }

    pub fn match_gate(&self) -> f64 {
        chi2::quantile(self.match_probability, 2.0)
    }

    pub fn new_landmark_gate(&self) -> f64 {
        chi2::quantile(self.new_landmark_probability, 2.0)
    }
}

/// What became of one observation of a scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    /// Fused with this landmark.
    Matched { landmark_id: u32, nis: f64 },
    /// Started this (tentative, unless known association) landmark.
    NewLandmark { landmark_id: u32 },
    /// Between the gates: could be a known landmark, or not; dropped.
    Ambiguous,
    /// Known association: outside the χ² gate.
    Rejected { nis: f64 },
    /// Localization: no map landmark matches (or the id is not in the map).
    Unmatched,
    /// Non-finite values, zero range or a singular innovation covariance.
    Degenerate,
}

impl Fate {
    pub fn landmark_id(&self) -> Option<u32> {
        match self {
            Fate::Matched { landmark_id, .. } | Fate::NewLandmark { landmark_id } => {
                Some(*landmark_id)
            }
            _ => None,
        }
    }
}

/// Ids the filter gives the landmarks it creates itself (nn / jcbb), above any id a dataset or
/// prior file uses.
pub const FIRST_CREATED_ID: u32 = 1_000_000;

/// The fate of an observation fused with known association (or after association).
pub(crate) fn fate_of(outcome: crate::filter::UpdateOutcome, landmark_id: u32) -> Fate {
    use crate::filter::UpdateOutcome;
    match outcome {
        UpdateOutcome::Used { nis } => Fate::Matched { landmark_id, nis },
        UpdateOutcome::Initialised { .. } => Fate::NewLandmark { landmark_id },
        UpdateOutcome::Rejected { nis } => Fate::Rejected { nis },
        UpdateOutcome::UnknownLandmark => Fate::Unmatched,
        UpdateOutcome::Degenerate => Fate::Degenerate,
    }
}
