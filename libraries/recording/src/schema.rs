//! JSON Schemas (draft-07) of the recorded messages, embedded in the MCAP schema records.
//!
//! Field names and meanings mirror `kalmap_protocol::messages`; `_pad` fields are not
//! serialized. Keep these in sync with the protocol (the recorder tests validate the
//! required field lists against real serialized messages).

use serde_json::{Value, json};

use crate::topics::{self, Topic};

fn u64_() -> Value {
    json!({"type": "integer", "minimum": 0})
}
fn u32_(desc: &str) -> Value {
    json!({"type": "integer", "minimum": 0, "maximum": u32::MAX, "description": desc})
}
fn f64_(desc: &str) -> Value {
    json!({"type": "number", "description": desc})
}
fn f64_array(len: usize, desc: &str) -> Value {
    json!({"type": "array", "items": {"type": "number"}, "minItems": len, "maxItems": len,
           "description": desc})
}

fn object(title: &str, desc: &str, props: Value) -> Value {
    let required: Vec<String> = props
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": title,
        "description": desc,
        "type": "object",
        "properties": props,
        "required": required,
    })
}

fn stamp_seq(mut props: Value) -> Value {
    if let Some(m) = props.as_object_mut() {
        m.insert(
            "stamp_ns".into(),
            json!({"type": "integer", "minimum": 0, "description": "sim time, ns"}),
        );
        m.insert(
            "seq".into(),
            json!({"type": "integer", "minimum": 0, "description": "per-publisher counter"}),
        );
    }
    props
}

/// Odometry control input.
pub fn odometry() -> Value {
    object(
        "kalmap.Odometry",
        "Control held from stamp_ns until the next message.",
        stamp_seq(json!({
            "v_mps": f64_("forward speed, m/s"),
            "omega_radps": f64_("yaw rate, rad/s (unicycle)"),
            "steer_rad": f64_("steering angle, rad (ackermann)"),
            "model": u32_("0 = unicycle (v, omega), 1 = ackermann (v, steer)"),
            "end_stamp_ns": json!({"type": "integer", "minimum": 0,
                "description": "stamp of a dataset replay's last control, ns; 0: no known end"}),
        })),
    )
}

/// Ground-truth pose.
pub fn ground_truth() -> Value {
    object(
        "kalmap.GroundTruth",
        "True pose of base_link in map.",
        stamp_seq(json!({
            "x_m": f64_("m"), "y_m": f64_("m"), "theta_rad": f64_("rad, (-pi, pi]"),
        })),
    )
}

/// Range-bearing scan.
pub fn scan() -> Value {
    let obs = json!({
        "type": "object",
        "properties": {
            "landmark_id": u32_("reported id, 4294967295 = unknown (hidden or clutter)"),
            "truth_id": u32_("for scoring only: the landmark that caused it (also when \
                              landmark_id is hidden), 4294967294 = false detection, \
                              4294967295 = unknown; absent in older recordings"),
            "range_m": f64_("m"),
            "bearing_rad": f64_("rad, counter-clockwise from +x of base_link"),
        },
        "required": ["landmark_id", "range_m", "bearing_rad"],
    });
    object(
        "kalmap.Scan",
        "Range-bearing observations taken at stamp_ns.",
        stamp_seq(json!({
            "observations": {"type": "array", "items": obs,
                             "maxItems": kalmap_protocol::MAX_OBSERVATIONS},
        })),
    )
}

/// Refusals per reason (`kalmap_protocol::Rejection`).
fn rejected() -> Value {
    let props: serde_json::Map<String, Value> = kalmap_protocol::Rejection::ALL
        .iter()
        .map(|r| (r.as_str().to_owned(), u64_()))
        .collect();
    let required: Vec<&str> = kalmap_protocol::Rejection::ALL
        .iter()
        .map(|r| r.as_str())
        .collect();
    json!({"type": "object", "description": "inputs, observations and mode requests refused, per reason",
           "properties": props, "required": required})
}

