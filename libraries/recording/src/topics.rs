//! The recorded topics: iceoryx2 service name, MCAP channel and schema name.

use kalmap_protocol::services::names;

/// The estimate channel, whose progress loggers report.
pub const ESTIMATE_CHANNEL: &str = "/kalmap/estimate";

/// One recorded topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    /// iceoryx2 service name (`kalmap/odometry`).
    pub service: &'static str,
    /// MCAP channel topic (`/kalmap/odometry`).
    pub channel: &'static str,
    /// MCAP schema name (`kalmap.Odometry`).
    pub schema_name: &'static str,
}

pub const ODOMETRY: Topic = Topic {
    service: names::ODOMETRY,
    channel: "/kalmap/odometry",
    schema_name: "kalmap.Odometry",
};
pub const GROUND_TRUTH: Topic = Topic {
    service: names::GROUND_TRUTH,
    channel: "/kalmap/ground_truth",
    schema_name: "kalmap.GroundTruth",
};
pub const SCAN: Topic = Topic {
    service: names::SCAN,
    channel: "/kalmap/scan",
    schema_name: "kalmap.Scan",
};
pub const ESTIMATE: Topic = Topic {
    service: names::ESTIMATE,
    channel: "/kalmap/estimate",
    schema_name: "kalmap.Estimate",
};
pub const STATE: Topic = Topic {
    service: names::STATE,
    channel: "/kalmap/state",
    schema_name: "kalmap.State",
};

/// All recorded topics.
pub const ALL: [Topic; 5] = [ODOMETRY, GROUND_TRUTH, SCAN, ESTIMATE, STATE];

/// The MCAP channel of an iceoryx2 service: `/` + service name.
pub fn channel_of(service: &str) -> Option<&'static str> {
    ALL.iter().find(|t| t.service == service).map(|t| t.channel)
}
