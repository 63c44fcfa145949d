//! MRCLAM with the barcodes hidden: the filter never sees an id, and the association is scored
//! against the barcodes it did not see.

use crate::common::{dataset6_scans_at_truth, mrclam_dir, run_mrclam};
use kalmap_cli::dataset::mrclam::{self, MrclamConfig};
use kalmap_cli::hidden_ids;
use kalmap_datasets::mrclam::FITTED_RANGE_DISTORTION;
use kalmap_ekf::{AssociationMethod, Input, Mode, UNKNOWN_ID};

fn sightings(inputs: &[Input]) -> impl Iterator<Item = u32> + '_ {
    inputs.iter().flat_map(|i| match i {
        Input::Scan { observations, .. } => observations.iter().map(|o| o.landmark_id).collect(),
        Input::Control { .. } => Vec::new(),
    })
}

#[test]
fn hidden_barcodes_reach_the_filter_as_anonymous_sightings_and_score_the_association() {
    let config = MrclamConfig::default();
    let data = mrclam::load(&mrclam_dir(6), 1, &config).expect("dataset reads");
    let hidden = hidden_ids::hide(&data.spec);
    let known: Vec<u32> = sightings(&data.spec.inputs).collect();
    assert!(known.len() > 1000 && known.iter().all(|&id| (6..=20).contains(&id)));
    assert!(sightings(&hidden.spec.inputs).all(|id| id == UNKNOWN_ID));
    assert_eq!(sightings(&hidden.spec.inputs).count(), known.len());

    let mut setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
    setup.association = Some(mrclam::association_config(AssociationMethod::Jcbb));
    let scored = hidden_ids::run(&hidden, setup).expect("runs");
    let a = scored.association;
    assert_eq!(a.method, "jcbb");
    // Every sighting after the start has exactly one fate; those the tally names are a subset.
    let named = a.true_matches
        + a.false_matches
        + a.confirmations
        + a.false_confirmations
        + a.landmarks_created
        + a.ambiguous;
    assert!(named > 0 && named <= known.len() as u64);
    assert!(a.true_matches > a.false_matches / 2, "{a:?}");
    // The map is named after the barcodes that created it: every confirmed landmark has one.
    assert_eq!(
        scored.landmarks_mapped,
        scored.run.estimator.ekf().confirmed_landmarks().count()
    );
    assert_eq!(
        a.spurious_landmarks, 0,
        "MRCLAM has no clutter: every landmark has a barcode"
    );
    assert!(scored.landmark_rmse_m.is_some_and(f64::is_finite));
}

/// Dataset1, every robot, jcbb with the barcodes hidden: the map a filter told the barcodes
/// makes, and no other. Measured: aligned RMSE 0.059 / 0.061 / 0.064 / 0.049 / 0.087 m
/// (known association 0.058 / 0.054 / 0.061 / 0.069 / 0.087 m), 15 landmarks, no duplicate,
/// precision 1.000 on every robot.
#[test]
fn dataset1_with_hidden_barcodes_maps_what_known_association_maps() {
    let config = MrclamConfig::default();
    for robot in 1..=5 {
        let known = run_mrclam(1, robot, Mode::Slam, &config, None)
            .aligned_landmark_rmse_m
            .expect("slam maps landmarks");
        let data = mrclam::load(&mrclam_dir(1), robot, &config).expect("dataset reads");
        let hidden = hidden_ids::hide(&data.spec);
        let mut setup = mrclam::setup(&data, &config, Mode::Slam, None, None);
        setup.association = Some(mrclam::association_config(AssociationMethod::Jcbb));
        let scored = hidden_ids::run(&hidden, setup).expect("runs");
        let a = &scored.association;
        let aligned = scored.alignment.as_ref().expect("a map").aligned_rmse_m;
        let what = format!(
            "robot {robot}: {} landmarks, {} duplicates, precision {:.3}, aligned {aligned:.3} m \
             (known {known:.3} m)",
            scored.landmarks_mapped, a.duplicate_landmarks, a.precision
        );
        assert_eq!(scored.landmarks_mapped, 15, "{what}");
        assert_eq!(a.duplicate_landmarks, 0, "{what}");
        assert!(a.precision >= 0.98, "{what}");
        assert!(aligned <= 1.2 * known + 0.02, "{what}");
    }
}

