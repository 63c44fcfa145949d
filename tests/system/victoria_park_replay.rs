//! Victoria Park through the launched group: the whole dataset (61 945 controls, id-less tree
//! detections, slam with nn association, 283 landmarks at the end) replayed by `kalmap-robot`
//! and `kalmap-sensor` at `--rate max` into the estimator and the logger, with the flags of
//! `tools/launch/configs/victoria-park.toml`. Every recorded estimate equals the offline
//! pipeline's (`kalmap eval --dataset victoria-park:…`, the same setup and inputs) bit for bit,
//! the last recorded map equals eval's final map bit for bit, nothing is dropped or missing, and
//! re-estimating from the recording gives the recorded estimates again.
//!
//! The recording (~320 MB) is read once, one message at a time, so the test's memory stays
//! bounded: its peak RSS is checked (a recording with the map in every estimate, read whole as
//! JSON, did not fit in 24 GB). Run time: the whole dataset, about 28 s in the
//! debug profile on 2 cores (the group, eval twice, reading the run's four topics and
//! re-estimating).

use super::dataset_replay::{
    GroupFlags, assert_recording_equals_offline, assert_reestimates_bit_for_bit, offline_runs,
    replay_through_group,
};
use super::support::TestDomain;
use kalmap_cli::dataset::mcap;
use kalmap_protocol::LandmarkEstimate;
use kalmap_run_setup::DatasetRef;
use std::path::PathBuf;
use std::sync::Arc;

/// The test process may not grow past this (peak RSS): the dataset, eval's records, the
/// recording's bytes (~320 MB) and its inputs and poses, decoded.
const PEAK_RSS_LIMIT_KB: u64 = 2 * 1024 * 1024;

fn victoria_park() -> String {
    let dir =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/victoria_park/rfs_slam_processed");
    format!("victoria-park:{}", dir.display())
}

/// Peak resident set of this process since [`reset_peak_rss`], in KiB.
fn peak_rss_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Starts the peak RSS over from the current RSS.
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The bits of a landmark list, for exact comparison.
fn map_bits(landmarks: impl Iterator<Item = LandmarkEstimate>) -> Vec<(u32, [u64; 6])> {
    landmarks
        .map(|l| {
            let [a, b, c, d] = l.cov_m2.map(f64::to_bits);
            (
                l.landmark_id,
                [l.x_m.to_bits(), l.y_m.to_bits(), a, b, c, d],
            )
        })
        .collect()
}

/// The estimates' maps, as the recording is read.
#[derive(Default)]
struct RecordedMaps {
    /// The last estimate's.
    last: Option<Arc<serde_json::Value>>,
    /// Distinct maps (one shared copy each).
    maps: usize,
    /// Estimates whose map does not hold `landmarks_total` landmarks.
    partial: usize,
}

impl RecordedMaps {
    fn see(&mut self, m: &kalmap_recording::Recorded) {
        if m.topic != "/kalmap/estimate" {
            return;
        }
        let landmarks = m.landmarks.clone();
        if landmarks.is_some() && !arc_eq(&landmarks, &self.last) {
            self.maps += 1;
        }
        let len = landmarks
            .as_deref()
            .and_then(|l| l.as_array())
            .map_or(0, Vec::len);
        if m.value["landmarks_total"].as_u64() != Some(len as u64) {
            self.partial += 1;
        }
        self.last = landmarks;
    }
}

fn arc_eq(a: &Option<Arc<serde_json::Value>>, b: &Option<Arc<serde_json::Value>>) -> bool {
    matches!((a, b), (Some(a), Some(b)) if Arc::ptr_eq(a, b))
}

/// Set in the process the test re-runs itself in.
const ALONE_ENV: &str = "KALMAP_TEST_VICTORIA_PARK_ALONE";

