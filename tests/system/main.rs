//! Multi-process tests of the kalmap process group. Each test runs its own iceoryx2 domain,
//! reaps every child it starts and bounds its own run time. The binaries must be built first
//! (`cargo build --workspace --bins`).

mod support;

mod association;

mod crashes;
mod dataset_replay;
mod domains;
#[allow(unsafe_code)] // kill(2) on a child the launcher reports
mod faults;
mod kidnap;
mod late_join;
mod late_logger;
mod launch;
mod logger_kill9;
mod mode_switch;
mod private;
mod recording_group;
mod recordings;
mod replay;
mod soak;
mod tracking;
mod validation;
mod victoria_park_replay;
