//! `kalmap bench pipeline`'s throughput figure: a recorded dataset (MRCLAM Dataset6 robot 1 by
//! default, ~900 s of data) replayed through logger, estimator, sensor and robot at
//! `--rate max`, as a multiple of real time, and how many messages did not reach the file.
//!
//! The clock runs from the robot's start until the logger has recorded the last estimate the
//! controls bring about (at the last record stamp); the scans after the last control (released
//! once the odometry stream has stalled) are not timed but are counted. Lost = expected minus recorded, per topic (odometry: every control; ground
//! truth: every record stamp inside the truth; scans and estimates: one per estimate stamp).

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::PortFactory;
use kalmap_protocol::services;
use kalmap_run_setup::DatasetRef;
use kalmap_run_setup::replay::{controls, estimate_stamps};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The figures of one replay.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ReplayFigures {
    pub data_s: f64,
    pub wall_s: f64,
    pub x_realtime: f64,
    pub estimates: u64,
    pub messages_lost: u64,
    /// CPU seconds (user + system) the logger, estimator, sensor and robot used up to the end
    /// of the timed part: which process holds the replay back.
    pub cpu_s: [f64; 4],
}

/// User + system CPU seconds of a child from /proc (a zombie keeps its times until reaped).
fn cpu_seconds(pid: u32) -> f64 {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are the 14th and 15th.
    let Some(after) = stat.rsplit_once(')').map(|(_, rest)| rest) else {
        return f64::NAN;
    };
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok());
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    match (ticks(11), ticks(12)) {
        (Some(u), Some(s)) if hz > 0.0 => (u + s) / hz,
        _ => f64::NAN,
    }
}

/// The group's children, killed and reaped with the domain's files removed, whatever happens.
struct Group {
    children: Vec<Child>,
    domain: String,
    dir: std::path::PathBuf,
}

impl Drop for Group {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = kalmap_protocol::remove_domain_files(&self.domain);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Group {
    fn spawn(&mut self, bin: &str, args: &[&str]) -> Result<()> {
        let exe = std::env::current_exe()?.with_file_name(bin);
        let child = Command::new(&exe)
            .args(args)
            .env(kalmap_protocol::DOMAIN_ENV, &self.domain)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        self.children.push(child);
        Ok(())
    }

