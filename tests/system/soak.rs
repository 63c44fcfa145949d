//! The soak (ignored: run it with `tools/soak.sh`): a long run at `--rate max` in slam mode
//! over a world of many landmarks. Every 1 000 updates (the estimator's full state, published
//! every 1 000 estimates) P must be exactly symmetric with its smallest eigenvalue ≥ 0; the
//! estimator's resident memory must stay flat once the map is complete; the estimator is never
//! restarted; and every `seq` of every raw topic is recorded.
//!
//! `KALMAP_SOAK_SIM_S` (default 3600) sets the simulated duration, `KALMAP_SOAK_LANDMARKS`
//! (default 500) the landmark count. Figures are printed as `soak: ...` lines.

use super::support::{Proc, TestDomain, logger_is_up, stop_all, wait_until};
use kalmap_protocol::StateHeader;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

const STATE_EVERY: u64 = 1000;
/// A flat memory profile: growth after the map is complete stays under this share.
const RSS_GROWTH_LIMIT: f64 = 0.10;

fn env_or(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A 240 m × 160 m rectangle (800 m a lap, 1.5 m/s) driven for `sim_s`, with `n` landmarks
/// alternating 5 m left and right of the path.
fn world(sim_s: f64, n: usize) -> String {
    let corners = [[0.0, 0.0], [240.0, 0.0], [240.0, 160.0], [0.0, 160.0]];
    let perimeter = 800.0;
    let mut landmarks = Vec::new();
    for k in 0..n {
        let s = perimeter * k as f64 / n as f64;
        let (mut along, mut side) = (s, 0);
        while along > [240.0, 160.0][side % 2] {
            along -= [240.0, 160.0][side % 2];
            side += 1;
        }
        let a: [f64; 2] = corners[side % 4];
        let b: [f64; 2] = corners[(side + 1) % 4];
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let (ux, uy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
        let offset = if k % 2 == 0 { 5.0 } else { -5.0 };
        let x = a[0] + ux * along - uy * offset;
        let y = a[1] + uy * along + ux * offset;
        landmarks.push(format!("[{}, {x:.3}, {y:.3}]", k + 1));
    }
    let laps = (sim_s / (perimeter / 1.5)).ceil() as u32 + 1;
    format!(
        r#"name = "soak"
control_period_s = 0.1
max_duration_s = {sim_s}
initial_pose = [0.0, 0.0, 0.0]

[world]
landmarks = [{}]

[path]
waypoints = [[240.0, 0.0], [240.0, 160.0], [0.0, 160.0], [0.0, 0.0]]
laps = {laps}
speed_mps = 1.5

[sensor]
max_range_m = 9.0
fov_rad = 3.14159
range_sigma_m = 0.1
bearing_sigma_rad = 0.01
period_s = 0.2
clutter_per_scan = 0.0
miss_probability = 0.0
hide_ids = false
"#,
        landmarks.join(", ")
    )
}

fn rss_kib(pid: i32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

struct Check {
    update: u64,
    landmarks: u32,
    asymmetry: f64,
    min_eigenvalue: f64,
    rss_kib: u64,
}

/// Symmetry and the smallest eigenvalue of the covariance in one state message.
fn check(header: &StateHeader, payload: &[f64], rss_kib: u64) -> Check {
    let n = header.n_landmarks as usize;
    let d = kalmap_protocol::state_dim(n);
    assert_eq!(payload.len(), kalmap_protocol::state_len(n), "state layout");
    let cov = &payload[n + d..];
    let mut asymmetry = 0.0_f64;
    for i in 0..d {
        for j in (i + 1)..d {
            asymmetry = asymmetry.max((cov[i * d + j] - cov[j * d + i]).abs());
        }
    }
    let p = nalgebra::DMatrix::from_row_slice(d, d, cov);
    Check {
        update: header.seq * STATE_EVERY,
        landmarks: header.n_landmarks,
        asymmetry,
        min_eigenvalue: p.symmetric_eigenvalues().min(),
        rss_kib,
    }
}

/// Per raw topic: the distinct seqs recorded and the largest (complete: count = max + 1),
/// and the estimator's own drop count from its last estimate.
fn seq_completeness(path: &std::path::Path) -> (BTreeMap<String, (u64, u64)>, u64) {
    #[derive(serde::Deserialize)]
    struct Seq {
        seq: u64,
        #[serde(default)]
        inputs_dropped: u64,
    }
    let mut dropped = 0;
    let bytes = std::fs::read(path).expect("recording");
    let mut seqs: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("a finished MCAP file") {
        let m = m.expect("a readable message");
        let topic = &m.channel.topic;
        if !topic.starts_with("/kalmap/") || topic.starts_with("/kalmap/viz") {
            continue;
        }
        let s: Seq = serde_json::from_slice(&m.data).expect("a seq");
        if topic == "/kalmap/estimate" {
            dropped = dropped.max(s.inputs_dropped);
        }
        seqs.entry(topic.clone()).or_default().push(s.seq);
    }
    let seqs = seqs
        .into_iter()
        .map(|(topic, mut s)| {
            s.sort_unstable();
            s.dedup();
            let max = s.last().copied().unwrap_or(0);
            (topic, (s.len() as u64, max))
        })
        .collect();
    (seqs, dropped)
}

#[test]
#[ignore = "a long soak: run tools/soak.sh"]
fn soak_at_rate_max_with_many_landmarks() {
    let sim_s = env_or("KALMAP_SOAK_SIM_S", 3600.0);
    let n = env_or("KALMAP_SOAK_LANDMARKS", 500.0) as usize;
    let domain = TestDomain::new("soak");
    let scenario = domain.path("soak.toml");
    std::fs::write(&scenario, world(sim_s, n)).expect("scenario");
    let dataset = format!("sim:{}", scenario.display());
    let recording = domain.path("soak.mcap");
    let every = STATE_EVERY.to_string();
    let started = Instant::now();
    let mut logger = Proc::spawn(
        &domain,
        "logger",
        "kalmap-logger",
        &[
            "--out",
            recording.to_str().expect("utf-8"),
            "--dataset",
            &dataset,
            // The whole decimated path in every path message grows with the run: keep them rare.
            "--viz-path-ms",
            "60000",
            "--viz-scene-ms",
            "10000",
        ],
    );
    let mut estimator = Proc::spawn(
        &domain,
        "estimator",
        "kalmap-estimator",
        &[
            "--dataset",
            &dataset,
            "--mode",
            "slam",
            "--state-every",
            &every,
            // At --rate max the producers wait for the estimator, so waiting for a starved
            // sensor costs nothing, while giving up on it after the default 500 ms would drop
            // its late scans (as every --rate max run in the project does).
            "--stall-timeout-ms",
            "3000",
        ],
    );
    let mut sensor = Proc::spawn(&domain, "sensor", "kalmap-sensor", &["--dataset", &dataset]);
    wait_until("the logger", Duration::from_secs(20), || {
        logger_is_up(&domain)
    });
    let node = kalmap_protocol::create_node(&domain.name, "soak").expect("node");
    let states = kalmap_protocol::services::state_service(&node)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("subscriber");
    let mut robot = Proc::spawn(
        &domain,
        "robot",
        "kalmap-robot",
        &["--dataset", &dataset, "--rate", "max", "--linger-s", "3"],
    );
    let pid = estimator.pid();
    let rss_start = rss_kib(pid);
    let mut checks: Vec<Check> = Vec::new();
    let mut instances = std::collections::BTreeSet::new();
    // Bounded: a generous wall-clock budget for the simulated duration.
    let deadline = started + Duration::from_secs_f64(600.0 + sim_s * 2.0);
    while robot.alive() {
        assert!(Instant::now() < deadline, "the soak ran out of time");
        assert!(estimator.alive(), "the estimator died: {}", estimator.log());
        while let Ok(Some(sample)) = states.receive() {
            let header = *sample.user_header();
            let payload = sample.payload().to_vec();
            drop(sample);
            instances.insert(header.estimator_instance);
            let c = check(&header, &payload, rss_kib(pid));
            eprintln!(
                "soak: update {} ({:.0} s wall): {} landmarks, asymmetry {:e}, min eigenvalue {:e}, RSS {} KiB",
                c.update,
                started.elapsed().as_secs_f64(),
                c.landmarks,
                c.asymmetry,
                c.min_eigenvalue,
                c.rss_kib
            );
            checks.push(c);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let rss_end = rss_kib(pid);
    stop_all(
        &mut [&mut sensor, &mut estimator, &mut logger],
        Duration::from_secs(120),
    );
    let wall_s = started.elapsed().as_secs_f64();

    let expected_updates = (sim_s * 10.0) as u64;
    assert!(
        checks.len() as u64 >= expected_updates / STATE_EVERY - 1,
        "a check every {STATE_EVERY} updates: {} checks",
        checks.len()
    );
    assert_eq!(instances.len(), 1, "no estimator restart");
    let worst_asym = checks.iter().map(|c| c.asymmetry).fold(0.0, f64::max);
    let min_eig = checks
        .iter()
        .map(|c| c.min_eigenvalue)
        .fold(f64::INFINITY, f64::min);
    // Memory once the map is complete (every landmark in the state).
    let full = checks
        .iter()
        .find(|c| c.landmarks as usize == n)
        .map_or(rss_start, |c| c.rss_kib);
    let last = checks.last().map_or(rss_end, |c| c.rss_kib);
    let (seqs, inputs_dropped) = seq_completeness(&recording);
    eprintln!(
        "soak: {sim_s} s simulated, {n} landmarks, {wall_s:.0} s wall, {} checks",
        checks.len()
    );
    eprintln!("soak: worst asymmetry {worst_asym:e}, smallest eigenvalue {min_eig:e}");
    eprintln!(
        "soak: estimator RSS {rss_start} KiB at start, {full} KiB with the full map, {last} KiB at the last check, {rss_end} KiB at the end"
    );
    for (topic, (count, max)) in &seqs {
        eprintln!("soak: {topic}: {count} distinct seqs recorded, max {max}");
    }
    eprintln!(
        "soak: inputs the estimator dropped (its last estimate's inputs_dropped): {inputs_dropped}"
    );
    assert_eq!(inputs_dropped, 0, "the estimator used every input");
    assert_eq!(worst_asym, 0.0, "P exactly symmetric at every check");
    assert!(min_eig >= 0.0, "smallest eigenvalue {min_eig:e}");
    assert!(
        (last as f64) <= full as f64 * (1.0 + RSS_GROWTH_LIMIT),
        "RSS grew from {full} KiB to {last} KiB after the map was complete"
    );
    for (topic, (count, max)) in &seqs {
        assert_eq!(*count, max + 1, "{topic}: every seq 0..={max} recorded");
    }
    assert!(
        seqs.get("/kalmap/odometry")
            .is_some_and(|(c, _)| *c >= expected_updates),
        "the whole run was driven and recorded"
    );
}
