//! Errors of the protocol crate.

use thiserror::Error;

/// Everything that can go wrong while setting up kalmap communication.
#[derive(Debug, Error)]
pub enum ProtocolError {
    /// The domain name is not usable as a file-name prefix.
    #[error("invalid domain name {name:?}: {reason}")]
    InvalidDomain { name: String, reason: &'static str },
    /// Building the iceoryx2 configuration failed.
    #[error("iceoryx2 config for domain {domain:?}: {detail}")]
    Config { domain: String, detail: String },
    /// Creating an iceoryx2 node failed.
    #[error("creating node {name:?}: {detail}")]
    Node { name: String, detail: String },
    /// Opening or creating a service failed (after retries for transient errors).
    #[error("service {service:?} ({pattern}): {detail}")]
    Service {
        service: String,
        pattern: &'static str,
        detail: String,
    },
    /// A service exists with a different message layout: the peer that created it was built
    /// against another version of this protocol.
    #[error(
        "service {service:?} carries {theirs}, but this process expects {ours}: \
         a peer was built against a different message layout (rebuild every kalmap binary \
         from the same source, or remove the stale domain)"
    )]
    IncompatibleLayout {
        service: String,
        ours: String,
        theirs: String,
    },
    /// Removing domain files failed. (The cause is in the message, not chained as a source, so
    /// it is printed once either way.)
    #[error("removing domain files: {0}")]
    Io(std::io::Error),
    /// A string does not name a known enum value.
    #[error("unknown {what} {value:?} (expected one of: {expected})")]
    UnknownValue {
        what: &'static str,
        value: String,
        expected: &'static str,
    },
    /// A string does not fit its fixed-capacity message field.
    #[error("{field} is {len} bytes, at most {max} fit")]
    TooLong {
        field: &'static str,
        len: usize,
        max: usize,
    },
    /// iceoryx2 fixed-capacity strings hold ASCII only (no NUL).
    #[error("{field} must be ASCII without NUL")]
    NotAscii { field: &'static str },
    /// A numeric wire value does not map to a known enum value.
    #[error("invalid {what} value {value}")]
    InvalidWireValue { what: &'static str, value: u32 },
}

impl From<std::io::Error> for ProtocolError {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e)
    }
}
