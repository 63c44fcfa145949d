//! One supervised child: resolving, spawning into its own process group, signalling.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::output;

/// Find `bin`: a path if it contains `/`, else next to the launcher's executable (where
/// cargo puts the sibling binaries), else the bare name for a `PATH` lookup.
pub fn resolve(bin: &str) -> PathBuf {
    if bin.contains('/') {
        return PathBuf::from(bin);
    }
    let sibling = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(bin)));
    match sibling {
        Some(p) if p.is_file() => p,
        _ => PathBuf::from(bin),
    }
}

/// What `{restart}` becomes on the `attempt`-th start (0 = first).
pub fn restart_tag(attempt: u32) -> String {
    if attempt == 0 {
        String::new()
    } else {
        format!("-restart{attempt}")
    }
}

/// A fully expanded process to run.
#[derive(Debug, Clone)]
pub struct Spec {
    pub name: String,
    pub program: PathBuf,
    pub args: Vec<String>,
    pub env: Vec<(String, String)>,
}

/// Every child learns how often it has been restarted (0 on the first start).
pub const RESTART_ENV: &str = "KALMAP_RESTART";

impl Spec {
    /// The spec for its `attempt`-th start (0 = first): `{restart}` in args and env values
    /// becomes "" the first time and `-restart<N>` after that, so e.g. a restarted logger
    /// records to a new file instead of overwriting the first one.
    pub fn for_attempt(&self, attempt: u32) -> Spec {
        let tag = restart_tag(attempt);
        let sub = |s: &String| s.replace("{restart}", &tag);
        let mut env: Vec<(String, String)> =
            self.env.iter().map(|(k, v)| (k.clone(), sub(v))).collect();
        env.push((RESTART_ENV.to_owned(), attempt.to_string()));
        Spec {
            name: self.name.clone(),
            program: self.program.clone(),
            args: self.args.iter().map(sub).collect(),
            env,
        }
    }
}

/// Spawn `spec` as the leader of a new process group, with prefixed output.
///
/// Own process group: a terminal Ctrl-C reaches only the launcher, which then stops the
/// children in order; signals go to the whole group so `sh -c` grandchildren get them too.
pub fn spawn(spec: &Spec) -> anyhow::Result<Child> {
    let mut cmd = Command::new(&spec.program);
    cmd.args(&spec.args)
        .envs(spec.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    // If the launcher dies without stopping its children (kill -9, a panic), the kernel sends
    // them SIGTERM, so a group is never left running without its supervisor. Spawns happen on
    // the supervisor's (main) thread, whose exit is the launcher's.
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) == -1 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .with_context(|| format!("starting {} ({})", spec.name, spec.program.display()))?;
    if let Some(out) = child.stdout.take() {
        output::forward(spec.name.clone(), out, false);
    }
    if let Some(err) = child.stderr.take() {
        output::forward(spec.name.clone(), err, true);
    }
    Ok(child)
}

/// Send `sig` to the child's process group (pgid = pid, see [`spawn`]).
pub fn signal_group(child: &Child, sig: i32) {
    let Ok(pid) = i32::try_from(child.id()) else {
        return;
    };
    // SAFETY: kill(2) has no memory-safety preconditions; a stale group just gives ESRCH.
    unsafe {
        libc::kill(-pid, sig);
    }
}

/// Wait up to `timeout` for the child to exit (reaping it).
pub fn wait_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let t0 = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(st)) => return Some(st),
            Ok(None) => {}
            // ECHILD: already reaped elsewhere; treat as gone.
            Err(_) => return Some(ExitStatus::from_raw(0)),
        }
        if t0.elapsed() >= timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Short human form of an exit status: `rc=1`, `SIGKILL`.
pub fn describe(st: &ExitStatus) -> String {
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("rc={c}"),
        (None, Some(s)) => signal_name(s),
        _ => "unknown".into(),
    }
}

fn signal_name(s: i32) -> String {
    match s {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGABRT => "SIGABRT".into(),
        libc::SIGBUS => "SIGBUS".into(),
        other => format!("signal {other}"),
    }
}
