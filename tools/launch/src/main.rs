//! `kalmap-launch`: run the kalmap process group from a TOML launch file.
// The doc comments of `Args` are the `--help` text, written for a terminal, not rustdoc.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

#[allow(unsafe_code)] // prctl between fork and exec, kill(2) on a process group
mod child;
mod config;
mod output;
mod progress;
mod report;
mod run_stats;
mod status_line;
mod summary;
mod supervisor;
mod timestamp;
mod truth_match;
mod watch;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use kalmap_protocol::{DEFAULT_DOMAIN, DOMAIN_ENV, validate_domain_name};

use config::{LaunchFile, Vars};
use supervisor::{Entry, Outcome};

/// Start the kalmap process group (logger, estimator, sensor, robot by default) and stop it
/// in order.
///
/// Processes start in file order (consumers first) and stop in reverse order (producers
/// first, the logger last so it can finish its file). Each stop sends SIGINT to the child's
/// process group, waits grace_period_s, then SIGTERM, waits again, then SIGKILL.
/// A second Ctrl-C kills everything at once.
///
/// Exit codes: 0 after a clean run or --stop-after, 130 after Ctrl-C/SIGTERM, 1 if a
/// required process failed (or a config error).
///
/// Binaries are looked up next to this executable, then on PATH. Every child gets
/// KALMAP_DOMAIN; placeholders {name} {domain} {timestamp} {record} are expanded in args
/// and env values, and {restart} becomes "" on the first start and "-restart<N>" on the
/// N-th restart (so a restarted logger writes a new file).
///
/// Restart policy per process: restart = "never" | "on-failure" (a non-zero exit or a
/// signal), at most max_restarts times, after restart_delay_s doubling per restart (capped
/// at 30 s). `kalmap status` shows each process's state and restarts (the launcher
/// publishes them on kalmap/supervision).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Launch file; without it the built-in configs/sim.toml is used.
    config: Option<PathBuf>,

    /// End the run after this many seconds (ordered shutdown, exit 0). Overrides
    /// [launch] stop_after_s.
    #[arg(long)]
    stop_after: Option<f64>,

    /// Isolation domain passed to every child. Precedence, as for every kalmap binary: this
    /// flag, $KALMAP_DOMAIN, [launch] domain, "kalmap".
    #[arg(long)]
    domain: Option<String>,

    /// Print the expanded process list and exit.
    #[arg(long)]
    dry_run: bool,
}

fn main() -> ExitCode {
    kalmap_node::logging::subscriber("warn")
        .with_writer(|| output::Sink)
        .init();
    match run(Args::parse()) {
        Ok(code) => code,
        Err(e) => {
            output::line(true, &format!("[launch] error: {e:#}"));
            ExitCode::from(1)
        }
    }
}

/// The domain: the flag, then the environment, then the launch file, then the default (the
/// environment wins over the file, as it does for every other kalmap binary's default).
fn resolve_domain(flag: Option<String>, env: Option<String>, file: Option<String>) -> String {
    flag.or(env)
        .or(file)
        .unwrap_or_else(|| DEFAULT_DOMAIN.to_owned())
}

