//! Retrying `open_or_create` on the transient errors iceoryx2 reports while another
//! process creates, cleans up or removes the same service (upstream #1578, #927, #619).

use core::fmt::Debug;
use std::time::Duration;

use iceoryx2::prelude::Node;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError, RequestResponseOpenOrCreateError,
};

use crate::{Ipc, ProtocolError};

/// How often `open_or_create` is attempted before giving up.
pub const ATTEMPTS: u32 = 6;

/// Errors worth another attempt after dead-node cleanup.
pub trait Transient {
    fn is_transient(&self) -> bool;
}

impl Transient for PublishSubscribeOpenOrCreateError {
    fn is_transient(&self) -> bool {
        use PublishSubscribeCreateError as C;
        use PublishSubscribeOpenError as O;
        match self {
            Self::SystemInFlux => true,
            Self::PublishSubscribeOpenError(e) => matches!(
                e,
                O::ServiceInCorruptedState | O::HangsInCreation | O::IsMarkedForDestruction
            ),
            Self::PublishSubscribeCreateError(e) => matches!(
                e,
                C::ServiceInCorruptedState
                    | C::HangsInCreation
                    | C::IsBeingCreatedByAnotherInstance
            ),
        }
    }
}

impl Transient for EventOpenOrCreateError {
    fn is_transient(&self) -> bool {
        use EventCreateError as C;
        use EventOpenError as O;
        match self {
            Self::SystemInFlux => true,
            Self::EventOpenError(e) => matches!(
                e,
                O::ServiceInCorruptedState | O::HangsInCreation | O::IsMarkedForDestruction
            ),
            Self::EventCreateError(e) => {
                matches!(
                    e,
                    C::ServiceInCorruptedState | C::IsBeingCreatedByAnotherInstance
                )
            }
        }
    }
}

impl Transient for RequestResponseOpenOrCreateError {
    fn is_transient(&self) -> bool {
        use RequestResponseCreateError as C;
        use RequestResponseOpenError as O;
        match self {
            Self::SystemInFlux => true,
            Self::RequestResponseOpenError(e) => matches!(
                e,
                O::ServiceInCorruptedState | O::HangsInCreation | O::IsMarkedForDestruction
            ),
            Self::RequestResponseCreateError(e) => matches!(
                e,
                C::ServiceInCorruptedState
                    | C::HangsInCreation
                    | C::IsBeingCreatedByAnotherInstance
            ),
        }
    }
}

/// Run `attempt` until it succeeds, fails permanently, or [`ATTEMPTS`] are used up.
/// Between attempts, dead nodes are cleaned up (that is what usually unblocks a corrupted
/// or half-removed service) and the delay grows.
pub fn with_retry<T, E: Transient + Debug>(
    node: &Node<Ipc>,
    service: &str,
    pattern: &'static str,
    mut attempt: impl FnMut() -> Result<T, E>,
) -> Result<T, ProtocolError> {
    let mut tries = 0;
    loop {
        tries += 1;
        match attempt() {
            Ok(v) => return Ok(v),
            Err(e) if e.is_transient() && tries < ATTEMPTS => {
                tracing::debug!(service, pattern, error = ?e, tries, "transient, retrying");
                node.blocking_cleanup_dead_nodes(Duration::from_millis(50));
                std::thread::sleep(Duration::from_millis(20 * u64::from(tries)));
            }
            Err(e) => {
                return Err(ProtocolError::Service {
                    service: service.to_owned(),
                    pattern,
                    detail: format!("{e:?} (after {tries} attempt(s))"),
                });
            }
        }
    }
}