/// The windowed NIS health test.
fn health() -> Value {
    json!({
        "type": "object",
        "description": "windowed NIS chi-square test over the last innovations",
        "properties": {
            "state": u32_("0 ok, 1 degraded, 2 lost"),
            "window_observations": u32_("innovations in the window"),
            "nis_sum": f64_("sum of their NIS"),
            "dof": u32_("degrees of freedom of nis_sum"),
            "degraded_above": f64_("nis_sum above this is degraded"),
            "lost_above": f64_("nis_sum above this is lost"),
            "since_accepted_s": f64_("sim time since an observation was last fused, s"),
            "lost_after_s": f64_("lost when nothing is fused for this long, s"),
            "pose_inflations": u32_("times the pose covariance was inflated to re-acquire (absent before it was recorded)"),
            "recoveries": u32_("times the filter re-localized against its map after it was lost (absent before it was recorded)"),
        },
        "required": ["state", "window_observations", "nis_sum", "dof", "degraded_above",
                     "lost_above", "since_accepted_s", "lost_after_s"],
    })
}

/// Association scored against the scans' truth ids.
fn association_stats() -> Value {
    let keys = [
        "scored_observations",
        "spurious_landmarks",
        "duplicate_landmarks",
        "true_matches",
        "false_matches",
        "missed_matches",
        "landmarks_created",
        "ambiguous",
        "confirmations",
        "false_confirmations",
    ];
    let mut props: serde_json::Map<String, Value> =
        keys.iter().map(|k| ((*k).to_owned(), u64_())).collect();
    props.insert(
        "precision".into(),
        f64_("true / (true + false matches), 1 when none"),
    );
    props.insert(
        "recall".into(),
        f64_("true / (true + missed matches), 1 when none"),
    );
    let required: Vec<&str> = keys
        .iter()
        .copied()
        .chain(["precision", "recall"])
        .collect();
    json!({"type": "object",
           "description": "association against the scans' truth ids since the estimator started \
                           (all zero when they carry none); absent in older recordings",
           "properties": props, "required": required})
}

/// Estimator output.
pub fn estimate() -> Value {
    let lm = json!({
        "type": "object",
        "properties": {
            "landmark_id": u32_("landmark id"),
            "x_m": f64_("m"), "y_m": f64_("m"),
            "cov_m2": f64_array(4, "row-major 2x2 covariance over (x, y), m^2"),
        },
        "required": ["landmark_id", "x_m", "y_m", "cov_m2"],
    });
    let mut v = object(
        "kalmap.Estimate",
        "Pose estimate with covariance, counters and landmark map.",
        stamp_seq(json!({
            "mode": u32_("0 localization, 1 slam, 2 prior-slam"),
            "flags": u32_("bit set, see kalmap_protocol::estimate_flags"),
            "association": u32_("1 known, 2 nn, 3 jcbb"),
            "x_m": f64_("m"), "y_m": f64_("m"), "theta_rad": f64_("rad"),
            "pose_cov": f64_array(9, "row-major 3x3 covariance over (x, y, theta)"),
            "input_seq": u64_(),
            "observations_used": u64_(),
            "observations_rejected": u64_(),
            "inputs_dropped": u64_(),
            "steps": u64_(),
            "estimator_instance": u64_(),
            "landmarks_total": u64_(),
            "rejected": rejected(),
            "health": health(),
            "association_stats": association_stats(),
            "landmarks": {"type": "array", "items": lm, "maxItems": kalmap_protocol::MAX_LANDMARKS,
                "description": "the map; left out when it equals, bit for bit, the map of the \
                                estimate before this one in the file, which it then has"},
        })),
    );
    // Recorded only when the map changed (crate::estimate_json).
    if let Some(required) = v.get_mut("required").and_then(Value::as_array_mut) {
        required.retain(|r| r != "landmarks");
    }
    v
}

