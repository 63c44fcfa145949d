//! Behaviour on the real data in `data/`: reader counts and accuracy bounds measured with
//! margin (measured values in the comments; bounds are not the targets, they guard regressions).

use crate::common::{mrclam_dir, run_mrclam};
use kalmap_cli::dataset;
use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_datasets::mrclam::{Calibration, read_robot};
use kalmap_ekf::{Fate, Input, Mode};
use kalmap_test_support::eval_json;
use nalgebra::{Matrix3, Vector3};

#[test]
fn mrclam_reader_counts_match_the_published_files() {
    // Dataset6 robot 1: row counts from data/README.md / MANIFEST; robot sightings and unknown
    // barcodes are counted, not fused.
    let run = read_robot(&mrclam_dir(6), 1, &Calibration::default()).expect("reads");
    let s = run.stats;
    assert_eq!(
        s.measurement_rows,
        s.landmark_sightings + s.robot_sightings + s.unknown_barcodes
    );
    assert!(
        s.robot_sightings > 0 && s.landmark_sightings > 1000,
        "{s:?}"
    );
    assert!(
        s.odometry_rows >= 52_916 && s.odometry_rows <= 65_005,
        "{s:?}"
    );
    assert_eq!(s.odometry_out_of_order_dropped, 0);
    assert_eq!(run.landmarks.len(), 15);
    let gt = run.ground_truth.expect("Dataset6 has ground truth");
    assert!(gt.len() >= 49_241);
    // Dataset9: the first odometry row of robots 1–4 is out of order and dropped; no ground truth.
    for robot in 1..=4 {
        let run = read_robot(&mrclam_dir(9), robot, &Calibration::default()).expect("reads");
        assert_eq!(run.stats.odometry_out_of_order_dropped, 1, "robot {robot}");
        assert!(run.ground_truth.is_none());
    }
    let run = read_robot(&mrclam_dir(9), 5, &Calibration::default()).expect("reads");
    assert_eq!(run.stats.odometry_out_of_order_dropped, 0);
}

#[test]
fn dataset6_localization_and_prior_slam_meet_the_targets() {
    // Measured with the defaults: localization 0.1415 0.1618 0.0997 0.2162 0.0896 m,
    // prior-slam (6, 9, 12, 15) 0.1654 0.1697 0.1037 0.2423 0.0904 m, slam 0.226 0.315 0.121
    // 0.469 0.387 m. Robot 5's prior-slam is within 1 mm of its localization.
    let config = MrclamConfig::default();
    for robot in 1..=5 {
        let i = robot as usize - 1;
        let loc = run_mrclam(6, robot, Mode::Localization, &config, None);
        let loc_m = loc.core.position_rmse_m;
        assert!(loc_m <= LOCALIZATION_TARGET_M[i], "robot {robot}: {loc_m}");
        let prior = run_mrclam(6, robot, Mode::PriorSlam, &config, Some(&[6, 9, 12, 15]));
        assert!(prior.scored_steps > 45_000);
        // Prior-slam lies between localization and slam.
        let slam_m = run_mrclam(6, robot, Mode::Slam, &config, None)
            .core
            .position_rmse_m;
        let prior_m = prior.core.position_rmse_m;
        assert!(
            loc_m <= prior_m && prior_m <= slam_m,
            "robot {robot}: localization {loc_m}, prior-slam {prior_m}, slam {slam_m}"
        );
    }
}

#[test]
fn dataset1_and_dataset9_slam_maps_are_good_after_rigid_alignment() {
    // Measured: aligned landmark RMSE Dataset9 0.104 0.022 0.105 0.120 0.075 m, Dataset1
    // (its erratum corrected by the reader) 0.058 0.054 0.061 0.069 0.087 m (target ≤ 0.2 m).
    let config = MrclamConfig::default();
    for n in [1, 9] {
        for robot in 1..=5 {
            let r = run_mrclam(n, robot, Mode::Slam, &config, None);
            let aligned = r.aligned_landmark_rmse_m.expect("slam maps landmarks");
            assert!(aligned < 0.2, "Dataset{n} robot {robot}: {aligned}");
            assert!(
                r.core.position_rmse_m.is_nan(),
                "no robot ground truth in Dataset{n}"
            );
        }
    }
}

