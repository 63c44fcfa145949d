//! A clear error when a peer was built against a different message layout.
//!
//! iceoryx2 compares the type name, size and alignment of payload and user header when a
//! service is opened and answers a mismatch with a bare `IncompatibleTypes` (request-response:
//! `IncompatibleRequestOrResponseType`). This module reads what the existing service carries
//! from its static config and names both sides, so a stale binary fails at start with e.g.
//! `kalmap/odometry carries payload kalmap::Odometry (48 B, align 8), this process expects
//! kalmap::Odometry (56 B, align 8)`.

use iceoryx2::prelude::{Node, ServiceName, ZeroCopySend};
use iceoryx2::service::Service as _;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::messaging_pattern::MessagingPattern;
use iceoryx2::service::static_config::message_type_details::{
    MessageTypeDetails, TypeDetail, TypeVariant,
};
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

use crate::{Ipc, ProtocolError};

/// Whether an `open_or_create` error is a type (layout) mismatch.
pub trait LayoutMismatch {
    fn is_layout_mismatch(&self) -> bool;
}

impl LayoutMismatch for PublishSubscribeOpenOrCreateError {
    fn is_layout_mismatch(&self) -> bool {
        matches!(
            self,
            Self::PublishSubscribeOpenError(PublishSubscribeOpenError::IncompatibleTypes)
        )
    }
}

impl LayoutMismatch for RequestResponseOpenOrCreateError {
    fn is_layout_mismatch(&self) -> bool {
        matches!(
            self,
            Self::RequestResponseOpenError(
                RequestResponseOpenError::IncompatibleRequestOrResponseType
            )
        )
    }
}

/// `name (size B, align a)`, with `[]` for a slice element type.
pub fn describe(detail: &TypeDetail) -> String {
    let name = String::from_utf8_lossy(detail.type_name().as_bytes_const()).into_owned();
    let slice = if detail.variant() == TypeVariant::Dynamic {
        "[]"
    } else {
        ""
    };
    format!(
        "{name}{slice} ({} B, align {})",
        detail.size(),
        detail.alignment()
    )
}

/// What this process expects for a fixed-size `T` (or a slice of `T`).
pub fn expected<T: ZeroCopySend>(variant: TypeVariant) -> String {
    describe(&TypeDetail::new::<T>(variant))
}

fn pair(details: &MessageTypeDetails) -> String {
    format!(
        "payload {}, user header {}",
        describe(&details.payload),
        describe(&details.user_header)
    )
}

/// What the existing service `name` carries, as far as it can be read.
fn existing(node: &Node<Ipc>, name: &str, pattern: MessagingPattern) -> String {
    let Ok(service_name) = ServiceName::new(name) else {
        return "an unreadable layout".into();
    };
    match Ipc::details(&service_name, node.config(), pattern) {
        Ok(Some(details)) => match details.static_details.messaging_pattern() {
            StaticPattern::PublishSubscribe(c) => pair(c.message_type_details()),
            StaticPattern::RequestResponse(c) => format!(
                "request {}; response {}",
                pair(c.request_message_type_details()),
                pair(c.response_message_type_details())
            ),
            other => format!("a {other} service"),
        },
        Ok(None) => "nothing any more (the service is gone)".into(),
        Err(e) => format!("an unreadable layout ({e:?})"),
    }
}

/// The error for a pub-sub service whose existing layout differs from `ours`.
pub fn pubsub_mismatch(node: &Node<Ipc>, name: &str, ours: String) -> ProtocolError {
    ProtocolError::IncompatibleLayout {
        service: name.to_owned(),
        theirs: existing(node, name, MessagingPattern::PublishSubscribe),
        ours,
    }
}

/// The error for a request-response service whose existing layout differs from `ours`.
pub fn request_response_mismatch(node: &Node<Ipc>, name: &str, ours: String) -> ProtocolError {
    ProtocolError::IncompatibleLayout {
        service: name.to_owned(),
        theirs: existing(node, name, MessagingPattern::RequestResponse),
        ours,
    }
}