    /// SIGINT to the child at `index`, then waits (bounded) for it.
    fn stop(&mut self, index: usize) -> Result<()> {
        let child = &mut self.children[index];
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGINT);
        }
        let deadline = Instant::now() + Duration::from_secs(30);
        while child.try_wait()?.is_none() {
            if Instant::now() > deadline {
                bail!("a child did not stop within 30 s");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(())
    }
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> Result<bool>) -> Result<()> {
    let deadline = Instant::now() + timeout;
    while !ready()? {
        if Instant::now() > deadline {
            bail!("timed out after {timeout:?} waiting for {what}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

pub fn mrclam_replay(dir: &Path, robot: u32) -> Result<ReplayFigures> {
    let spec = format!("mrclam:{}", dir.display());
    let loaded = DatasetRef::parse(&spec, robot)
        .context("an mrclam spec")?
        .load()
        .with_context(|| format!("reading {spec}"))?;
    let data = loaded.spec();
    // The robot sends every control; the estimator publishes from the run's start on.
    let first_ns = data.inputs.first().map_or(0, |i| i.stamp_ns());
    let start_ns = loaded.run_start_ns();
    let controls = controls(data, first_ns);
    let last_control_ns = controls.last().map_or(start_ns, |c| c.stamp_ns);
    let estimate_stamps = estimate_stamps(data, start_ns);
    let expected_estimates = estimate_stamps.len() as u64;
    // The last estimate the controls alone bring about (later ones wait for a stall).
    let timed_until_ns = estimate_stamps
        .iter()
        .copied()
        .filter(|s| *s <= last_control_ns)
        .max()
        .unwrap_or(start_ns);
    let expected_truth = data
        .record_stamps_ns
        .iter()
        .filter(|s| **s >= first_ns && data.truth.as_ref().is_some_and(|t| t.at(**s).is_some()))
        .count() as u64;

    let domain = format!("benchrp{}", std::process::id());
    let tmp = std::env::temp_dir().join(&domain);
    std::fs::create_dir_all(&tmp)?;
    let recording = tmp.join("run.mcap");
    let mut group = Group {
        children: Vec::new(),
        domain: domain.clone(),
        dir: tmp,
    };
    let robot_arg = robot.to_string();
    let out = recording.to_str().context("utf-8 temp path")?;
    group.spawn("kalmap-logger", &["--out", out, "--dataset", &spec])?;
    group.spawn(
        "kalmap-estimator",
        &[
            "--dataset",
            &spec,
            "--robot",
            &robot_arg,
            "--stall-timeout-ms",
            "3000",
        ],
    )?;
    group.spawn(
        "kalmap-sensor",
        &["--dataset", &spec, "--robot", &robot_arg],
    )?;

    let node = kalmap_protocol::create_node(&domain, "bench")?;
    let progress_service = services::progress_service(&node)?;
    let progress = progress_service
        .subscriber_builder()
        .create()
        .context("progress subscriber")?;
    let estimate_service = services::estimate_service(&node)?;
    let scan_service = services::scan_service(&node)?;
    wait_for(
        "the logger, estimator and sensor",
        Duration::from_secs(30),
        || {
            Ok(progress_service.dynamic_config().number_of_publishers() > 0
                && estimate_service.dynamic_config().number_of_publishers() > 0
                && scan_service.dynamic_config().number_of_publishers() > 0)
        },
    )?;
    let started = Instant::now();
    group.spawn(
        "kalmap-robot",
        &[
            "--dataset",
            &spec,
            "--robot",
            &robot_arg,
            "--rate",
            "max",
            "--linger-s",
            "0",
        ],
    )?;
    let mut recorded_ns = 0u64;
    wait_for(
        "the logger to record the last control's estimate",
        Duration::from_secs(900),
        || {
            while let Some(p) = progress.receive()? {
                recorded_ns = recorded_ns.max(p.stamp_ns);
            }
            Ok(recorded_ns >= timed_until_ns)
        },
    )?;
    let wall_s = started.elapsed().as_secs_f64();
    let mut cpu_s = [f64::NAN; 4];
    for (cpu, child) in cpu_s.iter_mut().zip(&group.children) {
        *cpu = cpu_seconds(child.id());
    }
    // The tail scans after the last control wait for the estimator's stall timeout.
    std::thread::sleep(Duration::from_secs(4));
    for index in [2, 1, 0] {
        group.stop(index)?; // sensor, estimator, then the logger finishes the file
    }
    let mut per_topic: std::collections::HashMap<String, u64> = Default::default();
    kalmap_recording::visit_recording(&recording, |m| {
        *per_topic.entry(m.topic).or_default() += 1;
        Ok::<(), kalmap_recording::ReadError>(())
    })
    .with_context(|| format!("reading {}", recording.display()))?;
    let count = |topic: &str| per_topic.get(topic).copied().unwrap_or(0);
    let lost = |expected: u64, topic: &str| expected.saturating_sub(count(topic));
    let messages_lost = lost(controls.len() as u64, "/kalmap/odometry")
        + lost(expected_truth, "/kalmap/ground_truth")
        + lost(expected_estimates, "/kalmap/scan")
        + lost(expected_estimates, "/kalmap/estimate");
    let data_s = (timed_until_ns - start_ns) as f64 * 1e-9;
    Ok(ReplayFigures {
        data_s,
        wall_s,
        x_realtime: data_s / wall_s,
        estimates: count("/kalmap/estimate"),
        messages_lost,
        cpu_s,
    })
}