#[test]
fn dataset1s_erratum_is_corrected_and_reported_and_as_published_reads_it_raw() {
    // As published, subjects 11 and 17 sit in each other's place: the aligned map is off by
    // 2.2 m on every robot (measured 2.199–2.239).
    let fixed = MrclamConfig::default();
    let mut raw = fixed;
    raw.calibration.fix_known_errata = false;
    for robot in [1, 4] {
        let corrected = run_mrclam(1, robot, Mode::Slam, &fixed, None);
        let published = run_mrclam(1, robot, Mode::Slam, &raw, None);
        assert_eq!(
            corrected.errata_fixed.len(),
            1,
            "{:?}",
            corrected.errata_fixed
        );
        assert!(corrected.errata_fixed[0].contains("11 and 17"));
        assert!(published.errata_fixed.is_empty());
        let aligned = |r: &dataset::DatasetReport| r.aligned_landmark_rmse_m.expect("a map");
        assert!(aligned(&corrected) < 0.2, "robot {robot}");
        assert!(
            aligned(&published) > 1.5,
            "robot {robot}: {}",
            aligned(&published)
        );
    }
    // Nothing is changed in the other copies.
    for n in [6, 9] {
        let data = mrclam::load(&mrclam_dir(n), 1, &fixed).expect("reads");
        assert!(data.spec.errata_fixed.is_empty(), "Dataset{n}");
    }
}

/// The defaults with single updates at the current estimate and no robust loss: the plain EKF.
fn plain_ekf() -> MrclamConfig {
    let mut config = MrclamConfig::default();
    config.filter.update_iterations = 1;
    config.filter.linearisation = kalmap_ekf::Linearisation::Current;
    config.filter.cauchy_half_weight_nis = 0.0;
    config
}

/// The slam targets, 1.5× the online smoother's: position RMSE and final landmark RMSE,
/// robots 1–5.
const SLAM_POSITION_TARGET_M: [f64; 5] = [0.458, 0.587, 0.321, 0.648, 0.635];
const SLAM_LANDMARK_TARGET_M: [f64; 5] = [0.288, 0.272, 0.263, 0.543, 0.788];

#[test]
fn dataset6_slam_meets_the_smoother_targets() {
    // Measured with the defaults: position 0.226 0.315 0.121 0.469 0.387 m, landmarks 0.181
    // 0.142 0.104 0.506 0.532 m (the plain EKF: see the ablation). Robot 4's margin is the
    // thinnest (0.506 against 0.543).
    let config = MrclamConfig::default();
    for robot in 1..=5u32 {
        let r = run_mrclam(6, robot, Mode::Slam, &config, None);
        let i = robot as usize - 1;
        let landmarks = r.core.landmark_rmse_m.expect("slam maps landmarks");
        let aligned = r.aligned_landmark_rmse_m.expect("slam maps landmarks");
        eprintln!(
            "robot {robot}: position {:.3} landmarks {landmarks:.3} aligned {aligned:.3}",
            r.core.position_rmse_m
        );
        assert!(
            r.core.position_rmse_m <= SLAM_POSITION_TARGET_M[i],
            "robot {robot}"
        );
        assert!(
            landmarks <= SLAM_LANDMARK_TARGET_M[i],
            "robot {robot}: {landmarks}"
        );
    }
}

#[test]
fn the_run_starts_when_the_first_command_takes_effect() {
    // Dataset6 robot 2 is already turning at its first record (ground truth −0.29 rad/s),
    // answering commands from before the log. Started at the first record instead, the filter
    // holds it still for the 0.2 s response delay and its map ends rotated by that heading
    // error: measured 0.313 m landmark RMSE against 0.142 m.
    let config = MrclamConfig::default();
    let data = mrclam::load(&mrclam_dir(6), 2, &config).expect("reads");
    let first_ns = data.spec.inputs[0].stamp_ns();
    let setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
    assert_eq!(setup.start_stamp_ns, first_ns + 200_000_000);
    let truth = data.spec.truth.as_ref().expect("Dataset6 has ground truth");
    assert_eq!(Some(setup.initial_pose), truth.at(setup.start_stamp_ns));
    let landmarks = |setup| {
        let run = dataset::run(&data.spec, setup).expect("runs");
        let r = dataset::report::score(&data.spec, &run);
        r.core.landmark_rmse_m.expect("slam maps landmarks")
    };
    let from_effect = landmarks(setup);
    let mut early = mrclam::setup(&data, &config, Mode::Slam, None, None);
    early.start_stamp_ns = first_ns;
    early.initial_pose = truth.at(first_ns).expect("truth at the first record");
    let from_first_record = landmarks(early);
    eprintln!(
        "robot 2 landmarks: {from_effect:.3} m, from the first record {from_first_record:.3} m"
    );
    assert!(
        from_first_record > 1.5 * from_effect,
        "{from_first_record} vs {from_effect}"
    );
}

