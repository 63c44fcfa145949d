//! Running the process group: start in order, watch, restart, stop in reverse order.

use std::process::{Child, ExitStatus};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crate::child::{self, Spec};
use crate::config::Restart;
use crate::output;
use crate::progress::StatusDisplay;
use crate::report::Reporter;
use crate::run_stats::RunStats;
use crate::status_line::{EstimatorView, Snapshot};
use crate::watch::Watch;
use kalmap_protocol::{SupervisedProcess, process_state};

/// How often children are polled.
const TICK: Duration = Duration::from_millis(50);
/// The group's topics are read this many times per tick, so the launcher's queues rarely
/// overflow at `--rate max` (when they do, the launcher loses samples, nobody else).
const WATCH_POLLS_PER_TICK: u32 = 5;
/// Restart back-off cap.
const MAX_BACKOFF: Duration = Duration::from_secs(30);

/// A process plus its supervision policy.
#[derive(Debug, Clone)]
pub struct Entry {
    pub spec: Spec,
    pub required: bool,
    pub restart: Restart,
    pub max_restarts: u32,
    pub restart_delay: Duration,
}

#[derive(Debug)]
enum State {
    Running(Child),
    /// Waiting to be restarted at the given instant.
    Backoff(Instant),
    Exited(ExitStatus),
    /// Could not be (re)started.
    Failed,
}

struct Slot {
    entry: Entry,
    state: State,
    restarts: u32,
    /// Of the current or last child.
    pid: u32,
    /// Exit code or −signal of the last exit (0 before any).
    last_exit: i32,
}

fn exit_code(st: &ExitStatus) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    st.code().unwrap_or_else(|| -st.signal().unwrap_or(0))
}

/// The table `kalmap status` shows.
fn table(slots: &[Slot]) -> Vec<SupervisedProcess> {
    slots
        .iter()
        .map(|s| {
            let mut p = SupervisedProcess::new(&s.entry.spec.name);
            p.state = match s.state {
                State::Running(_) => process_state::RUNNING,
                State::Backoff(_) => process_state::RESTARTING,
                State::Exited(_) => process_state::EXITED,
                State::Failed => process_state::FAILED,
            };
            p.restarts = s.restarts;
            p.pid = s.pid;
            p.last_exit = s.last_exit;
            p
        })
        .collect()
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// `--stop-after` elapsed or every child ended on its own, no required failure.
    Completed,
    /// SIGINT/SIGTERM to the launcher.
    Interrupted,
    /// A required child failed for good.
    RequiredFailed,
}

/// The end of a run, for the summary.
pub struct Finished {
    pub outcome: Outcome,
    /// Restarts of every process.
    pub restarts: u32,
    /// What the watch saw (`None`: the launcher could not subscribe).
    pub stats: Option<RunStats>,
    pub wall_s: f64,
}

pub struct Options {
    pub grace: Duration,
    pub stop_after: Option<Duration>,
    /// Incremented by the signal handler.
    pub signals: Arc<AtomicUsize>,
}

fn say(text: &str) {
    output::line(true, &format!("[launch] {text}"));
}

fn failed(st: &ExitStatus) -> bool {
    !st.success()
}

/// Run the group to the end; always reaps every child before returning.
pub fn run(
    entries: Vec<Entry>,
    opts: &Options,
    mut reporter: Option<Reporter>,
    mut topics: Option<Watch>,
) -> Finished {
    let mut display = StatusDisplay::new(output::stderr_is_terminal());
    let mut slots: Vec<Slot> = Vec::with_capacity(entries.len());
    let mut outcome = Outcome::Completed;
    let t0 = Instant::now();

    // Start in order (consumers first); stop early if a signal arrives meanwhile.
    for entry in entries {
        if opts.signals.load(Ordering::SeqCst) > 0 {
            break;
        }
        let mut pid = 0;
        let state = match child::spawn(&entry.spec.for_attempt(0)) {
            Ok(c) => {
                say(&format!("started {} (pid {})", entry.spec.name, c.id()));
                pid = c.id();
                State::Running(c)
            }
            Err(e) => {
                say(&format!("{e:#}"));
                State::Failed
            }
        };
        let required_failed = matches!(state, State::Failed) && entry.required;
        slots.push(Slot {
            entry,
            state,
            restarts: 0,
            pid,
            last_exit: 0,
        });
        if required_failed {
            outcome = Outcome::RequiredFailed;
            break;
        }
    }

    let mut last_status = Instant::now();
    let status_every = display.period();
    while outcome == Outcome::Completed {
        if opts.signals.load(Ordering::SeqCst) > 0 {
            say("interrupted, stopping");
            outcome = Outcome::Interrupted;
            break;
        }
        if opts.stop_after.is_some_and(|d| t0.elapsed() >= d) {
            say("stop-after elapsed, stopping");
            break;
        }
        if let Some(o) = watch(&mut slots) {
            outcome = o;
            break;
        }
        if slots
            .iter()
            .all(|s| matches!(s.state, State::Exited(_) | State::Failed))
        {
            say("all processes ended");
            break;
        }
        if last_status.elapsed() >= status_every {
            display.show(&snapshot(&slots, t0, topics.as_ref()));
            last_status = Instant::now();
        }
        if let Some(r) = reporter.as_mut() {
            r.report(table(&slots));
        }
        for _ in 0..WATCH_POLLS_PER_TICK {
            if let Some(w) = topics.as_mut() {
                w.poll();
            }
            std::thread::sleep(TICK / WATCH_POLLS_PER_TICK);
        }
    }
    if let Some(r) = reporter.as_mut() {
        r.report(table(&slots));
    }
    // The state the run ends in stays on screen, above the stop messages and the summary.
    display.last(&snapshot(&slots, t0, topics.as_ref()));

    if shutdown(&mut slots, opts) {
        outcome = Outcome::Interrupted;
    }
    // What the estimator published while it stopped.
    if let Some(w) = topics.as_mut() {
        w.poll();
    }
    for s in &slots {
        let end = match &s.state {
            State::Exited(st) => child::describe(st),
            _ => "not running".into(),
        };
        say(&format!(
            "{}: {end} (restarts: {})",
            s.entry.spec.name, s.restarts
        ));
    }
    Finished {
        outcome,
        restarts: slots.iter().map(|s| s.restarts).sum(),
        stats: topics.map(Watch::into_stats),
        wall_s: t0.elapsed().as_secs_f64(),
    }
}

