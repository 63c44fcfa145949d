//! An estimator that joins a running group without a checkpoint, on a dataset that publishes
//! no ground truth (MRCLAM Dataset9): in slam mode it starts a new map at the origin of a new
//! frame within a few seconds and says it joined late; in localization mode it places the robot
//! in the map from the sightings since it joined (global initialisation), and agrees with the
//! offline run, which starts from the file's first sightings.

use super::support::{Proc, Tap, TestDomain, wait_until};
use kalmap_protocol::{Estimate, Odometry, estimate_flags, services};
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn dataset9() -> String {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/mrclam/Dataset9");
    format!("mrclam:{}", dir.display())
}

/// `kalmap eval`'s localization trajectory of robot 1: position by stamp.
fn offline_localization(spec: &str, domain: &TestDomain) -> HashMap<u64, (f64, f64)> {
    let path = domain.path("offline.tum");
    let out = Command::new(super::support::bin("kalmap"))
        .args([
            "eval",
            "--dataset",
            spec,
            "--robot",
            "1",
            "--mode",
            "localization",
        ])
        .arg("--trajectory-out")
        .arg(&path)
        .output()
        .expect("run kalmap eval");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&path).expect("the trajectory");
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            let (s, ns) = cols[0].split_once('.').expect("t as s.ns");
            let stamp =
                s.parse::<u64>().expect("s") * 1_000_000_000 + ns.parse::<u64>().expect("ns");
            (
                stamp,
                (cols[1].parse().expect("x"), cols[2].parse().expect("y")),
            )
        })
        .collect()
}

fn estimator(domain: &TestDomain, spec: &str, mode: &str) -> Proc {
    Proc::spawn(
        domain,
        &format!("estimator-{mode}"),
        "kalmap-estimator",
        &["--dataset", spec, "--robot", "1", "--mode", mode],
    )
}

#[test]
fn a_late_estimator_without_ground_truth_starts_a_new_slam_map_or_places_itself_in_the_map() {
    let _serial = super::support::exclusive();
    let spec = dataset9();
    let domain = TestDomain::new("join");
    let mut sensor = Proc::spawn(
        &domain,
        "sensor",
        "kalmap-sensor",
        &["--dataset", &spec, "--robot", "1"],
    );
    let mut robot = Proc::spawn(
        &domain,
        "robot",
        "kalmap-robot",
        &["--dataset", &spec, "--robot", "1", "--rate", "4"],
    );
    let mut estimates: Tap<Estimate> = Tap::new(&domain, "probe", services::estimate_service);
    // The group runs for a while before any estimator exists (the robot first reads the
    // dataset, which takes a few seconds in a debug build).
    let mut odometry: Tap<Odometry> = Tap::new(&domain, "odometry", services::odometry_service);
    let mut controls = 0;
    wait_until("the robot to drive", Duration::from_secs(60), || {
        odometry.drain(|_| controls += 1);
        controls >= 200
    });

    let mut slam = estimator(&domain, &spec, "slam");
    let joined = Instant::now();
    // (flags, x, y) of the first estimate.
    let mut first: Option<(u32, f64, f64)> = None;
    wait_until(
        "the late slam estimator's first estimate",
        Duration::from_secs(20),
        || {
            estimates.drain(|e| {
                first.get_or_insert((e.flags, e.x_m, e.y_m));
            });
            first.is_some()
        },
    );
    let (flags, x, y) = first.expect("an estimate");
    eprintln!(
        "slam joined late: first estimate {:.1} s after it started, at ({x:.3}, {y:.3})",
        joined.elapsed().as_secs_f64(),
    );
    assert!(flags & estimate_flags::JOINED_LATE != 0, "flags {flags:#x}");
    assert!(flags & estimate_flags::INITIALIZED != 0, "flags {flags:#x}");
    // The new frame's origin is where the robot was when the estimator joined.
    assert!(x.hypot(y) < 1.0, "a new map at the origin: ({x}, {y})");
    assert!(
        slam.stop(Duration::from_secs(20)).success(),
        "slam: {}",
        slam.log()
    );

    // Without ground truth, the offline run (which meets the localization targets from its
    // global initialisation) is the check.
    let offline = offline_localization(&spec, &domain);
    let mut localization = estimator(&domain, &spec, "localization");
    let joined = Instant::now();
    // (stamp_ns, flags, x_m, y_m) of each localization estimate.
    let mut located: Vec<(u64, u32, f64, f64)> = Vec::new();
    // Once it has had 10 s (sim time) to settle, 100 of its estimates at the offline run's
    // stamps (the window it places the robot from is up to 60 s; counting estimates, not
    // time, keeps a loaded machine, where the test's tap can miss a few, from thinning the
    // comparison).
    let settled_gaps = |located: &[(u64, u32, f64, f64)]| -> Vec<f64> {
        let Some(&(first_stamp, ..)) = located.first() else {
            return Vec::new();
        };
        located
            .iter()
            .filter(|e| e.0 >= first_stamp + 10_000_000_000)
            .filter_map(|&(stamp, _, x, y)| offline.get(&stamp).map(|o| (x - o.0).hypot(y - o.1)))
            .collect()
    };
    wait_until(
        "the late localization estimator to place the robot and track it",
        Duration::from_secs(90),
        || {
            estimates.drain(|e| {
                if e.mode == kalmap_protocol::EstimatorMode::Localization as u32 {
                    located.push((e.stamp_ns, e.flags, e.x_m, e.y_m));
                }
            });
            settled_gaps(&located).len() >= 100
        },
    );
    let (_, first_flags, first_x, first_y) = located[0];
    assert!(
        first_flags & estimate_flags::JOINED_LATE != 0,
        "flags {first_flags:#x}"
    );
    let gaps = settled_gaps(&located);
    let worst = gaps.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "localization joined late: first estimate {:.1} s after it started, at ({:.3}, {:.3}); \
         against the offline run over {} stamps: worst {worst:.3} m",
        joined.elapsed().as_secs_f64(),
        first_x,
        first_y,
        gaps.len()
    );
    assert!(worst < 0.3, "worst {worst} m from the offline localization");
    localization.signal(libc::SIGINT);
    let exit = localization.wait(Duration::from_secs(20));
    let log = localization.log();
    assert!(exit.success(), "localization: {log}");
    assert!(
        log.contains("placed the robot in its map"),
        "says how it started: {log}"
    );
    for p in [&mut robot, &mut sensor] {
        p.kill9();
    }
}