/// The localization targets (1.1× the online smoother's RMSE), robots 1–5.
const LOCALIZATION_TARGET_M: [f64; 5] = [0.187, 0.228, 0.176, 0.297, 0.174];

#[test]
fn localization_from_global_initialisation_meets_the_targets_on_every_dataset6_robot() {
    // Hide the ground truth from the setup (it still scores the run): the start is found
    // from the first sightings of the map and the filter starts there with the fix's σ.
    let config = MrclamConfig::default();
    for robot in 1..=5 {
        let data = mrclam::load(&mrclam_dir(6), robot, &config).expect("reads");
        let mut blind = mrclam::MrclamData {
            run: data.run.clone(),
            spec: data.spec.clone(),
        };
        blind.spec.truth = None;
        let setup = mrclam::setup(&blind, &config, Mode::Localization, None, None);
        let found = setup.initial_pose;
        let truth = data.spec.truth.as_ref();
        let truth = truth
            .and_then(|t| t.at(setup.start_stamp_ns))
            .expect("truth");
        let run = dataset::run(&data.spec, setup).expect("runs");
        let report = dataset::report::score(&data.spec, &run);
        let rmse = report.core.position_rmse_m;
        println!(
            "robot {robot}: start off by {:.3} m {:.3} rad, RMSE {rmse:.3} m",
            (found.fixed_rows::<2>(0) - truth.fixed_rows::<2>(0)).norm(),
            kalmap_ekf::angle::wrap_angle(found[2] - truth[2]).abs()
        );
        assert!(
            rmse <= LOCALIZATION_TARGET_M[robot as usize - 1],
            "robot {robot}: {rmse}"
        );
    }
}

#[test]
fn ground_truth_that_starts_late_starts_the_run_there() {
    // Dataset6 robot 1 with its first 30 s of ground truth cut: the run starts at the first
    // ground truth left, from the pose there, instead of at the origin of the world frame.
    // Measured: slam position RMSE 0.253 m.
    let config = MrclamConfig::default();
    let mut data = mrclam::load(&mrclam_dir(6), 1, &config).expect("reads");
    let first_input_ns = data.spec.inputs[0].stamp_ns();
    let cut_ns = first_input_ns + 30_000_000_000;
    let truth = data.spec.truth.take().expect("Dataset6 has ground truth");
    let late = kalmap_datasets::interp::PoseTrack::new(
        truth.samples().filter(|&(t, _)| t >= cut_ns).collect(),
    );
    let late_start_ns = late.span_ns().expect("samples").0;
    data.spec.truth = Some(late.clone());
    let setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
    assert_eq!(setup.start_stamp_ns, late_start_ns);
    assert_eq!(Some(setup.initial_pose), late.at(late_start_ns));
    let run = dataset::run(&data.spec, setup).expect("runs");
    assert!(run.records[0].stamp_ns >= late_start_ns);
    let report = dataset::report::score(&data.spec, &run);
    let rmse = report.core.position_rmse_m;
    println!("late ground truth: slam position RMSE {rmse:.3} m");
    assert!(rmse < 0.6, "{rmse}");
}

