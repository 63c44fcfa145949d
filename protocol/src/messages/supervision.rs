//! What the launcher (`kalmap-launch`) supervises: each process's state and restart count, so
//! `kalmap status` can show restarts. Published on change and every second; history 1, so a
//! late subscriber gets the current table.

use iceoryx2::prelude::ZeroCopySend;

/// Processes one table can describe.
pub const MAX_SUPERVISED: usize = 16;
/// Bytes of a process name (longer names are cut).
pub const PROCESS_NAME_CAPACITY: usize = 32;

/// [`SupervisedProcess::state`] values.
pub mod process_state {
    pub const RUNNING: u32 = 0;
    /// Exited with a failure, waiting out its back-off before the restart.
    pub const RESTARTING: u32 = 1;
    pub const EXITED: u32 = 2;
    /// Could not be started, or failed for good.
    pub const FAILED: u32 = 3;

    pub fn as_str(state: u32) -> &'static str {
        match state {
            RUNNING => "running",
            RESTARTING => "restarting",
            EXITED => "exited",
            FAILED => "failed",
            _ => "unknown",
        }
    }
}

/// One supervised process.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("kalmap::SupervisedProcess")]
pub struct SupervisedProcess {
    /// UTF-8, zero-padded.
    pub name: [u8; PROCESS_NAME_CAPACITY],
    /// [`process_state`].
    pub state: u32,
    /// Restarts so far.
    pub restarts: u32,
    /// Of the current (or last) child; 0 if none.
    pub pid: u32,
    /// Last exit: the exit code, or −signal; 0 if it has not exited.
    pub last_exit: i32,
}

const _: () = assert!(size_of::<SupervisedProcess>() == 48);

impl SupervisedProcess {
    pub fn new(name: &str) -> Self {
        let mut p = Self::default();
        // Cut at a character boundary so the name stays valid UTF-8.
        let mut end = name.len().min(PROCESS_NAME_CAPACITY);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        p.name[..end].copy_from_slice(&name.as_bytes()[..end]);
        p
    }

    pub fn name(&self) -> String {
        let end = self
            .name
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(self.name.len());
        String::from_utf8_lossy(&self.name[..end]).into_owned()
    }
}

/// The launcher's table of processes.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("kalmap::Supervision")]
pub struct Supervision {
    /// Wall-clock time since the launcher started.
    pub uptime_ns: u64,
    pub seq: u64,
    /// Random per launcher process.
    pub launcher_instance: u64,
    pub count: u32,
    pub _pad: u32,
    pub processes: [SupervisedProcess; MAX_SUPERVISED],
}

const _: () = assert!(size_of::<Supervision>() == 32 + 48 * MAX_SUPERVISED);

impl Supervision {
    /// The described processes.
    pub fn processes(&self) -> &[SupervisedProcess] {
        &self.processes[..(self.count as usize).min(MAX_SUPERVISED)]
    }
}
