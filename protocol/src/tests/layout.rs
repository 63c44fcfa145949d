//! A peer built against another message layout is refused at start with a message naming the
//! service and both layouts (iceoryx2 alone says only `IncompatibleTypes`).

use iceoryx2::prelude::*;

use crate::services::{self, names, qos};
use crate::*;
use kalmap_test_support::TestDomain;

/// `Odometry` as an older build might have had it: same type name, no `steer_rad`.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("kalmap::Odometry")]
struct OldOdometry {
    stamp_ns: u64,
    seq: u64,
    v_mps: f64,
    omega_radps: f64,
}

/// `ModeReply` of a build with a longer reason field.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("kalmap::ModeReply")]
struct OldModeReply {
    request_seq: u64,
    reason: [u64; 32],
}

#[test]
fn a_stale_publish_subscribe_peer_is_named_with_both_layouts() {
    let dom = TestDomain::new("lay");
    {
        let stale = create_node(dom.name(), "stale-robot").expect("node");
        let q = &qos::INPUT_QOS;
        let _old = stale
            .service_builder(&names::ODOMETRY.try_into().expect("name"))
            .publish_subscribe::<OldOdometry>()
            .history_size(q.history)
            .subscriber_max_buffer_size(q.buffer)
            .subscriber_max_borrowed_samples(q.borrowed)
            .max_subscribers(q.max_subscribers)
            .max_publishers(q.max_publishers)
            .max_nodes(q.max_nodes)
            .enable_safe_overflow(true)
            .create()
            .expect("the stale peer creates the service");
        let node = create_node(dom.name(), "estimator").expect("node");
        let err =
            services::odometry_service(&node).expect_err("opening with another layout must fail");
        let text = err.to_string();
        eprintln!("{text}");
        assert!(
            matches!(err, ProtocolError::IncompatibleLayout { .. }),
            "{text}"
        );
        assert!(text.contains("\"kalmap/odometry\""), "{text}");
        assert!(
            text.contains("carries payload kalmap::Odometry (32 B, align 8)"),
            "{text}"
        );
        assert!(
            text.contains("expects payload kalmap::Odometry (56 B, align 8)"),
            "{text}"
        );
    }
}

#[test]
fn a_stale_request_response_peer_is_named_with_both_layouts() {
    let dom = TestDomain::new("layrr");
    {
        let stale = create_node(dom.name(), "stale-estimator").expect("node");
        let _old = stale
            .service_builder(&names::MODE.try_into().expect("name"))
            .request_response::<ModeRequest, OldModeReply>()
            .max_servers(qos::MODE_MAX_SERVERS)
            .max_clients(qos::MODE_MAX_CLIENTS)
            .max_active_requests_per_client(qos::MODE_MAX_ACTIVE_REQUESTS_PER_CLIENT)
            .max_response_buffer_size(qos::MODE_RESPONSE_BUFFER)
            .create()
            .expect("the stale peer creates the service");
        let node = create_node(dom.name(), "cli").expect("node");
        let err = services::mode_service(&node).expect_err("opening with another layout must fail");
        let text = err.to_string();
        assert!(text.contains("\"kalmap/mode\""), "{text}");
        assert!(
            text.contains(&format!(
                "response payload kalmap::ModeReply ({} B, align 8)",
                size_of::<OldModeReply>()
            )),
            "{text}"
        );
        assert!(
            text.contains(&format!(
                "expects request payload kalmap::ModeRequest ({} B, align 8), user header () (0 B, align 1); response payload kalmap::ModeReply ({} B, align 8)",
                size_of::<ModeRequest>(),
                size_of::<ModeReply>()
            )),
            "{text}"
        );
    }
}