#[test]
fn a_run_started_later_predicts_with_the_control_in_force_then() {
    // Dataset6 robot 1 started from ground truth 0.7 s after its first record, while it turns
    // at 0.36 rad/s; the next odometry record comes 77 ms later. Without the control in force
    // at the start the filter holds still until then (1.6° behind at that record).
    let config = MrclamConfig::default();
    let data = mrclam::load(&mrclam_dir(6), 1, &config).expect("reads");
    let truth = data.spec.truth.as_ref().expect("Dataset6 has ground truth");
    let mut setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
    setup.start_stamp_ns = data.spec.inputs[0].stamp_ns() + 700_000_000;
    setup.initial_pose = truth.at(setup.start_stamp_ns).expect("truth");
    let start_heading = setup.initial_pose[2];
    let run = dataset::run(&data.spec, setup).expect("runs");
    let first = &run.records[0];
    let true_heading = truth.at(first.stamp_ns).expect("truth")[2];
    let error_deg = kalmap_ekf::angle::wrap_angle(first.pose[2] - true_heading).to_degrees();
    let turned_deg = kalmap_ekf::angle::wrap_angle(first.pose[2] - start_heading).to_degrees();
    eprintln!("turned {turned_deg:.2}°, heading error {error_deg:.2}° at the first record");
    assert!(turned_deg < -1.0, "{turned_deg}");
    assert!(error_deg.abs() < 0.5, "{error_deg}");
}

#[test]
fn localization_without_ground_truth_starts_from_the_first_sightings() {
    // Datasets 1 and 9: the start is found from the map; the first minute from there keeps
    // almost every sighting inside the gate (a wrong start would reject most of them; the fix
    // itself is fitted to the first 20 sightings, a few seconds' worth).
    // Dataset1's erratum is corrected by the reader: as published, 11 and 17 sit in each
    // other's place and robot 1 rejects a third of its sightings (1 494 of 4 771). Whole-run
    // figures are printed: a filter that is right at the start can still get lost later (it
    // does not re-localize). Measured with the defaults: at most 45 of a run's sightings
    // rejected (Dataset9 robot 1); with the fix's least-squares heading alone, Dataset1 robot 5
    // started 2.8 m off and rejected 11 of its first 96.
    const CHECKED_S: u64 = 60;
    let config = MrclamConfig::default();
    for n in [1, 9] {
        for robot in 1..=5 {
            let data = mrclam::load(&mrclam_dir(n), robot, &config).expect("reads");
            let setup = mrclam::setup(&data, &config, Mode::Localization, None, None);
            let start_ns = setup.start_stamp_ns;
            let (mut used, mut rejected) = (0u32, 0u32);
            let run = dataset::run_with(&data.spec, setup, |index, fates, _| {
                let t_s = (data.spec.inputs[index].stamp_ns() - start_ns) / 1_000_000_000;
                if t_s < CHECKED_S {
                    for f in fates {
                        match f {
                            Fate::Matched { .. } => used += 1,
                            Fate::Rejected { .. } => rejected += 1,
                            _ => {}
                        }
                    }
                }
            })
            .expect("runs");
            let r = dataset::report::score(&data.spec, &run);
            println!(
                "Dataset{n} robot {robot}: first {CHECKED_S} s used {used} rejected {rejected}; \
                 whole run used {} rejected {} NIS {:.2}",
                r.core.observations_used, r.core.observations_rejected, r.core.nis_mean
            );
            assert!(
                used > 20,
                "Dataset{n} robot {robot}: too few sightings checked"
            );
            assert!(
                f64::from(rejected) / f64::from(used + rejected) < 0.05,
                "Dataset{n} robot {robot}"
            );
        }
    }
}

/// Dataset6 slam pose NEES summed over the five robots, for `a` and for `b` (each robot's
/// printed, under the names given).
fn summed_slam_nees(a: (&str, &MrclamConfig), b: (&str, &MrclamConfig)) -> (f64, f64) {
    let (mut sum_a, mut sum_b) = (0.0, 0.0);
    for robot in 1..=5 {
        let run_a = run_mrclam(6, robot, Mode::Slam, a.1, None);
        let run_b = run_mrclam(6, robot, Mode::Slam, b.1, None);
        eprintln!(
            "robot {robot}: slam NEES {} {:.1}, {} {:.1}",
            a.0, run_a.core.nees_mean, b.0, run_b.core.nees_mean
        );
        sum_a += run_a.core.nees_mean;
        sum_b += run_b.core.nees_mean;
    }
    (sum_a, sum_b)
}