/// Full filter state (header fields + decoded slice).
pub fn state() -> Value {
    let mut v = object(
        "kalmap.State",
        "Full EKF state: n landmarks, d = 3 + 2n; mean over (x, y, theta, lx1, ly1, ...), \
         covariance row-major d x d. If the slice length does not match n, only `raw` is set.",
        stamp_seq(json!({
            "mode": u32_("0 localization, 1 slam, 2 prior-slam"),
            "n_landmarks": u32_("n"),
            "input_seq": u64_(),
            "estimator_instance": u64_(),
            "association": u32_("1 known, 2 nn, 3 jcbb"),
            "landmark_ids": {"type": "array", "items": {"type": "integer", "minimum": 0}},
            "mean": {"type": "array", "items": {"type": "number"}},
            "covariance": {"type": "array", "items": {"type": "number"}},
        })),
    );
    if let Some(m) = v.as_object_mut() {
        m.insert(
            "required".into(),
            json!(["stamp_ns", "seq", "mode", "n_landmarks"]),
        );
        if let Some(p) = m.get_mut("properties").and_then(Value::as_object_mut) {
            p.insert(
                "raw".into(),
                json!({"type": "array", "items": {"type": "number"}}),
            );
        }
    }
    v
}

/// Schema of a topic.
pub fn for_topic(topic: &Topic) -> Value {
    match topic.channel {
        c if c == topics::ODOMETRY.channel => odometry(),
        c if c == topics::GROUND_TRUTH.channel => ground_truth(),
        c if c == topics::SCAN.channel => scan(),
        c if c == topics::ESTIMATE.channel => estimate(),
        _ => state(),
    }
}

#[cfg(test)]
mod tests {
    use kalmap_protocol::*;
    use serde_json::Value;

    /// Every serialized field is declared and every required field is serialized, so the
    /// hand-written schemas cannot drift from the protocol structs.
    fn check(schema: Value, msg: Value) {
        let props = schema["properties"].as_object().expect("properties");
        let obj = msg.as_object().expect("object");
        for k in obj.keys() {
            assert!(
                props.contains_key(k),
                "{}: undeclared field {k}",
                schema["title"]
            );
        }
        for r in schema["required"].as_array().expect("required") {
            let r = r.as_str().expect("str");
            assert!(obj.contains_key(r), "{}: missing {r}", schema["title"]);
        }
    }

    #[test]
    fn schemas_match_messages() {
        let v = |x: serde_json::Result<Value>| x.expect("serialize");
        check(
            super::odometry(),
            v(serde_json::to_value(Odometry::default())),
        );
        check(
            super::ground_truth(),
            v(serde_json::to_value(GroundTruth::default())),
        );
        let mut scan = Scan::default();
        assert!(scan.observations.push(Sighting::default()).is_ok());
        check(super::scan(), v(serde_json::to_value(&scan)));
        let obs = v(serde_json::to_value(scan.observations[0]));
        check(
            super::scan()["properties"]["observations"]["items"].clone(),
            obs,
        );
        let est: Box<Estimate> = serde_json::from_value(serde_json::json!({
            "stamp_ns": 0, "seq": 0, "mode": 1, "flags": 0, "association": 1,
            "x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0, "pose_cov": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            "input_seq": 0, "observations_used": 0, "observations_rejected": 0,
            "inputs_dropped": 0, "steps": 0, "estimator_instance": 0, "landmarks_total": 0,
            "landmarks": [{"landmark_id": 1, "x_m": 0.0, "y_m": 0.0, "cov_m2": [0.0, 0.0, 0.0, 0.0]}],
        }))
        .expect("estimate from json");
        let est_json = v(serde_json::to_value(&*est));
        check(super::estimate(), est_json.clone());
        // A recording from before the validation fields reads them as zeros; both blocks
        // match their schemas.
        check(super::rejected(), est_json["rejected"].clone());
        check(super::health(), est_json["health"].clone());
        check(
            super::association_stats(),
            est_json["association_stats"].clone(),
        );
        let lm = v(serde_json::to_value(est.landmarks[0]));
        check(
            super::estimate()["properties"]["landmarks"]["items"].clone(),
            lm,
        );
        let h = StateHeader {
            n_landmarks: 1,
            ..Default::default()
        };
        let data = vec![0.0; state_len(1)];
        let s = crate::state_json::StateJson::new(&h, &data);
        check(super::state(), v(serde_json::to_value(&s)));
        let bad = crate::state_json::StateJson::new(&h, &data[1..]);
        let bad = v(serde_json::to_value(&bad));
        assert!(bad.get("raw").is_some() && bad.get("mean").is_none());
        check(super::state(), bad);
    }
}