/// Reap exits, apply restart policies. Returns an outcome when the group must stop.
fn watch(slots: &mut [Slot]) -> Option<Outcome> {
    let mut stop = None;
    for s in slots.iter_mut() {
        let name = s.entry.spec.name.clone();
        match &mut s.state {
            State::Running(c) => {
                let Ok(Some(st)) = c.try_wait() else { continue };
                say(&format!("{name} exited ({})", child::describe(&st)));
                s.last_exit = exit_code(&st);
                let e = &s.entry;
                if failed(&st) && e.restart == Restart::OnFailure && s.restarts < e.max_restarts {
                    let delay = e
                        .restart_delay
                        .saturating_mul(1 << s.restarts.min(16))
                        .min(MAX_BACKOFF);
                    say(&format!(
                        "restarting {name} in {:.1} s ({}/{})",
                        delay.as_secs_f64(),
                        s.restarts + 1,
                        e.max_restarts
                    ));
                    s.state = State::Backoff(Instant::now() + delay);
                } else {
                    s.state = State::Exited(st);
                    if e.required {
                        say(&format!("{name} is required, shutting down"));
                        // A clean exit of a required child ends the run "completed";
                        // a failure anywhere wins.
                        if failed(&st) {
                            stop = Some(Outcome::RequiredFailed);
                        } else {
                            stop.get_or_insert(Outcome::Completed);
                        }
                    }
                }
            }
            State::Backoff(at) if Instant::now() >= *at => {
                s.restarts += 1;
                match child::spawn(&s.entry.spec.for_attempt(s.restarts)) {
                    Ok(c) => {
                        say(&format!("restarted {name} (pid {})", c.id()));
                        s.pid = c.id();
                        s.state = State::Running(c);
                    }
                    Err(e) => {
                        say(&format!("{e:#}"));
                        s.state = State::Failed;
                        if s.entry.required {
                            stop = Some(Outcome::RequiredFailed);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    stop
}

/// What the status line shows now.
fn snapshot(slots: &[Slot], t0: Instant, watch: Option<&Watch>) -> Snapshot {
    let not_running = slots
        .iter()
        .filter_map(|s| {
            let n = &s.entry.spec.name;
            match &s.state {
                State::Running(_) => None,
                State::Backoff(_) => Some(format!("{n} restarting")),
                State::Exited(st) => Some(format!("{n} exited ({})", child::describe(st))),
                State::Failed => Some(format!("{n} failed")),
            }
        })
        .collect();
    Snapshot {
        wall_s: t0.elapsed().as_secs_f64(),
        estimator: watch.and_then(|w| EstimatorView::of(w.stats())),
        restarts: slots.iter().map(|s| s.restarts).sum(),
        not_running,
    }
}

/// Stop every child, producers first (reverse start order): SIGINT, grace, SIGTERM, grace,
/// SIGKILL, always reaping. A new signal to the launcher during this kills all remaining
/// children at once. Returns whether that happened.
fn shutdown(slots: &mut [Slot], opts: &Options) -> bool {
    let seen = opts.signals.load(Ordering::SeqCst);
    let mut forced = false;
    for s in slots.iter_mut().rev() {
        let name = s.entry.spec.name.clone();
        let State::Running(c) = &mut s.state else {
            if matches!(s.state, State::Backoff(_)) {
                s.state = State::Failed;
            }
            continue;
        };
        let mut status = None;
        if !forced {
            for sig in [libc::SIGINT, libc::SIGTERM] {
                say(&format!(
                    "stopping {name} ({})",
                    if sig == libc::SIGINT {
                        "SIGINT"
                    } else {
                        "SIGTERM"
                    }
                ));
                child::signal_group(c, sig);
                status = wait_or_signal(c, opts.grace, &opts.signals, seen);
                if status.is_some() {
                    break;
                }
                if opts.signals.load(Ordering::SeqCst) > seen {
                    say("second signal: killing everything");
                    forced = true;
                    break;
                }
                say(&format!(
                    "{name} did not stop within {:.1} s",
                    opts.grace.as_secs_f64()
                ));
            }
        }
        let st = match status {
            Some(st) => st,
            None => {
                child::signal_group(c, libc::SIGKILL);
                match c.wait() {
                    Ok(st) => st,
                    Err(_) => continue,
                }
            }
        };
        s.state = State::Exited(st);
    }
    forced
}

/// Wait for exit, giving up early if the launcher gets another signal.
fn wait_or_signal(
    c: &mut Child,
    timeout: Duration,
    signals: &AtomicUsize,
    seen: usize,
) -> Option<ExitStatus> {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child::wait_timeout(c, Duration::ZERO) {
            return Some(st);
        }
        if signals.load(Ordering::SeqCst) > seen || t0.elapsed() >= timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
