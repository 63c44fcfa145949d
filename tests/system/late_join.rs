//! An estimator that joins a running group without a checkpoint, on a dataset that publishes
//! no ground truth (MRCLAM Dataset1): in slam mode it starts a new map at the origin of a new
//! frame within a few seconds and says it joined late; in localization mode it cannot place the
//! robot in the map, publishes nothing and says why (it used to wait silently forever).

use super::support::{Domain, Proc, Tap, wait_until};
use kalmap_protocol::{Estimate, Odometry, estimate_flags, services};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn dataset1() -> String {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/mrclam/Dataset1");
    format!("mrclam:{}", dir.display())
}

fn estimator(domain: &Domain, spec: &str, mode: &str) -> Proc {
    Proc::spawn(
        domain,
        &format!("estimator-{mode}"),
        "kalmap-estimator",
        &["--dataset", spec, "--robot", "1", "--mode", mode],
    )
}

#[test]
fn a_late_estimator_without_ground_truth_starts_a_new_slam_map_or_says_why_it_cannot() {
    let _serial = super::support::exclusive();
    let spec = dataset1();
    let domain = Domain::new("join");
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

    let mut localization = estimator(&domain, &spec, "localization");
    std::thread::sleep(Duration::from_secs(5));
    let mut published = 0;
    estimates
        .drain(|e| published += usize::from(e.mode == kalmap_protocol::Mode::Localization as u32));
    assert_eq!(
        published, 0,
        "localization cannot place the robot without ground truth"
    );
    assert!(localization.alive(), "it waits: {}", localization.log());
    localization.signal(libc::SIGINT);
    let exit = localization.wait(Duration::from_secs(20));
    let log = localization.log();
    assert!(exit.success(), "localization: {log}");
    assert!(
        log.contains("cannot place the robot in its map"),
        "says why it publishes nothing: {log}"
    );
    for p in [&mut robot, &mut sensor] {
        p.kill9();
    }
}
