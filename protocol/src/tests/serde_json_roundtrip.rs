//! Every message survives JSON bit-exactly (serde_json `float_roundtrip`), which the
//! logger and replay rely on.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::*;

fn roundtrip<T: Serialize + DeserializeOwned + PartialEq + core::fmt::Debug>(v: &T) -> T {
    let text = serde_json::to_string(v).expect("serialize");
    assert!(
        !text.contains("_pad"),
        "padding must not be serialized: {text}"
    );
    let back: T = serde_json::from_str(&text).expect("deserialize");
    assert_eq!(&back, v, "{text}");
    back
}

/// Awkward values: many digits, subnormal, negative zero, extremes.
const F: [f64; 6] = [
    0.1 + 0.2,
    std::f64::consts::PI,
    -1.0e-310,
    f64::MAX,
    -0.0,
    123_456.789_012_345_68,
];

#[test]
fn odometry() {
    let o = Odometry {
        stamp_ns: u64::MAX,
        seq: 7,
        v_mps: F[0],
        omega_radps: F[1],
        steer_rad: F[2],
        model: ControlKind::Ackermann.as_u32(),
        _pad: 0,
        end_stamp_ns: u64::MAX - 1,
    };
    let back = roundtrip(&o);
    assert_eq!(back.omega_radps.to_bits(), F[1].to_bits());
    assert_eq!(back.steer_rad.to_bits(), F[2].to_bits());
    assert_eq!(back.end_stamp_ns, u64::MAX - 1);
}

#[test]
fn ground_truth() {
    roundtrip(&GroundTruth {
        stamp_ns: 1,
        seq: 2,
        x_m: F[3],
        y_m: F[4],
        theta_rad: F[5],
    });
}

#[test]
fn scan() {
    let mut s = Scan {
        stamp_ns: 5,
        seq: 9,
        ..Scan::default()
    };
    for (i, f) in F.iter().enumerate() {
        assert!(
            s.observations
                .push(Sighting {
                    landmark_id: if i == 0 { UNKNOWN_LANDMARK } else { i as u32 },
                    truth_id: match i {
                        0 => 7,
                        1 => FALSE_DETECTION,
                        2 => UNKNOWN_LANDMARK,
                        _ => i as u32,
                    },
                    range_m: *f,
                    bearing_rad: -f,
                })
                .is_ok()
        );
    }
    let back = roundtrip(&s);
    assert_eq!(back.observations.len(), F.len());
    assert!(!back.observations[0].has_id());
    assert_eq!(back.observations[0].truth(), Some(Some(7)));
    assert_eq!(back.observations[1].truth(), Some(None));
    assert_eq!(back.observations[2].truth(), None);
    let json = serde_json::to_value(&s).expect("value");
    assert!(json["observations"].is_array());
}

#[test]
fn a_scan_recorded_before_truth_ids_reads_its_truth_as_unknown() {
    let text = r#"{"stamp_ns": 1, "seq": 0, "observations": [{"landmark_id": 3, "range_m": 1.0, "bearing_rad": 0.5}]}"#;
    let s: Scan = serde_json::from_str(text).expect("old scan");
    assert_eq!(s.observations[0].landmark_id, 3);
    assert_eq!(s.observations[0].truth(), None);
}

#[test]
fn scan_capacity_is_enforced_on_deserialize() {
    let obs: Vec<_> = (0..MAX_OBSERVATIONS + 1)
        .map(|i| serde_json::json!({"landmark_id": i, "range_m": 1.0, "bearing_rad": 0.0}))
        .collect();
    let text = serde_json::json!({"stamp_ns": 0, "seq": 0, "observations": obs}).to_string();
    assert!(serde_json::from_str::<Scan>(&text).is_err());
}