fn run(args: Args) -> anyhow::Result<ExitCode> {
    let file = LaunchFile::load(args.config.as_deref())?;
    let domain = resolve_domain(
        args.domain.clone(),
        std::env::var(DOMAIN_ENV).ok(),
        file.launch.domain.clone(),
    );
    validate_domain_name(&domain)?;

    let mut vars = Vars {
        name: file.launch.name.clone(),
        domain: domain.clone(),
        timestamp: timestamp::now_utc(),
        record: None,
    };
    vars.record = file
        .launch
        .record
        .as_deref()
        .filter(|r| !r.is_empty())
        .and_then(|r| vars.expand(r));

    let entries = build_entries(&file, &vars)?;
    if args.dry_run {
        for e in &entries {
            println!(
                "{}: {} {}",
                e.spec.name,
                e.spec.program.display(),
                e.spec.args.join(" ")
            );
        }
        return Ok(ExitCode::SUCCESS);
    }

    let signals = Arc::new(AtomicUsize::new(0));
    let counter = Arc::clone(&signals);
    ctrlc::set_handler(move || {
        counter.fetch_add(1, Ordering::SeqCst);
    })
    .context("installing the signal handler")?;

    let stop_after = args.stop_after.unwrap_or(file.launch.stop_after_s);
    anyhow::ensure!(
        stop_after.is_finite() && stop_after >= 0.0,
        "--stop-after must be >= 0"
    );
    let opts = supervisor::Options {
        grace: Duration::from_secs_f64(file.launch.grace_period_s),
        stop_after: (stop_after > 0.0).then(|| Duration::from_secs_f64(stop_after)),
        signals,
    };
    if let Some(r) = &vars.record {
        let first = r.replace("{restart}", &child::restart_tag(0));
        output::line(
            true,
            &format!("[launch] domain {domain}, recording to {first}"),
        );
    }
    // The process table for `kalmap status`; the group runs without it if it cannot be set up.
    let reporter = report::Reporter::new(&domain)
        .map_err(|e| {
            output::line(
                true,
                &format!("[launch] no process table for status: {e:#}"),
            )
        })
        .ok();
    // The estimator's output for the status line and the summary; optional like the table.
    let watch = watch::Watch::new(&domain)
        .map_err(|e| output::line(true, &format!("[launch] no status from the group: {e:#}")))
        .ok();
    let finished = supervisor::run(entries, &opts, reporter, watch);
    let stats = finished.stats.unwrap_or_default();
    let summary = summary::Summary::of(
        &stats,
        finished.wall_s,
        finished.restarts,
        recordings(vars.record.as_deref(), finished.restarts),
    );
    output::line(false, &summary::format(&summary));
    remove_domain_leftovers(&domain);
    Ok(match finished.outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        Outcome::Interrupted => ExitCode::from(130),
        Outcome::RequiredFailed => ExitCode::from(1),
    })
}

/// The files a logger recording to `template` has written: the first start's and one per
/// restart (`{restart}`), those that exist.
fn recordings(template: Option<&str>, restarts: u32) -> Vec<PathBuf> {
    let Some(template) = template else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = (0..=restarts)
        .map(|n| PathBuf::from(template.replace("{restart}", &child::restart_tag(n))))
        .filter(|p| p.is_file())
        .collect();
    files.dedup();
    files
}

fn build_entries(file: &LaunchFile, vars: &Vars) -> anyhow::Result<Vec<Entry>> {
    let mut entries = Vec::new();
    for p in &file.processes {
        let args: Option<Vec<String>> = p.args.iter().map(|a| vars.expand(a)).collect();
        let env: Option<Vec<(String, String)>> = p
            .env
            .iter()
            .map(|(k, v)| vars.expand(v).map(|v| (k.clone(), v)))
            .collect();
        let (Some(args), Some(mut env)) = (args, env) else {
            output::line(
                true,
                &format!(
                    "[launch] {}: uses {{record}} but recording is off, skipped",
                    p.name
                ),
            );
            continue;
        };
        env.push((DOMAIN_ENV.to_owned(), vars.domain.clone()));
        entries.push(Entry {
            spec: child::Spec {
                name: p.name.clone(),
                program: child::resolve(&p.bin),
                args,
                env,
            },
            required: p.required,
            restart: p.restart,
            max_restarts: p.max_restarts,
            restart_delay: Duration::from_secs_f64(p.restart_delay_s),
        });
    }
    anyhow::ensure!(!entries.is_empty(), "nothing to start");
    Ok(entries)
}

/// Once every child is gone, removes what iceoryx2 leaves behind even after a clean exit (the
/// per-prefix management segment and the empty root directory), unless some other process
/// still has a node in the domain.
fn remove_domain_leftovers(domain: &str) {
    match kalmap_protocol::domain_has_live_nodes(domain) {
        Ok(false) => {
            if let Err(e) = kalmap_protocol::remove_domain_files(domain) {
                output::line(
                    true,
                    &format!("[launch] could not remove the domain's files: {e}"),
                );
            }
        }
        Ok(true) => output::line(
            true,
            &format!("[launch] domain {domain} still has live nodes; leaving its files"),
        ),
        Err(e) => output::line(true, &format!("[launch] {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::resolve_domain;

    #[test]
    fn the_flag_then_the_environment_then_the_file_name_the_domain() {
        let some = |s: &str| Some(s.to_owned());
        assert_eq!(resolve_domain(some("f"), some("e"), some("c")), "f");
        assert_eq!(resolve_domain(None, some("e"), some("c")), "e");
        assert_eq!(resolve_domain(None, None, some("c")), "c");
        assert_eq!(
            resolve_domain(None, None, None),
            kalmap_protocol::DEFAULT_DOMAIN
        );
    }
}
