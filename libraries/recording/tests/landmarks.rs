//! Estimates carry their landmarks in the file only when the map changed, and read back whole:
//! every estimate decodes to the recorded one bit for bit, and estimates with one map share one
//! copy of it.

use std::collections::BTreeMap;
use std::sync::Arc;

use kalmap_protocol::{Estimate, LandmarkEstimate, Vector};
use kalmap_recording::{
    FlushPolicy, Recorder, read_messages, read_recording, visit_recording, visit_topics,
};

fn estimate(seq: u64, x_m: f64, landmarks: &[(u32, f64)]) -> Box<Estimate> {
    let mut e: Box<Estimate> = serde_json::from_value(serde_json::json!({
        "stamp_ns": 1_000 + seq, "seq": seq, "mode": 1, "flags": 1, "association": 2,
        "x_m": x_m, "y_m": 0.5, "theta_rad": -0.25,
        "pose_cov": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1],
        "input_seq": seq, "observations_used": 0, "observations_rejected": 0,
        "inputs_dropped": 0, "steps": seq, "estimator_instance": 9,
        "landmarks_total": landmarks.len(), "landmarks": [],
    }))
    .expect("estimate from json");
    for &(id, x) in landmarks {
        let l = LandmarkEstimate {
            landmark_id: id,
            x_m: x,
            y_m: 1.0 / 3.0,
            cov_m2: [0.2, -0.0, -0.0, 0.3],
            ..Default::default()
        };
        assert!(e.landmarks.push(l).is_ok());
    }
    e
}

fn bits(e: &Estimate) -> Vec<u64> {
    let mut out = vec![e.stamp_ns, e.seq, e.x_m.to_bits(), e.landmarks.len() as u64];
    for l in e.landmarks.iter() {
        out.push(u64::from(l.landmark_id));
        out.extend([l.x_m, l.y_m].map(f64::to_bits));
        out.extend(l.cov_m2.map(f64::to_bits));
    }
    out
}

#[test]
fn repeated_maps_are_left_out_of_the_file_and_restored_on_reading() {
    let a = [(1, 2.0), (4, -3.5)];
    let moved = [(1, 2.0), (4, -3.499_999_999_999_999_6)];
    let negative_zero = [(1, 2.0), (4, -0.0)];
    let zero = [(1, 2.0), (4, 0.0)];
    // (landmarks, written to the file): a prediction repeats the map, an update moves it.
    let steps: [(&[(u32, f64)], bool); 9] = [
        (&a, true),
        (&a, false),
        (&a, false),
        (&moved, true),
        (&moved, false),
        (&negative_zero, true),
        (&zero, true),
        (&[], true),
        (&[], false),
    ];
    let published: Vec<Box<Estimate>> = steps
        .iter()
        .enumerate()
        .map(|(i, (l, _))| estimate(i as u64, i as f64 * 0.1, l))
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut rec = Recorder::create(&path, FlushPolicy::default(), BTreeMap::new()).expect("file");
    for e in &published {
        rec.record_estimate(7, e).expect("record");
    }
    assert_eq!(rec.landmark_counts(), (5, 4));
    rec.finish().expect("finish");

    // In the file: `landmarks` exactly where the map changed.
    let bytes = std::fs::read(&path).expect("file");
    let raw: Vec<serde_json::Value> = mcap::MessageStream::new(&bytes)
        .expect("mcap")
        .map(|m| serde_json::from_slice(&m.expect("message").data).expect("json"))
        .collect();
    let written: Vec<bool> = raw.iter().map(|v| v.get("landmarks").is_some()).collect();
    assert_eq!(written, steps.map(|(_, w)| w));

    // Read back: every estimate whole, bit for bit.
    let recording = read_recording(&path).expect("read");
    assert_eq!(recording.messages.len(), published.len());
    for (m, e) in recording.messages.iter().zip(&published) {
        let got: Box<Estimate> = m.decode().expect("decode");
        assert_eq!(bits(&got), bits(e), "estimate {}", e.seq);
    }
    // One copy per map.
    let shared = |i: usize, j: usize| {
        let (x, y) = (&recording.messages[i], &recording.messages[j]);
        Arc::ptr_eq(
            x.landmarks.as_ref().expect("landmarks"),
            y.landmarks.as_ref().expect("landmarks"),
        )
    };
    assert!(shared(0, 1) && shared(0, 2) && shared(3, 4) && shared(7, 8));
    assert!(!shared(2, 3) && !shared(5, 6));

    // The other readers restore them too.
    let strict = read_messages(&path).expect("strict read");
    for ((_, _, v), e) in strict.iter().zip(&published) {
        let got: Box<Estimate> = serde_json::from_value(v.clone()).expect("decode");
        assert_eq!(bits(&got), bits(e), "read_messages, estimate {}", e.seq);
    }
    let mut visited = Vec::new();
    let info = visit_recording(&path, |m| {
        let e: Box<Estimate> = m.decode().expect("decode");
        visited.push(bits(&e));
        Ok::<(), kalmap_recording::ReadError>(())
    })
    .expect("visit");
    assert!(info.complete);
    assert_eq!(
        visited,
        published.iter().map(|e| bits(e)).collect::<Vec<_>>()
    );

    // A reader of some topics only: the same estimates, restored alike; the rest skipped.
    let topics: std::collections::BTreeSet<String> =
        strict.iter().map(|(t, _, _)| t.clone()).collect();
    let mut only = Vec::new();
    visit_topics(&path, &["/kalmap/estimate"], |m| {
        assert_eq!(m.topic, "/kalmap/estimate");
        let e: Box<Estimate> = m.decode().expect("decode");
        only.push(bits(&e));
        Ok::<(), kalmap_recording::ReadError>(())
    })
    .expect("visit estimates");
    assert_eq!(only, visited, "topics in the file: {topics:?}");
    let mut none = 0;
    visit_topics(&path, &["/not/recorded"], |_| {
        none += 1;
        Ok::<(), kalmap_recording::ReadError>(())
    })
    .expect("visit nothing");
    assert_eq!(none, 0);
}
