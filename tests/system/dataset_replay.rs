//! A recorded dataset through the launched group: MRCLAM Dataset6 robot 1 (~900 s of data:
//! 123 517 controls, 1 012 scans) replayed by `kalmap-robot` and `kalmap-sensor` at
//! `--rate max` into the estimator and the logger. Every recorded estimate equals the offline
//! pipeline's (`kalmap eval --dataset mrclam:… --robot 1`, the same setup and inputs) bit for bit,
//! no seq is missing, and re-estimating from the recording (`kalmap eval --dataset mcap:`) gives
//! the recorded estimates bit for bit again. So does localization on Dataset9, which starts at
//! its global fix.
//!
//! Run time: the whole dataset, not a slice of it; the Dataset6 tests of this file take about
//! 23 s in the debug profile on 2 cores at load ~3 (most of it reading the 65 MB recording
//! back).

use super::support::{EstimateProbe, Proc, TestDomain, logger_is_up, stop_all, wait_until};
use kalmap_cli::dataset::{self, mcap};
use kalmap_ekf::Mode;
use kalmap_run_setup::DatasetRef;
use kalmap_run_setup::replay::{controls, estimate_stamps};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn dataset6() -> String {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/mrclam/Dataset6");
    format!("mrclam:{}", dir.display())
}

/// Seqs 0, 1, … n−1 in order.
pub(super) fn contiguous(seqs: impl Iterator<Item = u64>) -> bool {
    seqs.enumerate().all(|(i, s)| s == i as u64)
}

/// A recorded estimate's pose and covariance equal an offline record's bit for bit.
pub(super) fn same_pose(e: &mcap::RecordedPose, r: &dataset::PoseRecord) -> bool {
    let pose = [e.x_m, e.y_m, e.theta_rad].map(f64::to_bits);
    let cov: Vec<u64> = (0..9)
        .map(|k| r.pose_cov[(k / 3, k % 3)].to_bits())
        .collect();
    e.stamp_ns == r.stamp_ns
        && pose == [r.pose[0], r.pose[1], r.pose[2]].map(f64::to_bits)
        && e.pose_cov.map(f64::to_bits).as_slice() == cov.as_slice()
}

/// The dataset's run in `mode` offline: `kalmap eval`'s run (the estimate at every record
/// stamp), and the same run with the estimate taken wherever the group publishes one.
pub(super) fn offline_runs(
    loaded: &kalmap_run_setup::Loaded,
    mode: Mode,
) -> (dataset::DatasetRun, dataset::DatasetRun) {
    let setup = || loaded.setup(mode, None, None).expect("setup");
    let start_ns = setup().start_stamp_ns;
    let eval = dataset::run(loaded.spec(), setup()).expect("eval");
    let mut at_estimates = loaded.spec().clone();
    at_estimates.record_stamps_ns = estimate_stamps(loaded.spec(), start_ns);
    let offline = dataset::run(&at_estimates, setup()).expect("offline");
    (eval, offline)
}

/// A replayed recording against the offline runs: every control and scan recorded with
/// contiguous seqs, one estimate per `offline` record equal to it bit for bit, and `eval`'s
/// trajectory among them.
pub(super) fn assert_recording_equals_offline(
    run: &mcap::RecordedRun,
    spec: &dataset::DatasetSpec,
    offline: &dataset::DatasetRun,
    eval: &dataset::DatasetRun,
) {
    // The robot sends every control; the estimator uses those from the run's start on.
    let first_ns = spec.inputs.first().map_or(0, |i| i.stamp_ns());
    assert_eq!(
        run.odometry.len(),
        controls(spec, first_ns).len(),
        "every control"
    );
    assert!(
        contiguous(run.odometry.iter().map(|o| o.seq)),
        "odometry seq"
    );
    assert!(contiguous(run.scans.iter().map(|s| s.seq)), "scan seq");
    assert!(
        contiguous(run.estimates.iter().map(|e| e.seq)),
        "estimate seq"
    );
    assert_eq!(
        run.estimates.len(),
        offline.records.len(),
        "an estimate at every scan and record stamp, none lost"
    );
    for (e, r) in run.estimates.iter().zip(&offline.records) {
        assert!(
            same_pose(e, r),
            "estimate {} at {} ns: {e:?} vs {r:?}",
            e.seq,
            e.stamp_ns
        );
    }
    // The trajectory `kalmap eval` reports is among them, bit for bit.
    let by_stamp: std::collections::HashMap<u64, &mcap::RecordedPose> =
        run.estimates.iter().map(|e| (e.stamp_ns, e)).collect();
    for r in &eval.records {
        let e = by_stamp
            .get(&r.stamp_ns)
            .expect("an estimate at every record stamp");
        assert!(same_pose(e, r), "eval record at {} ns", r.stamp_ns);
    }
}

