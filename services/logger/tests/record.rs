//! End-to-end: publish on every topic of an isolated domain, record with the real
//! `kalmap-logger` binary, stop it with a signal, read the file back.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::PortFactory;
use kalmap_protocol::services::{self, Events};
use kalmap_protocol::*;
use kalmap_recording::read_recording;
use kalmap_test_support::{Proc, TestDomain, bin};

/// The real logger in `domain`, recording into `out`; killed and reaped if a test fails
/// midway.
fn start_logger(domain: &str, out: &Path) -> Proc {
    Proc::start(
        "logger",
        Command::new(bin("kalmap-logger"))
            .args(["--domain", domain, "--poll-ms", "20", "--flush-ms", "100"])
            .arg("--out")
            .arg(out)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null()),
    )
}

/// Waits until the logger's subscriber of a service is there (messages sent before it
/// connects only arrive through the history, which some services keep short).
fn wait_for_subscriber(what: &str, subscribers: impl Fn() -> usize) {
    let t0 = Instant::now();
    while subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "logger never subscribed to {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn notifier(ev: Events) -> iceoryx2::port::notifier::Notifier<Ipc> {
    ev.notifier_builder().create().expect("notifier")
}

#[test]
fn records_all_topics_and_finishes_on_sigint() {
    let dom = TestDomain::new("lg");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("sub/run.mcap");
    {
        let node = create_node(dom.name(), "test-pub").expect("node");
        let odo = services::odometry_service(&node).expect("odometry");
        let gt = services::ground_truth_service(&node).expect("gt");
        let scan = services::scan_service(&node).expect("scan");
        let state = services::state_service(&node).expect("state");
        let odo_pub = odo.publisher_builder().create().expect("pub");
        let odo_ev = notifier(services::odometry_events(&node).expect("ev"));
        let gt_pub = gt.publisher_builder().create().expect("pub");
        let gt_ev = notifier(services::ground_truth_events(&node).expect("ev"));
        let scan_pub = scan.publisher_builder().create().expect("pub");
        let scan_ev = notifier(services::scan_events(&node).expect("ev"));
        let est = services::estimate_service(&node).expect("est");
        let est_pub = est.publisher_builder().create().expect("pub");
        let state_pub = state
            .publisher_builder()
            .initial_max_slice_len(state_len(2))
            .create()
            .expect("pub");
        let state_ev = notifier(services::state_events(&node).expect("ev"));

        // Published before the logger exists: must arrive through history.
        let mut e = loan_default(&est_pub).expect("loan");
        e.payload_mut().seq = 41;
        e.payload_mut().stamp_ns = 5;
        e.payload_mut().x_m = 0.1 + 0.2;
        let lm = LandmarkEstimate {
            landmark_id: 7,
            x_m: std::f64::consts::E,
            ..Default::default()
        };
        assert!(e.payload_mut().landmarks.push(lm).is_ok());
        e.send().expect("send estimate");

        let mut logger = start_logger(dom.name(), &out);
        wait_for_subscriber("odometry", || odo.dynamic_config().number_of_subscribers());
        wait_for_subscriber("ground truth", || {
            gt.dynamic_config().number_of_subscribers()
        });
        wait_for_subscriber("scans", || scan.dynamic_config().number_of_subscribers());
        wait_for_subscriber("estimates", || est.dynamic_config().number_of_subscribers());
        wait_for_subscriber("state", || state.dynamic_config().number_of_subscribers());
        // What an idle estimator must do each cycle so late joiners get the history.
        est_pub.update_connections().expect("update connections");

        for seq in (0..20u64).filter(|s| *s != 7) {
            let o = Odometry {
                stamp_ns: 1_000 + seq,
                seq,
                v_mps: 1.0 / 3.0,
                omega_radps: seq as f64 * 0.1,
                ..Odometry::default()
            };
            odo_pub.send_copy(o).expect("send");
            odo_ev.notify().expect("notify");
        }
        for seq in 0..3u64 {
            gt_pub
                .send_copy(GroundTruth {
                    stamp_ns: 2_000 + seq,
                    seq,
                    x_m: -1.5,
                    ..GroundTruth::default()
                })
                .expect("send");
            gt_ev.notify().expect("notify");
            let mut s = loan_default(&scan_pub).expect("loan");
            s.payload_mut().seq = seq;
            s.payload_mut().stamp_ns = 3_000 + seq;
            let rb = Sighting {
                landmark_id: UNKNOWN_LANDMARK,
                range_m: 2.5,
                bearing_rad: -0.5,
                ..Default::default()
            };
            assert!(s.payload_mut().observations.push(rb).is_ok());
            s.send().expect("send scan");
            scan_ev.notify().expect("notify");
        }
        let n = 2;
        let mut st = state_pub.loan_slice_uninit(state_len(n)).expect("loan");
        *st.user_header_mut() = StateHeader {
            stamp_ns: 4_000,
            seq: 0,
            n_landmarks: n as u32,
            ..StateHeader::default()
        };
        st.write_from_fn(|i| i as f64).send().expect("send state");
        state_ev.notify().expect("notify");

        std::thread::sleep(Duration::from_millis(300));
        logger.signal(libc::SIGINT);
        let status = logger.wait(Duration::from_secs(10));
        assert!(status.success(), "logger exit: {status:?}");
    }

    let rec = read_recording(&out).expect("read");
    assert!(rec.complete, "file must have a summary");
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    let on = |t: &str| {
        rec.messages
            .iter()
            .filter(|m| m.topic == t)
            .collect::<Vec<_>>()
    };

    let odo = on("/kalmap/odometry");
    assert_eq!(odo.len(), 19);
    let o: Odometry = odo[3].decode().expect("decode odometry");
    assert_eq!(o.seq, 3);
    assert_eq!(
        o.v_mps.to_bits(),
        (1.0f64 / 3.0).to_bits(),
        "bit-exact floats"
    );
    assert_eq!(odo[3].log_time, 1_003);
    assert_eq!(odo[3].publish_time, 1_003);

    let est = on("/kalmap/estimate");
    assert_eq!(est.len(), 1, "late joiner gets the history sample");
    assert_eq!(est[0].value["seq"], 41);
    assert_eq!(
        est[0].value["x_m"].as_f64().map(f64::to_bits),
        Some((0.1f64 + 0.2).to_bits())
    );
    let restored = est[0].clone().into_value();
    assert_eq!(restored["landmarks"][0]["landmark_id"], 7);

    assert_eq!(on("/kalmap/ground_truth").len(), 3);
    let scans = on("/kalmap/scan");
    assert_eq!(scans.len(), 3);
    let s: Scan = scans[2].decode().expect("decode scan");
    assert_eq!(s.observations[0].landmark_id, UNKNOWN_LANDMARK);

    let state = on("/kalmap/state");
    assert_eq!(state.len(), 1);
    assert_eq!(state[0].value["landmark_ids"], serde_json::json!([0, 1]));
    assert_eq!(state[0].value["mean"].as_array().map(Vec::len), Some(7));
    assert_eq!(
        state[0].value["covariance"].as_array().map(Vec::len),
        Some(49)
    );

    let gaps = rec.metadata.get("kalmap.seq_gaps").expect("gap metadata");
    assert_eq!(gaps["/kalmap/odometry.missing"], "1");
    assert_eq!(gaps["/kalmap/odometry.messages"], "19");
    assert_eq!(gaps["/kalmap/scan.missing"], "0");
    assert_eq!(rec.metadata["kalmap.run"]["domain"], dom.name());
}

