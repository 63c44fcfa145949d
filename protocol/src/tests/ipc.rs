//! Round trips through iceoryx2 shared memory between two nodes of an isolated domain.

use std::time::Duration;

use iceoryx2::prelude::{AllocationStrategy, PortFactory};

use crate::services::{self, qos};
use crate::*;
use kalmap_test_support::TestDomain;

#[test]
fn pubsub_roundtrip_between_two_nodes() {
    let dom = TestDomain::new("ps");
    {
        let a = create_node(dom.name(), "test-pub").expect("node a");
        let b = create_node(dom.name(), "test-sub").expect("node b");

        // Subscriber side opens first: QoS must not depend on who creates the service.
        let odo_b = services::odometry_service(&b).expect("open odometry b");
        let sub = odo_b.subscriber_builder().create().expect("subscriber");
        let listener = services::odometry_events(&b)
            .expect("events b")
            .listener_builder()
            .create()
            .expect("listener");

        let odo_a = services::odometry_service(&a).expect("open odometry a");
        let publisher = odo_a.publisher_builder().create().expect("publisher");
        let notifier = services::odometry_events(&a)
            .expect("events a")
            .notifier_builder()
            .create()
            .expect("notifier");

        let sent = Odometry {
            stamp_ns: 42,
            seq: 0,
            v_mps: 1.5,
            omega_radps: -0.25,
            ..Odometry::default()
        };
        publisher.send_copy(sent).expect("send");
        notifier.notify().expect("notify");

        let mut woke = 0;
        listener
            .timed_wait(|_| woke += 1, Duration::from_secs(2))
            .expect("wait");
        assert!(woke > 0, "no event");
        let got = sub.receive().expect("receive").expect("a sample");
        assert_eq!(*got, sent);

        // QoS is the one from protocol, visible to both sides.
        let cfg = odo_b.static_config();
        assert_eq!(cfg.history_size(), qos::INPUT_QOS.history);
        assert_eq!(cfg.subscriber_max_buffer_size(), qos::INPUT_QOS.buffer);
    }
}

#[test]
fn estimate_is_loaned_in_place_and_state_slices_grow() {
    let dom = TestDomain::new("es");
    {
        let a = create_node(dom.name(), "test-est").expect("node a");
        let b = create_node(dom.name(), "test-log").expect("node b");

        let est_pub = services::estimate_service(&a)
            .expect("estimate a")
            .publisher_builder()
            .create()
            .expect("publisher");
        let est_sub = services::estimate_service(&b)
            .expect("estimate b")
            .subscriber_builder()
            .create()
            .expect("subscriber");

        let mut sample = loan_default(&est_pub).expect("loan");
        let e = sample.payload_mut();
        assert!(
            e.landmarks.is_empty(),
            "placement default must zero the length"
        );
        e.seq = 3;
        e.mode = EstimatorMode::Slam.as_u32();
        for id in 0..MAX_LANDMARKS as u32 {
            let lm = LandmarkEstimate {
                landmark_id: id,
                x_m: f64::from(id),
                ..LandmarkEstimate::default()
            };
            assert!(e.landmarks.push(lm).is_ok());
        }
        assert!(
            e.landmarks.push(LandmarkEstimate::default()).is_err(),
            "capacity"
        );
        sample.send().expect("send");
        let got = est_sub.receive().expect("receive").expect("a sample");
        assert_eq!(got.seq, 3);
        assert_eq!(got.landmarks.len(), MAX_LANDMARKS);
        assert_eq!(got.landmarks[2047].x_m, 2047.0);

        let state_pub = services::state_service(&a)
            .expect("state a")
            .publisher_builder()
            .initial_max_slice_len(state_len(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .expect("state publisher");
        let state_sub = services::state_service(&b)
            .expect("state b")
            .subscriber_builder()
            .create()
            .expect("state subscriber");
        for n in [0usize, 1, 10, 40] {
            let len = state_len(n);
            let mut s = state_pub.loan_slice_uninit(len).expect("loan slice");
            *s.user_header_mut() = StateHeader {
                seq: n as u64,
                n_landmarks: n as u32,
                ..StateHeader::default()
            };
            s.write_from_fn(|i| i as f64).send().expect("send state");
            let got = state_sub.receive().expect("receive").expect("a state");
            assert_eq!(got.user_header().n_landmarks as usize, n);
            assert_eq!(got.payload().len(), len);
            assert_eq!(state_n_landmarks(got.payload().len()), Some(n));
            assert_eq!(got.payload()[len - 1], (len - 1) as f64);
        }
    }
}

#[test]
fn mode_request_response() {
    let dom = TestDomain::new("md");
    {
        let a = create_node(dom.name(), "test-server").expect("node a");
        let b = create_node(dom.name(), "test-client").expect("node b");
        let server = services::mode_service(&a)
            .expect("mode a")
            .server_builder()
            .create()
            .expect("server");
        let client = services::mode_service(&b)
            .expect("mode b")
            .client_builder()
            .create()
            .expect("client");
        let pending = client
            .send_copy(ModeRequest::new(
                1,
                EstimatorMode::Localization,
                Association::Keep,
            ))
            .expect("request");
        assert_eq!(pending.number_of_server_connections(), 1);

        let active = server.receive().expect("receive").expect("a request");
        assert_eq!(
            active.payload().mode().ok(),
            Some(EstimatorMode::Localization)
        );
        let mut reply = ModeReply {
            request_seq: active.payload().seq,
            previous_mode: EstimatorMode::Slam.as_u32(),
            new_mode: EstimatorMode::Localization.as_u32(),
            accepted: 1,
            ..ModeReply::default()
        };
        reply.set_reason("ok");
        active.send_copy(reply).expect("respond");
        drop(active);

        let got = pending.receive().expect("receive").expect("a reply");
        assert_eq!(got.request_seq, 1);
        assert!(got.is_accepted());
        assert_eq!(static_str(&got.reason), "ok");
    }
}

#[test]
fn domains_are_isolated() {
    let d1 = TestDomain::new("i");
    let d2 = TestDomain::new("i");
    {
        let a = create_node(d1.name(), "a").expect("node a");
        let b = create_node(d2.name(), "b").expect("node b");
        let publisher = services::ground_truth_service(&a)
            .expect("gt a")
            .publisher_builder()
            .create()
            .expect("publisher");
        let sub = services::ground_truth_service(&b)
            .expect("gt b")
            .subscriber_builder()
            .create()
            .expect("subscriber");
        publisher.send_copy(GroundTruth::default()).expect("send");
        assert!(sub.receive().expect("receive").is_none());
    }
    let root = domain_root_path(d1.name()).expect("root");
    assert!(root.exists());
    drop(d1);
    assert!(!root.exists(), "TestDomain must remove its root");
}
