//! Logs of a kalmap process: `tracing` to stderr, filtered by `RUST_LOG` (else a default
//! level), one line per event.

use std::io::IsTerminal;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::SubscriberBuilder;
use tracing_subscriber::fmt::format::{DefaultFields, Format};

/// The subscriber of a kalmap process, before `.init()`: `RUST_LOG` if it is set and valid,
/// else `default_level` (`"info"` for the services, `"warn"` for the operator tools), written
/// to stderr, in colour only when stderr is a terminal (a process the launcher pipes, a log
/// file or a CI page gets plain text). A caller may still change the writer or the colours.
pub fn subscriber(
    default_level: &str,
) -> SubscriberBuilder<DefaultFields, Format, EnvFilter, fn() -> std::io::Stderr> {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_level)),
        )
        .with_writer(std::io::stderr as fn() -> std::io::Stderr)
        .with_ansi(std::io::stderr().is_terminal())
}

/// Installs [`subscriber`] with `default_level`.
pub fn init(default_level: &str) {
    subscriber(default_level).init();
}
