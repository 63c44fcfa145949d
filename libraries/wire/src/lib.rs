//! The filter's enums as the protocol codes them: one conversion each way between
//! `kalmap-ekf` and `kalmap-protocol`, for the estimator and for the tools that read its
//! messages back (`kalmap eval --dataset mcap:`, `kalmap plot --consistency`).

use kalmap_ekf::{AssociationMethod, Mode};
use kalmap_protocol::Association;

pub fn ekf_mode(mode: kalmap_protocol::Mode) -> Mode {
    match mode {
        kalmap_protocol::Mode::Localization => Mode::Localization,
        kalmap_protocol::Mode::Slam => Mode::Slam,
        kalmap_protocol::Mode::PriorSlam => Mode::PriorSlam,
    }
}

pub fn mode_code(mode: Mode) -> u32 {
    match mode {
        Mode::Localization => kalmap_protocol::Mode::Localization,
        Mode::Slam => kalmap_protocol::Mode::Slam,
        Mode::PriorSlam => kalmap_protocol::Mode::PriorSlam,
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