/// The flags of each process of one `--rate max` replay (`--domain`, and the logger's `--out`,
/// are added).
pub(super) struct GroupFlags<'a> {
    pub logger: &'a [&'a str],
    pub estimator: &'a [&'a str],
    pub sensor: &'a [&'a str],
    pub robot: &'a [&'a str],
}

/// Replays a dataset through the group: logger, estimator and sensor first, then the robot
/// (which ends by itself); waits for the `expected` estimates, stops everything and returns
/// the recording and the seconds from the robot's start to the last estimate.
pub(super) fn replay_through_group(
    domain: &TestDomain,
    flags: &GroupFlags<'_>,
    expected: u64,
) -> (PathBuf, f64) {
    let recording = domain.path("run.mcap");
    let out = recording.to_str().expect("utf-8 path");
    let logger_flags = [&["--out", out][..], flags.logger].concat();
    let mut logger = Proc::spawn(domain, "logger", "kalmap-logger", &logger_flags);
    let mut estimator = Proc::spawn(domain, "estimator", "kalmap-estimator", flags.estimator);
    let mut sensor = Proc::spawn(domain, "sensor", "kalmap-sensor", flags.sensor);
    wait_until("the logger to subscribe", Duration::from_secs(10), || {
        logger_is_up(domain)
    });
    let mut probe = EstimateProbe::new(domain);
    let started = Instant::now();
    let mut robot = Proc::spawn(domain, "robot", "kalmap-robot", flags.robot);
    assert!(
        robot.wait(Duration::from_secs(400)).success(),
        "robot: {}",
        robot.log()
    );
    // The robot paces only ticks the estimator answers (not those before the run's start): it
    // never has to give up waiting for one.
    assert!(
        !robot.log().contains("made no progress"),
        "robot: {}",
        robot.log()
    );
    // The scans after the last control are released once the odometry stream has stalled.
    wait_until("the last estimates", Duration::from_secs(30), || {
        probe.poll().latest_seq + 1 >= expected
    });
    let group_s = started.elapsed().as_secs_f64();
    stop_all(
        &mut [&mut sensor, &mut estimator, &mut logger],
        Duration::from_secs(30),
    );
    (recording, group_s)
}

/// Re-estimating offline from a recording's inputs gives its estimates bit for bit.
pub(super) fn assert_reestimates_bit_for_bit(run: &mcap::RecordedRun) {
    assert_reestimates_with_config(run, None)
}

/// [`assert_reestimates_bit_for_bit`] for a group run with `--dataset-config dataset_config`.
fn assert_reestimates_with_config(run: &mcap::RecordedRun, dataset_config: Option<&Path>) {
    let (again, _) = mcap::reestimate(run, None, None, dataset_config).expect("re-estimates");
    assert_eq!(again.len(), run.estimates.len(), "one per recorded scan");
    for (a, e) in again.iter().zip(&run.estimates) {
        assert!(a.equals_bitwise(e), "re-estimate at {} ns", e.stamp_ns);
    }
}

#[test]
fn mrclam_dataset6_through_the_group_equals_eval_bit_for_bit() {
    replay_mrclam(dataset6(), 1, Mode::Slam, Replay::default());
}

/// The sensor's `--range-distortion none` publishes the ranges as the files have them, as
/// `kalmap eval --range-distortion none` reads them (the default corrects them): the group
/// equals that run bit for bit too.
#[test]
fn uncorrected_ranges_through_the_group_equal_eval_without_the_correction() {
    let replay = Replay {
        range_distortion: Some("none"),
        ..Replay::default()
    };
    replay_mrclam(dataset6(), 3, Mode::Slam, replay);
}

/// One `--dataset-config` file given to the robot (its control delay), the sensor (its
/// measurement delay) and the estimator (noise, update): the group equals `kalmap eval
/// --dataset-config` with it bit for bit. A process that ignored the file would be off from its
/// first input. The logger records the file, and re-estimating the recording uses it.
#[test]
fn a_dataset_config_file_through_the_group_equals_eval_with_it() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let file = dir.path().join("dataset.toml");
    std::fs::write(
        &file,
        "initial_pose_sigma = [0.05, 0.05, 0.02]\n\
         [filter]\nrange_sigma_m = 0.3\nupdate_iterations = 3\n\
         [noise]\nw_const = 0.001\n\
         [calibration]\ncontrol_delay_s = 0.15\nmeasurement_delay_s = 0.03\n",
    )
    .expect("the file is written");
    let replay = Replay {
        dataset_config: Some(&file),
        ..Replay::default()
    };
    replay_mrclam(dataset6(), 4, Mode::Slam, replay);
}

