//! A recording of a launched `sim:loop` run: every message on every visualization channel
//! validates against its vendored Foxglove JSON Schema, the raw channels decode back into the
//! protocol types, SIGINT left a finished file (summary, indexes), and `kalmap plot` draws one
//! ellipse per landmark and both trajectories.

use super::recording_group::{kalmap, record};
use super::support::{TestDomain, read, topic};
use kalmap_protocol::{Estimate, GroundTruth, Odometry, Scan};
use kalmap_recording::viz::topics as viz;
use kalmap_sim::Scenario;
use std::collections::{BTreeMap, HashMap};
use std::time::Duration;

fn vendored_schema(file_topic: &viz::VizTopic) -> jsonschema::Validator {
    let schema: serde_json::Value =
        serde_json::from_str(file_topic.schema).expect("vendored schema is JSON");
    jsonschema::validator_for(&schema).expect("vendored schema compiles")
}

#[test]
fn viz_channels_validate_raw_channels_decode_and_plot_counts() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("rec");
    let path = record(&domain, "sim:loop", "slam");
    let bytes = std::fs::read(&path).expect("recording");

    // SIGINT: a finished file, with summary, chunk indexes and statistics that add up.
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("the file has a summary");
    assert!(!summary.chunk_indexes.is_empty(), "chunk indexes");
    let stats = summary.stats.as_ref().expect("statistics");
    let recording = read(&path);
    assert!(recording.complete && recording.truncated.is_none());
    assert_eq!(stats.message_count as usize, recording.messages.len());

    // Every channel: JSON encoding, `jsonschema` schemas, Foxglove names on the viz channels.
    let validators: HashMap<&str, (&str, jsonschema::Validator)> = viz::ALL
        .iter()
        .map(|t| (t.channel, (t.schema_name, vendored_schema(t))))
        .collect();
    let mut per_channel: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        assert_eq!(m.channel.message_encoding, "json", "{}", m.channel.topic);
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        *per_channel.entry(m.channel.topic.clone()).or_default() += 1;
        if let Some((name, validator)) = validators.get(m.channel.topic.as_str()) {
            assert_eq!(schema.name, *name, "schema name on {}", m.channel.topic);
            let value: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
            let errors: Vec<String> = validator
                .iter_errors(&value)
                .take(3)
                .map(|e| format!("{} at {}", e, e.instance_path()))
                .collect();
            assert!(
                errors.is_empty(),
                "{} at {} ns: {errors:?}",
                m.channel.topic,
                m.log_time
            );
        }
    }
    eprintln!("messages per channel: {per_channel:?}");
    for t in viz::ALL {
        assert!(
            per_channel.get(t.channel).copied().unwrap_or(0) > 0,
            "{}",
            t.channel
        );
    }

    // Raw channels decode into the protocol types.
    let estimates: Vec<Estimate> = topic(&recording, "/kalmap/estimate");
    let truth: Vec<GroundTruth> = topic(&recording, "/kalmap/ground_truth");
    let odometry: Vec<Odometry> = topic(&recording, "/kalmap/odometry");
    let scans: Vec<Scan> = topic(&recording, "/kalmap/scan");
    assert!(!estimates.is_empty());
    assert_eq!(truth.len(), odometry.len());
    assert_eq!(scans.len(), truth.len(), "one scan per tick");
    assert_eq!(estimates.len(), scans.len(), "one estimate per scan");
    for m in recording
        .messages
        .iter()
        .filter(|m| m.topic == "/kalmap/state")
    {
        assert!(m.value["stamp_ns"].is_u64() && m.value["mean"].is_array());
    }
    // /tf: one transform per estimate and per ground truth.
    assert_eq!(per_channel["/tf"], estimates.len() + truth.len());

    // The last map scene has one entity per estimated landmark plus the robot.
    let last_scene = recording
        .messages
        .iter()
        .rev()
        .find(|m| m.topic == viz::MAP.channel)
        .expect("a map scene");
    let world = Scenario::builtin("loop")
        .expect("built-in")
        .world()
        .expect("world");
    let landmarks = estimates.last().expect("estimate").landmarks.len();
    assert_eq!(
        landmarks,
        world.landmarks.len(),
        "sim:loop maps every landmark"
    );
    let ids: Vec<&str> = last_scene.value["entities"]
        .as_array()
        .expect("entities")
        .iter()
        .filter_map(|e| e["id"].as_str())
        .collect();
    assert_eq!(
        ids.iter().filter(|i| i.starts_with("landmark/")).count(),
        landmarks
    );
    assert!(ids.contains(&"robot/cov"));

    // The figure: one ellipse per landmark, both trajectories.
    let svg_path = domain.path("map.svg");
    kalmap(
        &domain,
        &[
            "plot",
            path.to_str().expect("utf-8"),
            "-o",
            svg_path.to_str().expect("utf-8"),
            "--every",
            "50",
        ],
        Duration::from_secs(60),
    );
    let svg = std::fs::read_to_string(&svg_path).expect("svg");
    let polylines: Vec<(&str, usize)> = svg
        .split("<polyline")
        .skip(1)
        .map(|p| {
            let stroke = p
                .split("stroke=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .unwrap_or("");
            let points = p
                .split("points=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .map_or(0, |s| s.split_whitespace().count());
            (stroke, points)
        })
        .collect();
    // Colours and sizes documented in tools/cli/src/commands/plot/trajectory.rs.
    let count = |stroke: &str, min_points: usize| {
        polylines
            .iter()
            .filter(|(s, n)| s.eq_ignore_ascii_case(stroke) && *n >= min_points)
            .count()
    };
    assert_eq!(count("#E67800", 49), landmarks, "one ellipse per landmark");
    assert_eq!(count("#1AA040", 100), 1, "the true trajectory");
    assert_eq!(count("#1F5AE6", 100), 1, "the estimated trajectory");
    assert_eq!(
        count("#78A0F0", 49),
        estimates.len().div_ceil(50),
        "robot ellipses"
    );
    assert!(svg.contains("x (m)") && svg.contains("y (m)") && svg.contains("true trajectory"));
}
