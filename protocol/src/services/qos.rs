//! Quality of service of every kalmap service, in one place.
//!
//! Whoever creates a service fixes these limits; openers asking for more fail. Every process
//! goes through the builders in [`super`], so the values below are what the system runs with.

/// Publish-subscribe limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubQos {
    /// Samples replayed to a late subscriber (pushed on the publisher's next send or
    /// `update_connections()`).
    pub history: usize,
    /// Per-subscriber queue; with safe overflow the oldest sample is dropped when full.
    pub buffer: usize,
    /// Samples a subscriber may hold at once.
    pub borrowed: usize,
    pub max_subscribers: usize,
    /// 2: a restarted publisher can join while its dead predecessor is not yet cleaned up.
    pub max_publishers: usize,
    pub max_nodes: usize,
}

/// Inputs (odometry, ground truth, scans): the last [`INPUT_HISTORY`] samples stay available,
/// so an estimator resuming from its checkpoint gets the inputs it missed while it was down
/// (51 s of the simulator's 10 Hz controls, 3.7 s of MRCLAM's ~137 Hz odometry). Every other
/// subscriber asks for the newest sample only (`history_request(1)`). The queue is as long as
/// the history (a subscriber's queue must hold what it asks for) and covers ~2 s at 256 Hz,
/// so a logger at full rate does not drop. Subscribers: estimator, sensor, 2 loggers, tests,
/// status tool, spare.
pub const INPUT_HISTORY: usize = 512;

/// Loggers' progress: a few publishers (loggers), few subscribers (robots, tests).
pub const PROGRESS_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 16,
    borrowed: 2,
    max_subscribers: 8,
    max_publishers: 8,
    max_nodes: 20,
};

/// The launcher's process table: the latest matters; one launcher (+1 restarting).
pub const SUPERVISION_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 4,
    borrowed: 1,
    max_subscribers: 8,
    max_publishers: 2,
    max_nodes: 20,
};

/// Inputs: see [`INPUT_HISTORY`].
pub const INPUT_QOS: PubSubQos = PubSubQos {
    history: INPUT_HISTORY,
    buffer: INPUT_HISTORY,
    borrowed: 2,
    max_subscribers: 8,
    max_publishers: 2,
    max_nodes: 20,
};

/// Estimates (~112 KiB each): a smaller queue keeps the segment size sane
/// (8 subscribers x 66 chunks x 112 KiB, sparse in /dev/shm).
pub const ESTIMATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 64,
    borrowed: 2,
    max_subscribers: 8,
    max_publishers: 2,
    max_nodes: 20,
};

/// Full state (O(n²) payload): latest value matters, keep the queue tiny.
pub const STATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    buffer: 4,
    borrowed: 1,
    max_subscribers: 8,
    max_publishers: 2,
    max_nodes: 20,
};

/// Initial slice length the state publisher should reserve (elements), = `state_len(64)`.
/// Use `AllocationStrategy::PowerOfTwo` on the publisher so growth reallocates rarely
/// (iceoryx2 allows at most 255 reallocations per publisher).
pub const STATE_INITIAL_SLICE_LEN: usize = crate::state_len(64);

/// Event services paired with each pub-sub / request-response service.
pub const EVENT_MAX_LISTENERS: usize = 16;
pub const EVENT_MAX_NOTIFIERS: usize = 16;
pub const EVENT_MAX_NODES: usize = 36;

/// Mode request-response: one estimator (+1 restarting), a few CLI clients.
pub const MODE_MAX_SERVERS: usize = 2;
pub const MODE_MAX_CLIENTS: usize = 8;
pub const MODE_MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
pub const MODE_RESPONSE_BUFFER: usize = 4;