#[test]
fn victoria_park_through_the_group_equals_eval_bit_for_bit() {
    let _serial = super::support::exclusive();
    if std::env::var_os(ALONE_ENV).is_none() {
        // Run in a process of its own, so its peak RSS is its own: what the other tests of
        // this binary allocated and freed stays in this process's RSS (the allocator keeps it).
        let exe = std::env::current_exe().expect("test binary path");
        let out = std::process::Command::new(exe)
            .args([
                "--exact",
                "victoria_park_replay::victoria_park_through_the_group_equals_eval_bit_for_bit",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env(ALONE_ENV, "1")
            .output()
            .expect("the test binary runs");
        let stdout = String::from_utf8_lossy(&out.stdout);
        eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
        assert!(
            out.status.success() && stdout.contains("test result: ok. 1 passed"),
            "in its own process: {}",
            out.status
        );
        return;
    }
    reset_peak_rss();
    let spec = victoria_park();
    let loaded = DatasetRef::parse(&spec, 1)
        .expect("a victoria-park spec")
        .load()
        .expect("Victoria Park reads");
    let (eval, offline) = offline_runs(&loaded, kalmap_ekf::Mode::Slam);

    // As in the launch config: nn (the dataset's association), the full state rarely (2.6 MB
    // at the end), a stall timeout of seconds so a starved sensor is waited for.
    let flags = GroupFlags {
        logger: &["--dataset", &spec],
        estimator: &[
            "--dataset",
            &spec,
            "--mode",
            "slam",
            "--association",
            "nn",
            "--state-every",
            "5000",
            "--stall-timeout-ms",
            "3000",
        ],
        sensor: &["--dataset", &spec],
        robot: &[
            "--dataset",
            &spec,
            "--rate",
            "max",
            "--lead-ticks",
            "20",
            "--linger-s",
            "1",
        ],
    };
    let domain = TestDomain::new("vp");
    let (recording, group_s) = replay_through_group(&domain, &flags, offline.records.len() as u64);
    let file_mb = std::fs::metadata(&recording).map_or(0, |m| m.len()) as f64 / 1e6;

    let mut maps = RecordedMaps::default();
    let run = mcap::read_visiting(&recording, |m| maps.see(m)).expect("the recording reads");
    assert_recording_equals_offline(&run, loaded.spec(), &offline, &eval);

    // The map: restored in every estimate, and the last one is eval's final map.
    assert_eq!(maps.partial, 0, "estimates without all of their landmarks");
    let last_map: Vec<LandmarkEstimate> =
        serde_json::from_value((*maps.last.clone().expect("a map")).clone()).expect("a map");
    let eval_map = eval
        .estimator
        .ekf()
        .confirmed_landmarks()
        .map(|(id, mean, c)| LandmarkEstimate {
            landmark_id: id,
            x_m: mean[0],
            y_m: mean[1],
            cov_m2: [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]],
            ..LandmarkEstimate::default()
        });
    assert_eq!(
        map_bits(last_map.iter().copied()),
        map_bits(eval_map),
        "the final map"
    );
    assert!(last_map.len() > 200, "{} landmarks", last_map.len());
    assert!(
        maps.maps < run.estimates.len() / 5,
        "{} maps written for {} estimates",
        maps.maps,
        run.estimates.len()
    );
    // Nothing dropped by the estimator (its count is in every estimate); the logger missed
    // nothing either (the seqs above are contiguous).
    assert_eq!(
        run.estimates.last().map(|e| e.inputs_dropped),
        Some(0),
        "estimator drops"
    );

    // Offline re-estimation from the recording's inputs.
    assert_reestimates_bit_for_bit(&run);
    let peak_kb = peak_rss_kb();
    eprintln!(
        "{} estimates, {} eval records, all bit for bit; {} maps recorded, {} landmarks at \
         the end; group {group_s:.1} s, recording {file_mb:.1} MB, test peak RSS {:.0} MiB",
        run.estimates.len(),
        eval.records.len(),
        maps.maps,
        last_map.len(),
        peak_kb as f64 / 1024.0
    );
    assert!(peak_kb < PEAK_RSS_LIMIT_KB, "peak RSS {peak_kb} KiB");
}
