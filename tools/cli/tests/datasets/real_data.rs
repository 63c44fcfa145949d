//! Behaviour on the real data in `data/`: reader counts and accuracy bounds measured with
//! margin (measured values in the comments; bounds are not the targets, they guard regressions).

use crate::common::{mrclam_dir, run_mrclam};
use kalmap_cli::dataset::mrclam::MrclamConfig;
use kalmap_datasets::mrclam::{Calibration, read_robot};
use kalmap_ekf::Mode;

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
fn dataset6_localization_and_prior_slam_stay_accurate() {
    // Measured with the defaults: localization 0.163 0.167 0.119 0.205 0.117 m,
    // prior-slam (6, 9, 12, 15) 0.172 0.174 0.115 0.225 0.122 m.
    let config = MrclamConfig::default();
    for robot in 1..=5 {
        let loc = run_mrclam(6, robot, Mode::Localization, &config, None);
        assert!(
            loc.core.position_rmse_m < 0.25,
            "robot {robot}: {}",
            loc.core.position_rmse_m
        );
        let prior = run_mrclam(6, robot, Mode::PriorSlam, &config, Some(&[6, 9, 12, 15]));
        assert!(
            prior.core.position_rmse_m < 0.3,
            "robot {robot}: {}",
            prior.core.position_rmse_m
        );
        assert!(prior.scored_steps > 45_000);
    }
}

#[test]
fn dataset9_slam_map_is_good_after_rigid_alignment() {
    // Measured: aligned landmark RMSE 0.113 0.037 0.094 0.116 0.100 m (target ≤ 0.2 m).
    let config = MrclamConfig::default();
    for robot in 1..=5 {
        let r = run_mrclam(9, robot, Mode::Slam, &config, None);
        let aligned = r.aligned_landmark_rmse_m.expect("slam maps landmarks");
        assert!(aligned < 0.2, "robot {robot}: {aligned}");
        assert!(
            r.core.position_rmse_m.is_nan(),
            "no robot ground truth in Dataset9"
        );
    }
}

#[test]
#[ignore = "open: robot 4 sees fewer than 3 landmarks in its first 30 s (robots 1-3: 0.08-0.37 m, 0.06-0.12 rad)"]
fn global_initialisation_finds_the_ground_truth_start_on_dataset6() {
    let config = MrclamConfig::default();
    let mut errors = Vec::new();
    for robot in 1..=5 {
        let data =
            kalmap_cli::dataset::mrclam::load(&mrclam_dir(6), robot, &config).expect("reads");
        let start = data.spec.inputs[0].stamp_ns();
        let truth = data
            .spec
            .truth
            .as_ref()
            .and_then(|t| t.at(start))
            .expect("truth at start");
        let found = kalmap_cli::dataset::mrclam::global_start(&data, &data.run.landmarks)
            .expect("enough landmarks seen within 30 s");
        let position_error = (found.fixed_rows::<2>(0) - truth.fixed_rows::<2>(0)).norm();
        let heading_error = kalmap_ekf::angle::wrap_angle(found[2] - truth[2]).abs();
        println!("robot {robot}: global init error {position_error:.3} m {heading_error:.3} rad");
        errors.push((robot, position_error, heading_error));
    }
    for (robot, position_error, heading_error) in errors {
        assert!(
            position_error < 0.5 && heading_error < 0.15,
            "robot {robot}"
        );
    }
}

#[test]
#[ignore = "open: Dataset1 robot 1 rejects 70 % of its sightings (wrong start or the 11/17 erratum)"]
fn localization_without_ground_truth_starts_from_the_first_sightings() {
    // Datasets 1 and 9: the start is found from the map; the run then keeps almost every
    // sighting inside the gate (a wrong start would reject most of them).
    let config = MrclamConfig::default();
    for n in [1, 9] {
        for robot in 1..=5 {
            let r = run_mrclam(n, robot, Mode::Localization, &config, None);
            let used = r.core.observations_used as f64;
            let rejected = r.core.observations_rejected as f64;
            println!(
                "Dataset{n} robot {robot}: used {used} rejected {rejected} NIS {:.2}",
                r.core.nis_mean
            );
            assert!(
                rejected / (used + rejected) < 0.05,
                "Dataset{n} robot {robot}"
            );
        }
    }
}