#[test]
fn sigterm_finishes_and_kill9_keeps_flushed_data() {
    let dom = TestDomain::new("lk");
    let dir = tempfile::tempdir().expect("tempdir");
    for (sig, name) in [(libc::SIGTERM, "term.mcap"), (libc::SIGKILL, "kill.mcap")] {
        let out = dir.path().join(name);
        {
            let node = create_node(dom.name(), "test-pub").expect("node");
            let odo = services::odometry_service(&node).expect("odometry");
            let odo_pub = odo.publisher_builder().create().expect("pub");
            let odo_ev = notifier(services::odometry_events(&node).expect("ev"));
            let mut logger = start_logger(dom.name(), &out);
            wait_for_subscriber("odometry", || odo.dynamic_config().number_of_subscribers());
            for seq in 0..10u64 {
                odo_pub
                    .send_copy(Odometry {
                        stamp_ns: seq,
                        seq,
                        ..Odometry::default()
                    })
                    .expect("send");
                odo_ev.notify().expect("notify");
            }
            // Longer than --flush-ms plus a poll interval: the chunk must be on disk.
            std::thread::sleep(Duration::from_millis(600));
            logger.signal(sig);
            let status = logger.wait(Duration::from_secs(10));
            if sig == libc::SIGTERM {
                assert!(status.success(), "{status:?}");
            }
        }
        let rec = read_recording(&out).expect("read");
        let odo = rec
            .messages
            .iter()
            .filter(|m| m.topic == "/kalmap/odometry")
            .count();
        assert_eq!(odo, 10, "{name}");
        assert_eq!(rec.complete, sig == libc::SIGTERM, "{name}");
        if sig == libc::SIGKILL {
            assert!(
                kalmap_recording::read_messages(&out).is_err(),
                "strict reader rejects"
            );
        }
    }
}