/// The most any scan-by-scan association can reach on MRCLAM: each scan's sightings paired
/// with the truth map's landmarks by maximum likelihood with mutual exclusion, at the true
/// pose (Vicon) and the surveyed landmark positions, with range noise growing with range
/// (s.d. 0.02 m + 0.03 × range, bearing 0.01 rad: the best of the models tried, see
/// data/README.md). The landmarks stand in clusters 0.18–0.36 m apart and the range error is
/// 0.05–0.3 m, so sightings of cluster mates along the line of sight cannot be told apart.
/// Measured precision ceiling, robots 1–5: 0.929 0.962 0.994 0.907 0.989 (kalmap jcbb: 0.47–0.73).
#[test]
fn even_the_true_pose_and_map_cannot_tell_every_sighting_apart() {
    let mut raw = MrclamConfig::default();
    raw.calibration.range_distortion = [0.0, 0.0];
    let ceilings: Vec<f64> = (1..=5)
        .map(|robot| precision_ceiling(robot, &raw, [0.02, 0.03]))
        .collect();
    // With the cameras' range distortion divided out (the default) the range error is about a
    // third (σ ≈ 0.01 m + 0.012 × range), and the ceiling rises.
    let mut corrected = raw;
    corrected.calibration.range_distortion = FITTED_RANGE_DISTORTION;
    let corrected: Vec<f64> = (1..=5)
        .map(|robot| precision_ceiling(robot, &corrected, [0.01, 0.012]))
        .collect();
    eprintln!(
        "precision ceiling per robot: {ceilings:.3?}, range distortion corrected {corrected:.3?}"
    );
    assert!(ceilings.iter().all(|&c| c > 0.85), "{ceilings:?}");
    assert!(
        ceilings.iter().any(|&c| c < 0.99),
        "the 99 % target would be reachable: {ceilings:?}"
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(&corrected) > mean(&ceilings),
        "{corrected:?} {ceilings:?}"
    );
}

/// The fraction of robot `robot`'s sightings that maximum likelihood with mutual exclusion
/// gives their own landmark, at the true pose against the true map, with range σ
/// `range_sigma[0] + range_sigma[1] × range` and bearing σ 0.01 rad.
fn precision_ceiling(robot: u32, config: &MrclamConfig, range_sigma: [f64; 2]) -> f64 {
    let (scans, map) = dataset6_scans_at_truth(robot, config);
    let landmarks: Vec<_> = map.iter().map(|l| (l.id, l.position_m)).collect();
    let (mut right, mut total) = (0usize, 0usize);
    for (pose, observations) in &scans {
        // Cost (−2 ln likelihood) of each sighting against each landmark.
        let cost: Vec<Vec<f64>> = observations
            .iter()
            .map(|o| {
                landmarks
                    .iter()
                    .map(|(_, p)| {
                        let d = p - pose.xy();
                        let range = d.norm();
                        let bearing = d[1].atan2(d[0]) - pose[2];
                        let sr = range_sigma[0] + range_sigma[1] * range;
                        let er = (o.z.range_m - range) / sr;
                        let eb = kalmap_ekf::angle::wrap_angle(o.z.bearing_rad - bearing) / 0.01;
                        er * er + eb * eb + 2.0 * sr.ln()
                    })
                    .collect()
            })
            .collect();
        let best = best_exclusive_assignment(&cost);
        for (o, &j) in observations.iter().zip(&best) {
            total += 1;
            right += usize::from(landmarks[j].0 == o.landmark_id);
        }
    }
    right as f64 / total as f64
}

/// The assignment of rows to distinct columns with the least total cost, searched over each
/// row's four cheapest columns (a scan has at most a handful of sightings).
fn best_exclusive_assignment(cost: &[Vec<f64>]) -> Vec<usize> {
    let options: Vec<Vec<usize>> = cost
        .iter()
        .map(|row| {
            let mut idx: Vec<usize> = (0..row.len()).collect();
            idx.sort_by(|&a, &b| row[a].total_cmp(&row[b]));
            idx.truncate(4);
            idx
        })
        .collect();
    let mut best = (f64::INFINITY, Vec::new());
    let mut current = Vec::new();
    search(cost, &options, &mut current, 0.0, &mut best);
    best.1
}

fn search(
    cost: &[Vec<f64>],
    options: &[Vec<usize>],
    current: &mut Vec<usize>,
    sum: f64,
    best: &mut (f64, Vec<usize>),
) {
    let row = current.len();
    if row == cost.len() {
        if sum < best.0 {
            *best = (sum, current.clone());
        }
        return;
    }
    for &j in &options[row] {
        if !current.contains(&j) {
            current.push(j);
            search(cost, options, current, sum + cost[row][j], best);
            current.pop();
        }
    }
}
