//! The filter's enums as the protocol codes them: one conversion each way between
//! `kalmap-ekf` and `kalmap-protocol`, for the estimator and for the tools that read its
//! messages back (`kalmap eval --dataset mcap:`, `kalmap plot --consistency`); and the
//! protocol's input messages as filter inputs ([`input`]).

pub mod input;

use kalmap_ekf::{AssociationMethod, Mode};
use kalmap_protocol::{Association, EstimatorMode, Health};

pub fn ekf_mode(mode: EstimatorMode) -> Mode {
    match mode {
        EstimatorMode::Localization => Mode::Localization,
        EstimatorMode::Slam => Mode::Slam,
        EstimatorMode::PriorSlam => Mode::PriorSlam,
    }
}

pub fn mode_code(mode: Mode) -> u32 {
    match mode {
        Mode::Localization => EstimatorMode::Localization,
        Mode::Slam => EstimatorMode::Slam,
        Mode::PriorSlam => EstimatorMode::PriorSlam,
    }
    .as_u32()
}

pub fn ekf_health(health: Health) -> kalmap_ekf::Health {
    match health {
        Health::Ok => kalmap_ekf::Health::Ok,
        Health::Degraded => kalmap_ekf::Health::Degraded,
        Health::Lost => kalmap_ekf::Health::Lost,
    }
}

pub fn health_code(health: kalmap_ekf::Health) -> u32 {
    match health {
        kalmap_ekf::Health::Ok => Health::Ok,
        kalmap_ekf::Health::Degraded => Health::Degraded,
        kalmap_ekf::Health::Lost => Health::Lost,
    }
    .as_u32()
}

/// `None` for `keep`.
pub fn ekf_association(association: Association) -> Option<AssociationMethod> {
    match association {
        Association::Keep => None,
        Association::Known => Some(AssociationMethod::Known),
        Association::NearestNeighbor => Some(AssociationMethod::NearestNeighbor),
        Association::Jcbb => Some(AssociationMethod::Jcbb),
    }
}

pub fn association_code(method: AssociationMethod) -> u32 {
    match method {
        AssociationMethod::Known => Association::Known,
        AssociationMethod::NearestNeighbor => Association::NearestNeighbor,
        AssociationMethod::Jcbb => Association::Jcbb,
    }
    .as_u32()
}
