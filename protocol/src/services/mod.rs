//! Service names and one `open_or_create` builder per service.
//!
//! Every kalmap process opens services only through these functions, so the QoS in
//! [`qos`] is the same no matter which process starts first.
//!
//! Each pub-sub service has a paired **event service with the same name** (the messaging
//! pattern is part of the service identity): publishers `notify()` after each `send()`,
//! receivers attach a listener to a WaitSet. The mode service has two event services:
//! [`names::MODE`] (client → estimator: "request pending") and [`names::MODE_REPLY`]
//! (estimator → clients: "response sent").

pub mod layout;
pub mod qos;
pub mod retry;

use iceoryx2::prelude::IceoryxSend;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{Node, ServiceName};
use iceoryx2::service::builder::publish_subscribe::Builder as PubSubBuilder;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use crate::{
    Estimate, GroundTruth, Ipc, ModeReply, ModeRequest, Odometry, ProtocolError, Scan, StateHeader,
};
use iceoryx2::service::static_config::message_type_details::TypeVariant;
use layout::{LayoutMismatch, expected};
use qos::PubSubQos;
use retry::{Transient, with_retry};

/// Service names (also the MCAP topic names with a leading `/`).
pub mod names {
    pub const ODOMETRY: &str = "kalmap/odometry";
    pub const GROUND_TRUTH: &str = "kalmap/ground_truth";
    pub const SCAN: &str = "kalmap/scan";
    pub const ESTIMATE: &str = "kalmap/estimate";
    pub const STATE: &str = "kalmap/state";
    pub const MODE: &str = "kalmap/mode";
    /// Event-only service: the estimator notifies it after answering a mode request.
    pub const MODE_REPLY: &str = "kalmap/mode_reply";
    /// Consumers' progress (loggers), for `--rate max` pacing; not recorded.
    pub const PROGRESS: &str = "kalmap/progress";
    /// The launcher's table of supervised processes; not recorded.
    pub const SUPERVISION: &str = "kalmap/supervision";

    /// All pub-sub topics, in the order the logger records them.
    pub const TOPICS: &[&str] = &[ODOMETRY, GROUND_TRUTH, SCAN, ESTIMATE, STATE];
}

/// Port factory of a pub-sub service.
pub type PubSub<T, H = ()> = publish_subscribe::PortFactory<Ipc, T, H>;
/// Port factory of an event service.
pub type Events = event::PortFactory<Ipc>;
/// Port factory of the mode request-response service.
pub type ModeService = request_response::PortFactory<Ipc, ModeRequest, (), ModeReply, ()>;

fn service_name(name: &str) -> Result<ServiceName, ProtocolError> {
    ServiceName::new(name).map_err(|e| ProtocolError::Service {
        service: name.to_owned(),
        pattern: "name",
        detail: format!("{e:?}"),
    })
}

fn apply<P, H>(b: PubSubBuilder<P, H, Ipc>, q: &PubSubQos) -> PubSubBuilder<P, H, Ipc>
where
    P: core::fmt::Debug + IceoryxSend + ?Sized,
    H: core::fmt::Debug + ZeroCopySend,
{
    b.history_size(q.history)
        .subscriber_max_buffer_size(q.buffer)
        .subscriber_max_borrowed_samples(q.borrowed)
        .max_subscribers(q.max_subscribers)
        .max_publishers(q.max_publishers)
        .max_nodes(q.max_nodes)
        // Never let a stuck subscriber block a publisher (upstream #314).
        .enable_safe_overflow(true)
}

/// [`with_retry`], and on a layout mismatch the error from `mismatch` (naming both layouts).
fn checked<T, E: Transient + LayoutMismatch + core::fmt::Debug>(
    node: &Node<Ipc>,
    name: &str,
    pattern: &'static str,
    mismatch: impl FnOnce() -> ProtocolError,
    mut attempt: impl FnMut() -> Result<T, E>,
) -> Result<T, ProtocolError> {
    let mut incompatible = false;
    let result = with_retry(node, name, pattern, || {
        let r = attempt();
        incompatible = r.as_ref().err().is_some_and(|e| e.is_layout_mismatch());
        r
    });
    match result {
        Err(_) if incompatible => Err(mismatch()),
        other => other,
    }
}

/// Our side of a pub-sub service's layout, in the form [`layout`] reports the other side.
fn pubsub_layout<P: ZeroCopySend, H: ZeroCopySend>(variant: TypeVariant) -> String {
    format!(
        "payload {}, user header {}",
        expected::<P>(variant),
        expected::<H>(TypeVariant::FixedSize)
    )
}

fn fixed<T>(node: &Node<Ipc>, name: &str, q: &PubSubQos) -> Result<PubSub<T>, ProtocolError>
where
    T: core::fmt::Debug + ZeroCopySend,
{
    let sn = service_name(name)?;
    let ours = || pubsub_layout::<T, ()>(TypeVariant::FixedSize);
    checked(
        node,
        name,
        "publish-subscribe",
        || layout::pubsub_mismatch(node, name, ours()),
        || apply(node.service_builder(&sn).publish_subscribe::<T>(), q).open_or_create(),
    )
}