/// Localization on Dataset9 (no ground truth): the estimator of a group started together
/// finds its start from the map like eval (global initialisation, 0.9 s into robot 1's run),
/// skips what comes before it and equals eval bit for bit from there.
#[test]
fn dataset9_localization_through_the_group_starts_at_the_global_fix_like_eval() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/mrclam/Dataset9");
    replay_mrclam(
        format!("mrclam:{}", dir.display()),
        1,
        Mode::Localization,
        Replay::default(),
    );
}

/// How a replay differs from the defaults.
#[derive(Default, Clone, Copy)]
struct Replay<'a> {
    /// The sensor's `--range-distortion`.
    range_distortion: Option<&'a str>,
    /// Every process's `--dataset-config`.
    dataset_config: Option<&'a Path>,
}

/// Replays robot `robot` of the MRCLAM dataset `spec` through the group in `mode`, as `replay`
/// says, and checks the recording against the offline runs.
fn replay_mrclam(spec: String, robot: u32, mode: Mode, replay: Replay<'_>) {
    let _serial = super::support::exclusive();
    let distortion = replay
        .range_distortion
        .map(|d| kalmap_datasets::mrclam::parse_range_distortion(d).expect("a distortion"));
    let loaded = DatasetRef::parse(&spec, robot)
        .expect("an mrclam spec")
        .load_with(&kalmap_run_setup::LoadOptions {
            config: kalmap_run_setup::ConfigSource::file(replay.dataset_config),
            range_distortion: distortion,
            ..Default::default()
        })
        .expect("the dataset reads");
    if replay.dataset_config.is_some() {
        let defaults = DatasetRef::parse(&spec, robot)
            .expect("an mrclam spec")
            .load();
        let defaults = defaults.expect("the dataset reads").config_toml();
        assert_ne!(
            loaded.config_toml(),
            defaults,
            "the file changes the configuration"
        );
    }
    let (eval, offline) = offline_runs(&loaded, mode);
    let mode_arg = mode.to_string();
    let robot_arg = robot.to_string();
    let meta = format!("robot={robot}");
    let mut sensor = vec!["--dataset", &spec, "--robot", &robot_arg];
    if let Some(d) = replay.range_distortion {
        sensor.extend(["--range-distortion", d]);
    }
    // A long stall timeout: on a loaded machine a starved sensor must not make the estimator
    // give up on it (that would drop its late scans); the tail waits this long once.
    let mut estimator = vec![
        "--dataset",
        &spec,
        "--robot",
        &robot_arg,
        "--mode",
        &mode_arg,
        "--stall-timeout-ms",
        "3000",
    ];
    let mut robot_flags = vec![
        "--dataset",
        &spec,
        "--robot",
        &robot_arg,
        "--rate",
        "max",
        "--linger-s",
        "1",
    ];
    let config_arg = replay.dataset_config.map(|p| p.display().to_string());
    if let Some(file) = &config_arg {
        for flags in [&mut sensor, &mut estimator, &mut robot_flags] {
            flags.extend(["--dataset-config", file.as_str()]);
        }
    }
    let mut logger = vec!["--dataset", spec.as_str(), "--meta", &meta];
    if let Some(file) = &config_arg {
        logger.extend(["--dataset-config", file.as_str()]);
    }
    let flags = GroupFlags {
        logger: &logger,
        estimator: &estimator,
        sensor: &sensor,
        robot: &robot_flags,
    };
    let domain = TestDomain::new("mrc");
    let (recording, _) = replay_through_group(&domain, &flags, offline.records.len() as u64);

    let run = mcap::read(&recording).expect("the recording reads");
    assert_recording_equals_offline(&run, loaded.spec(), &offline, &eval);
    // The logger recorded the file: re-estimation uses it unless given one.
    assert_reestimates_with_config(&run, None);
    if let Some(path) = replay.dataset_config {
        let text = std::fs::read_to_string(path).expect("the file reads");
        assert_eq!(run.dataset_config.as_deref(), Some(text.as_str()));
        assert_reestimates_with_config(&run, Some(path));
        // As a user runs it: `kalmap eval --dataset mcap:` says it used the recorded file.
        let out = std::process::Command::new(super::support::bin("kalmap"))
            .args(["eval", "--json", "--dataset"])
            .arg(format!("mcap:{}", recording.display()))
            .output()
            .expect("kalmap eval runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        assert_eq!(report["dataset_config"], "recorded");
        assert_eq!(report["bit_exact"], report["recorded_estimates"]);
    }
    eprintln!(
        "{} estimates, {} eval records, all bit for bit",
        run.estimates.len(),
        eval.records.len()
    );
}

#[test]
fn a_simulated_run_re_estimates_from_its_recording_bit_for_bit() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("mcs");
    let recording = super::recording_group::record(&domain, "sim:loop", "slam");
    let run = mcap::read(&recording).expect("the recording reads");
    assert!(!run.estimates.is_empty());
    assert_reestimates_bit_for_bit(&run);
}
