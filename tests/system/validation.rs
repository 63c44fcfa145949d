//! Bad input across process boundaries: a test process plays robot and sensor and sends
//! malformed odometry and observations to a real estimator; `kalmap status` counts each
//! refusal under its reason, the good part of every scan is still used, health stays `ok`, and
//! a mode request naming a malformed map is refused with the reason.

use super::support::{Proc, TestDomain, status_json, wait_until};
use iceoryx2::prelude::PortFactory;
use kalmap_protocol::services;
use kalmap_protocol::{Odometry, Scan, Sighting, Vector, loan_default};
use kalmap_sim::Scenario;
use std::time::Duration;

#[test]
fn malformed_inputs_are_counted_per_reason_in_status() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("valid");
    let mut estimator = Proc::spawn(
        &domain,
        "estimator",
        "kalmap-estimator",
        &["--dataset", "sim:loop", "--seed", "1"],
    );
    let node = kalmap_protocol::create_node(&domain.name, "fake-robot").expect("node");
    let odometry = services::odometry_service(&node).expect("odometry");
    let scans = services::scan_service(&node).expect("scans");
    wait_until("the estimator subscribes", Duration::from_secs(20), || {
        odometry.dynamic_config().number_of_subscribers() >= 1
            && scans.dynamic_config().number_of_subscribers() >= 1
    });
    let odo_pub = odometry.publisher_builder().create().expect("publisher");
    let scan_pub = scans.publisher_builder().create().expect("publisher");
    let odo_events = services::odometry_events(&node)
        .expect("events")
        .notifier_builder()
        .create()
        .expect("notifier");
    let scan_events = services::scan_events(&node)
        .expect("events")
        .notifier_builder()
        .create()
        .expect("notifier");

    // The robot stands at the scenario's start and sees its nearest landmark.
    let scenario = Scenario::builtin("loop").expect("built-in");
    let [x, y, theta] = scenario.initial_pose;
    let world = scenario.world().expect("world");
    let (id, dx, dy) = world
        .landmarks
        .iter()
        .map(|(id, p)| (*id, p[0] - x, p[1] - y))
        .min_by(|a, b| a.1.hypot(a.2).total_cmp(&b.1.hypot(b.2)))
        .expect("landmarks");
    let good = Sighting {
        landmark_id: id,
        truth_id: kalmap_protocol::UNKNOWN_LANDMARK,
        range_m: dx.hypot(dy),
        bearing_rad: kalmap_ekf::angle::wrap_angle(dy.atan2(dx) - theta),
    };
    const TICKS: u64 = 100;
    let send = |k: u64| {
        let stamp_ns = scenario.epoch_ns + k * 100_000_000;
        let mut o = Odometry {
            stamp_ns,
            seq: k,
            ..Odometry::default()
        };
        if k % 10 == 5 {
            o.omega_radps = f64::NAN; // 10 refused: non_finite
        }
        odo_pub.send_copy(o).expect("send");
        let _ = odo_events.notify();
        let mut sample = loan_default(&scan_pub).expect("loan");
        let scan: &mut Scan = sample.payload_mut();
        scan.stamp_ns = stamp_ns;
        scan.seq = k;
        let _ = scan.observations.push(good);
        let _ = scan.observations.push(Sighting {
            range_m: -2.0, // 100 dropped: range_negative
            ..good
        });
        let _ = scan.observations.push(Sighting {
            bearing_rad: 4.0, // 100 dropped: bearing_out_of_range
            ..good
        });
        sample.send().expect("send");
        let _ = scan_events.notify();
        std::thread::sleep(Duration::from_millis(5));
    };
    for k in 0..TICKS {
        send(k);
    }
    let mut status = serde_json::Value::Null;
    wait_until("all scans processed", Duration::from_secs(20), || {
        status = status_json(&domain, "0.2", Duration::from_secs(10));
        status["estimator"]["rejected"]["range_negative"] == TICKS
    });
    let e = &status["estimator"];
    assert_eq!(e["rejected"]["non_finite"], 10, "{status}");
    assert_eq!(e["rejected"]["bearing_out_of_range"], TICKS, "{status}");
    assert_eq!(e["rejected"]["duplicate_seq"], 0, "{status}");
    // The good observation of every scan was used; the last scan is held back by the
    // reorder buffer until the odometry stream stalls (then it is used too).
    let used = e["observations_used"].as_u64().expect("number");
    assert!(used >= TICKS - 2, "{status}");
    assert_eq!(e["health"]["state"], "ok", "{status}");
    assert!(
        e["health"]["window_observations"].as_u64() > Some(10),
        "{status}"
    );

    let bad_map = domain.path("bad_map.txt");
    std::fs::write(&bad_map, "1 0 0 0.01 0 0.01\n2 0 zero 0.01 0 0.01\n").expect("write");
    let bad_map = std::fs::canonicalize(&bad_map).expect("path");
    let bad_map = bad_map.to_str().expect("utf-8");
    let mut mode = Proc::spawn(
        &domain,
        "mode",
        "kalmap",
        &["mode", "localization", "--map", bad_map, "--json"],
    );
    assert!(!mode.wait(Duration::from_secs(10)).success(), "refused");
    let log = mode.log();
    assert!(
        log.contains(&format!(
            "malformed_file: {bad_map}:2: \\\"zero\\\" is not a number"
        )),
        "{log}"
    );
    // The counters travel in the estimates: one more scan publishes one.
    send(TICKS);
    wait_until("the refusal is counted", Duration::from_secs(10), || {
        status_json(&domain, "0.2", Duration::from_secs(10))["estimator"]["rejected"]["malformed_file"]
            == 1
    });
    drop(odo_pub);
    drop(scan_pub);
    assert!(
        estimator.stop(Duration::from_secs(10)).success(),
        "{}",
        estimator.log()
    );
}