#[test]
fn estimate() {
    // Built on the heap here; publishers use loan_default instead.
    let mut e = Box::new(Estimate {
        stamp_ns: 10,
        seq: 11,
        mode: EstimatorMode::PriorSlam.as_u32(),
        flags: estimate_flags::INITIALIZED | estimate_flags::SCAN_STALE,
        association: Association::Jcbb.as_u32(),
        _pad: 0,
        x_m: F[0],
        y_m: F[1],
        theta_rad: F[2],
        pose_cov: [F[0], F[1], F[2], F[3], F[4], F[5], 1.0, 2.0, 3.0],
        input_seq: 12,
        observations_used: 13,
        observations_rejected: 14,
        inputs_dropped: 15,
        steps: 16,
        estimator_instance: 0xdead_beef_cafe_f00d,
        landmarks_total: 2,
        rejected: RejectionCounts {
            non_finite: 3,
            too_many_observations: u64::MAX,
            ..RejectionCounts::default()
        },
        health: HealthReport {
            state: Health::Degraded.as_u32(),
            window_observations: 40,
            nis_sum: F[5],
            dof: 80,
            pose_inflations: 7,
            recoveries: 2,
            reserved: 0,
            degraded_above: F[1],
            lost_above: F[3],
            since_accepted_s: F[0],
            lost_after_s: 5.0,
        },
        association_stats: AssociationStats {
            scored_observations: 30,
            precision: F[0],
            recall: F[1],
            spurious_landmarks: 1,
            duplicate_landmarks: 2,
            true_matches: 20,
            false_matches: 3,
            missed_matches: 4,
            landmarks_created: 5,
            ambiguous: 6,
            confirmations: 7,
            false_confirmations: u64::MAX,
        },
        landmarks: StaticVec::new(),
    });
    for id in 0..2 {
        assert!(
            e.landmarks
                .push(LandmarkEstimate {
                    landmark_id: id,
                    _pad: 0,
                    x_m: F[id as usize],
                    y_m: F[5],
                    cov_m2: [F[0], 0.0, 0.0, F[1]],
                })
                .is_ok()
        );
    }
    let back = roundtrip(&*e);
    assert_eq!(back.mode().ok(), Some(EstimatorMode::PriorSlam));
    assert!(back.has_flag(estimate_flags::SCAN_STALE));
    assert!(!back.has_flag(estimate_flags::ODOMETRY_STALE));
}

#[test]
fn state_header() {
    roundtrip(&StateHeader {
        stamp_ns: 1,
        seq: 2,
        mode: 1,
        n_landmarks: 3,
        input_seq: 4,
        estimator_instance: 5,
        association: 2,
        _pad: 0,
    });
}

#[test]
fn mode_request_and_reply() {
    let req = ModeRequest::new(3, EstimatorMode::Localization, Association::Known)
        .with_map_path("/maps/map-1.json")
        .and_then(|r| r.with_prior_path(""))
        .expect("fits");
    let back = roundtrip(&req);
    assert_eq!(static_str(&back.map_path), "/maps/map-1.json");
    assert!(
        ModeRequest::default()
            .with_prior_path(&"x".repeat(256))
            .is_err()
    );
    assert!(ModeRequest::default().with_map_path("/maps/ü").is_err());

    let mut rep = ModeReply {
        request_seq: 3,
        previous_mode: 1,
        new_mode: 0,
        association: 1,
        accepted: 1,
        first_estimate_seq: 99,
        ..ModeReply::default()
    };
    rep.set_reason(&"é".repeat(300)); // non-ASCII replaced, truncated to capacity
    assert_eq!(rep.reason.as_bytes_const().len(), REASON_CAPACITY);
    assert!(static_str(&rep.reason).starts_with("???"));
    let back = roundtrip(&rep);
    assert!(back.is_accepted());
}

#[test]
fn a_health_report_recorded_before_recoveries_existed_reads_as_none() {
    let report = HealthReport {
        recoveries: 4,
        ..HealthReport::default()
    };
    let mut json = serde_json::to_value(roundtrip(&report)).expect("serialize");
    let object = json.as_object_mut().expect("an object");
    assert!(!object.contains_key("reserved"), "padding is not recorded");
    object.remove("recoveries");
    let old: HealthReport = serde_json::from_value(json).expect("deserialize");
    assert_eq!(old.recoveries, 0);
}

#[test]
fn a_health_report_recorded_before_pose_inflations_existed_reads_as_none() {
    let report = HealthReport {
        state: Health::Lost.as_u32(),
        pose_inflations: 3,
        ..HealthReport::default()
    };
    let mut json = serde_json::to_value(roundtrip(&report)).expect("serialize");
    json.as_object_mut()
        .expect("an object")
        .remove("pose_inflations");
    let old: HealthReport = serde_json::from_value(json).expect("deserialize");
    assert_eq!(old.pose_inflations, 0);
    assert_eq!(old.state, report.state);
}