#[test]
fn observability_consistent_jacobians_make_dataset6_slam_consistent() {
    // Measured: slam pose NEES (3 dof) 4.2 77.8 4.1 12.5 2.6 plain, 4.0 4.2 2.2 8.8 3.0 with
    // FEJ, 3.9 3.5 2.2 5.7 3.0 with the OC-EKF (the defaults): the plain EKF's over-confidence
    // on robots 2 and 4 is gone. Single updates here; the iterated ones are the next test.
    let plain = plain_ekf();
    for linearisation in [
        kalmap_ekf::Linearisation::FirstEstimates,
        kalmap_ekf::Linearisation::ObservabilityConstrained,
    ] {
        let mut consistent = plain;
        consistent.filter.linearisation = linearisation;
        let (plain_sum, sum) =
            summed_slam_nees(("plain", &plain), (linearisation.as_str(), &consistent));
        assert!(
            sum < 0.5 * plain_sum,
            "{linearisation:?}: NEES summed over the robots {sum} against {plain_sum}"
        );
        // Localization does not use them.
        for robot in 1..=5 {
            let loc_plain = run_mrclam(6, robot, Mode::Localization, &plain, None);
            let loc = run_mrclam(6, robot, Mode::Localization, &consistent, None);
            assert_eq!(loc_plain.core.position_rmse_m, loc.core.position_rmse_m);
        }
    }
}

#[test]
fn the_oc_ekf_keeps_iterated_updates_consistent_on_dataset6() {
    // Iterated updates take their observation Jacobians at the iterates, so FEJ keeps only its
    // propagation's linearisation; the OC-EKF projects every iterate's Jacobian.
    // Measured (5 iterations, the Cauchy loss, otherwise the defaults): slam pose NEES
    // 4.5 6.4 3.0 6.0 3.7 with FEJ against 4.0 3.3 2.3 5.7 3.2, summed 23.6 against 18.5.
    let mut fej = MrclamConfig::default();
    fej.filter.update_iterations = 5;
    fej.filter.cauchy_half_weight_nis = 1.0;
    fej.filter.linearisation = kalmap_ekf::Linearisation::FirstEstimates;
    let mut oc = fej;
    oc.filter.linearisation = kalmap_ekf::Linearisation::ObservabilityConstrained;
    let (fej_sum, oc_sum) = summed_slam_nees(("iterated FEJ", &fej), ("iterated OC-EKF", &oc));
    assert!(
        oc_sum < 0.8 * fej_sum,
        "NEES summed over the robots: OC-EKF {oc_sum}, FEJ {fej_sum}"
    );
}

#[test]
fn localization_from_a_global_fix_anywhere_in_the_run_converges_within_a_minute() {
    // What a late-joining localization estimator does without ground truth: global
    // initialisation from the sightings after it joined, then the filter. Dataset6's ground
    // truth scores it from starts every 60 s of every robot's run. The fix itself is off by up to
    // 1.4 m where its sightings span a long dead-reckoned stretch; the filter, started with
    // σ (0.3 m, 0.3 m, 0.1 rad), pulls in from almost all of those (measured: 68 of 68).
    let config = MrclamConfig::default();
    let (mut converged, mut tried, mut fix_errors) = (0, 0, Vec::new());
    for robot in 1..=5 {
        let data = mrclam::load(&mrclam_dir(6), robot, &config).expect("reads");
        let truth = data.spec.truth.as_ref().expect("Dataset6 has ground truth");
        let t0 = data.spec.inputs[0].stamp_ns();
        for k in 0..20 {
            let from = t0 + k * 60_000_000_000;
            let inputs: Vec<Input> = data
                .spec
                .inputs
                .iter()
                .filter(|i| i.stamp_ns() >= from)
                .cloned()
                .collect();
            let Some(fix) = mrclam::locate(&inputs, &data.run.landmarks) else {
                continue;
            };
            let later_ns = fix.stamp_ns + 60_000_000_000;
            let (Some(at_fix), Some(_)) = (truth.at(fix.stamp_ns), truth.at(later_ns)) else {
                continue;
            };
            fix_errors.push((fix.pose.xy() - at_fix.xy()).norm());
            let mut setup = mrclam::setup(&data, &config, Mode::Localization, None, None);
            let s = config.global_init_sigma;
            setup.initial_pose = fix.pose;
            setup.initial_pose_cov =
                Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]));
            setup.start_stamp_ns = fix.stamp_ns;
            let mut error_later = None;
            dataset::run_with(&data.spec, setup, |index, _, estimator| {
                let stamp = data.spec.inputs[index].stamp_ns();
                if error_later.is_none() && stamp >= later_ns {
                    let pose = estimator.ekf().state().pose();
                    error_later = truth.at(stamp).map(|t| (pose.xy() - t.xy()).norm());
                }
            })
            .expect("runs");
            tried += 1;
            converged += usize::from(error_later.is_some_and(|e| e < 0.6));
        }
    }
    let worst_fix = fix_errors.iter().copied().fold(0.0, f64::max);
    println!(
        "global fixes anywhere: {converged} of {tried} within 0.6 m a minute later (worst fix {worst_fix:.2} m)"
    );
    assert!(tried >= 60, "{tried} starts");
    assert!(
        converged as f64 >= 0.95 * tried as f64,
        "{converged} of {tried}"
    );
}

