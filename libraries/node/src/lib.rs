//! Plumbing every kalmap process shares: flow control of a producer over iceoryx2
//! ([`pacing`]), the log set-up ([`logging`]) and the flags they share ([`args`]).

pub mod args;
pub mod logging;
pub mod pacing;