/// `kalmap/odometry` ([`qos::INPUT_QOS`]).
pub fn odometry_service(node: &Node<Ipc>) -> Result<PubSub<Odometry>, ProtocolError> {
    fixed(node, names::ODOMETRY, &qos::INPUT_QOS)
}

/// `kalmap/ground_truth` ([`qos::INPUT_QOS`]).
pub fn ground_truth_service(node: &Node<Ipc>) -> Result<PubSub<GroundTruth>, ProtocolError> {
    fixed(node, names::GROUND_TRUTH, &qos::INPUT_QOS)
}

/// `kalmap/scan` ([`qos::INPUT_QOS`]).
pub fn scan_service(node: &Node<Ipc>) -> Result<PubSub<Scan>, ProtocolError> {
    fixed(node, names::SCAN, &qos::INPUT_QOS)
}

/// `kalmap/estimate` ([`qos::ESTIMATE_QOS`]). Publish with [`crate::loan_default`].
pub fn estimate_service(node: &Node<Ipc>) -> Result<PubSub<Estimate>, ProtocolError> {
    fixed(node, names::ESTIMATE, &qos::ESTIMATE_QOS)
}

/// `kalmap/state`: `[f64]` slices with a [`StateHeader`] ([`qos::STATE_QOS`]); layout in
/// [`crate::messages::state`]. Create the publisher with
/// `.initial_max_slice_len(qos::STATE_INITIAL_SLICE_LEN)` and
/// `.allocation_strategy(AllocationStrategy::PowerOfTwo)`.
pub fn state_service(node: &Node<Ipc>) -> Result<PubSub<[f64], StateHeader>, ProtocolError> {
    let sn = service_name(names::STATE)?;
    let q = &qos::STATE_QOS;
    let ours = || pubsub_layout::<f64, StateHeader>(TypeVariant::Dynamic);
    checked(
        node,
        names::STATE,
        "publish-subscribe",
        || layout::pubsub_mismatch(node, names::STATE, ours()),
        || {
            apply(
                node.service_builder(&sn)
                    .publish_subscribe::<[f64]>()
                    .user_header::<StateHeader>(),
                q,
            )
            .open_or_create()
        },
    )
}

/// `kalmap/mode` request-response (estimator = server, tools = clients).
pub fn mode_service(node: &Node<Ipc>) -> Result<ModeService, ProtocolError> {
    let sn = service_name(names::MODE)?;
    let ours = || {
        format!(
            "request {}; response {}",
            pubsub_layout::<ModeRequest, ()>(TypeVariant::FixedSize),
            pubsub_layout::<ModeReply, ()>(TypeVariant::FixedSize)
        )
    };
    checked(
        node,
        names::MODE,
        "request-response",
        || layout::request_response_mismatch(node, names::MODE, ours()),
        || {
            node.service_builder(&sn)
                .request_response::<ModeRequest, ModeReply>()
                .max_servers(qos::MODE_MAX_SERVERS)
                .max_clients(qos::MODE_MAX_CLIENTS)
                .max_active_requests_per_client(qos::MODE_MAX_ACTIVE_REQUESTS_PER_CLIENT)
                .max_response_buffer_size(qos::MODE_RESPONSE_BUFFER)
                .open_or_create()
        },
    )
}

/// The event service named `name` (pair of a pub-sub or request-response service).
pub fn event_service(node: &Node<Ipc>, name: &str) -> Result<Events, ProtocolError> {
    let sn = service_name(name)?;
    with_retry(node, name, "event", || {
        node.service_builder(&sn)
            .event()
            .max_listeners(qos::EVENT_MAX_LISTENERS)
            .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
            .max_nodes(qos::EVENT_MAX_NODES)
            .open_or_create()
    })
}

/// Event pair of `kalmap/odometry`.
pub fn odometry_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::ODOMETRY)
}

/// `kalmap/progress` ([`qos::PROGRESS_QOS`]).
pub fn progress_service(node: &Node<Ipc>) -> Result<PubSub<crate::Progress>, ProtocolError> {
    fixed(node, names::PROGRESS, &qos::PROGRESS_QOS)
}

/// Event pair of `kalmap/progress`.
pub fn progress_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::PROGRESS)
}

/// Event pair of `kalmap/ground_truth`.
pub fn ground_truth_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::GROUND_TRUTH)
}

/// Event pair of `kalmap/scan`.
pub fn scan_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::SCAN)
}

/// Event pair of `kalmap/estimate`.
pub fn estimate_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::ESTIMATE)
}

/// Event pair of `kalmap/state`.
pub fn state_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::STATE)
}

/// "Request pending" events for the estimator (client notifies after sending a request).
pub fn mode_request_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::MODE)
}

/// "Reply sent" events for clients (estimator notifies after responding).
pub fn mode_reply_events(node: &Node<Ipc>) -> Result<Events, ProtocolError> {
    event_service(node, names::MODE_REPLY)
}

/// `kalmap/supervision` ([`qos::SUPERVISION_QOS`]): the launcher publishes, tools read.
pub fn supervision_service(node: &Node<Ipc>) -> Result<PubSub<crate::Supervision>, ProtocolError> {
    fixed(node, names::SUPERVISION, &qos::SUPERVISION_QOS)
}