#[test]
fn eval_reports_what_the_reader_read_and_dropped() {
    // The `reader` key holds the reader's counts: a user sees the barcodes it did not know.
    let dataset6 = format!("mrclam:{}", mrclam_dir(6).display());
    let report = eval_json(&[
        "--mode",
        "localization",
        "--robot",
        "1",
        "--dataset",
        &dataset6,
    ]);
    let stats = read_robot(&mrclam_dir(6), 1, &MrclamConfig::default().calibration)
        .expect("reads")
        .stats;
    let reader = report["reader"].as_object().expect("reader");
    assert_eq!(reader.len(), stats.counts().len());
    for (name, n) in stats.counts() {
        assert_eq!(reader[name].as_u64(), Some(n as u64), "{name}");
    }
    assert!(stats.unknown_barcodes > 0, "{stats:?}");
}

#[test]
fn the_map_rotation_and_offset_are_what_the_alignment_takes_out() {
    // Turning the --map-out map back by `map_rotation_rad` about its centroid and moving it by
    // `map_offset_m` leaves `aligned_landmark_rmse_m`. Dataset6 robot 4, measured: turned
    // +6.53°, centroid 0.231 m off, 0.506 m before and 0.056 m after the alignment.
    let dataset6 = format!("mrclam:{}", mrclam_dir(6).display());
    let out = std::env::temp_dir().join(format!("kalmap-map-rotation-{}.txt", std::process::id()));
    let out_arg = out.display().to_string();
    let report = eval_json(&[
        "--dataset",
        &dataset6,
        "--robot",
        "4",
        "--mode",
        "slam",
        "--map-out",
        &out_arg,
    ]);
    let text = std::fs::read_to_string(&out).expect("the map was written");
    std::fs::remove_file(&out).ok();
    let map = kalmap_ekf::LandmarkMap::parse(&text, &out).expect("a map file");
    let truth = mrclam::load(&mrclam_dir(6), 4, &MrclamConfig::default())
        .expect("reads")
        .spec
        .landmark_truth
        .expect("landmark truth");
    let rotation = report["map_rotation_rad"].as_f64().expect("a rotation");
    let offset = report["map_offset_m"].as_f64().expect("an offset");
    let aligned = report["aligned_landmark_rmse_m"].as_f64().expect("aligned");
    let pairs: Vec<_> = map
        .iter()
        .map(|l| {
            (
                l.position_m,
                truth.get(l.id).expect("a true landmark").position_m,
            )
        })
        .collect();
    let n = pairs.len() as f64;
    let centroid_e = pairs.iter().map(|p| p.0).sum::<nalgebra::Vector2<f64>>() / n;
    let centroid_t = pairs.iter().map(|p| p.1).sum::<nalgebra::Vector2<f64>>() / n;
    assert!(((centroid_e - centroid_t).norm() - offset).abs() < 1e-9);
    // The RMSE of the map turned by `angle` about its centroid and moved onto the truth's.
    let rmse_turned_by = |angle: f64| {
        let turn = nalgebra::Rotation2::new(angle);
        (pairs
            .iter()
            .map(|(e, t)| (turn * (e - centroid_e) + centroid_t - t).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt()
    };
    let rmse = rmse_turned_by(-rotation);
    eprintln!(
        "turned {:+.2}°, centroid {offset:.3} m off, RMSE {:.3} → {aligned:.3} m",
        rotation.to_degrees(),
        report["landmark_rmse_m"].as_f64().unwrap_or(f64::NAN)
    );
    assert!((rmse - aligned).abs() < 1e-9, "{rmse} against {aligned}");
    // Turned the other way, the map is far from the truth: the sign means what it says.
    let wrong_rmse = rmse_turned_by(rotation);
    assert!(wrong_rmse > 2.0 * aligned, "{wrong_rmse}");
    // Localization maps nothing.
    let loc = eval_json(&[
        "--dataset",
        &dataset6,
        "--robot",
        "4",
        "--mode",
        "localization",
    ]);
    assert!(loc["map_rotation_rad"].is_null() && loc["map_offset_m"].is_null());
}

#[test]
fn a_dataset_with_fewer_landmarks_reads_and_runs() {
    // Dataset8 (not in data/) lists subjects 1–19 in Barcodes.dat and landmarks 6–19: Dataset6
    // robot 1 with subject 20 taken out of both files maps 14 landmarks, and the sightings of
    // 20's barcode count as unknown.
    let dir = std::env::temp_dir().join(format!("kalmap-d6-no20-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for entry in std::fs::read_dir(mrclam_dir(6)).expect("Dataset6") {
        let path = entry.expect("entry").path();
        let name = path.file_name().expect("a file name").to_owned();
        let text = std::fs::read(&path).expect("reads");
        let text = if name == "Barcodes.dat" || name == "Landmark_Groundtruth.dat" {
            let kept: Vec<&str> = std::str::from_utf8(&text)
                .expect("text")
                .lines()
                .filter(|l| l.split_whitespace().next() != Some("20"))
                .collect();
            (kept.join("\n") + "\n").into_bytes()
        } else {
            text
        };
        std::fs::write(dir.join(name), text).expect("writes");
    }
    let config = MrclamConfig::default();
    let all = read_robot(&mrclam_dir(6), 1, &config.calibration).expect("reads");
    let data = mrclam::load(&dir, 1, &config).expect("reads without subject 20");
    assert_eq!(data.run.landmarks.len(), 14);
    let twenty = all.inputs.iter().filter_map(|i| match i {
        Input::Scan { observations, .. } => {
            Some(observations.iter().filter(|o| o.landmark_id == 20).count())
        }
        Input::Control { .. } => None,
    });
    let sightings_of_20: usize = twenty.sum();
    assert!(sightings_of_20 > 0);
    assert_eq!(
        data.run.stats.unknown_barcodes,
        all.stats.unknown_barcodes + sightings_of_20
    );
    let run = dataset::run(
        &data.spec,
        mrclam::setup(&data, &config, Mode::Slam, None, None),
    )
    .expect("runs");
    let report = dataset::report::score(&data.spec, &run);
    assert_eq!(report.core.landmarks_mapped, 14);
    assert!(
        report.core.landmark_rmse_m.is_some_and(|v| v < 0.3),
        "{report:?}"
    );
    std::fs::remove_dir_all(&dir).expect("cleans up");
}

#[test]
fn eval_refuses_map_and_prior_flags_that_its_mode_would_not_read() {
    let dataset6 = format!("mrclam:{}", mrclam_dir(6).display());
    for (args, says) in [
        (
            &["--mode", "slam", "--prior-subset", "6,9"][..],
            "--prior and --prior-subset",
        ),
        (
            &["--mode", "localization", "--prior-subset", "6,9"][..],
            "--prior and --prior-subset",
        ),
        (
            &["--mode", "prior-slam", "--map", "x.txt"][..],
            "--map is the known map",
        ),
    ] {
        let out = std::process::Command::new(kalmap_test_support::bin("kalmap"))
            .args(["eval", "--dataset", &dataset6])
            .args(args)
            .output()
            .expect("run kalmap eval");
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

#[test]
fn as_published_is_an_mrclam_flag_of_eval_and_reaches_the_json() {
    let dataset1 = format!("mrclam:{}", mrclam_dir(1).display());
    for (flags, fixed) in [(&[][..], 1), (&["--as-published"][..], 0)] {
        let report = eval_json(&[&["--dataset", &dataset1, "--robot", "2"], flags].concat());
        let errata = report["errata_fixed"].as_array().expect("errata_fixed");
        assert_eq!(errata.len(), fixed, "{flags:?}: {errata:?}");
    }
    let out = std::process::Command::new(kalmap_test_support::bin("kalmap"))
        .args(["eval", "--dataset", "sim:loop", "--as-published"])
        .output()
        .expect("run kalmap eval");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--as-published reads MRCLAM's files"),
        "{stderr}"
    );
}
