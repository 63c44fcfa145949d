//! Shared wire protocol of the kalmap process group.
//!
//! Everything two kalmap processes must agree on lives here, so that there is exactly one
//! definition of each message layout, service name and QoS setting:
//!
//! * [`messages`]: `#[repr(C)]` zero-copy message types (SI units in field names, every
//!   message carries `stamp_ns` and `seq`, layouts frozen by size assertions).
//! * [`services`]: service names and one `open_or_create` builder per service.
//! * [`domain`]: isolation of a process group (iceoryx2 prefix + root path) by name.
//! * [`mode`]: estimator mode / data-association enums with string forms for CLIs.
//!
//! The protocol deliberately has no linear-algebra dependency: matrices are flat row-major
//! arrays and consumers convert at the edges.

pub mod domain;
pub mod error;
pub mod event_loop;
#[allow(unsafe_code)] // a sample written in place in its iceoryx2 loan
pub mod loan;
pub mod messages;
pub mod mode;
pub mod services;

#[cfg(test)]
mod tests;

pub use domain::{
    DEFAULT_DOMAIN, DOMAIN_ENV, create_node, domain_config, domain_has_live_nodes, domain_prefix,
    domain_root_path, remove_domain_files, validate_domain_name,
};
pub use error::ProtocolError;
pub use loan::loan_default;
pub use messages::*;
pub use mode::{Association, ControlKind, EstimatorMode};

/// The iceoryx2 service variant used by every kalmap process (ports are `!Send`).
pub type Ipc = iceoryx2::prelude::ipc::Service;
