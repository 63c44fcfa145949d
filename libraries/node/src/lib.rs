//! Plumbing every kalmap process shares: flow control of a producer over iceoryx2
//! ([`pacing`]) and the log set-up ([`logging`]).

pub mod logging;
pub mod pacing;
