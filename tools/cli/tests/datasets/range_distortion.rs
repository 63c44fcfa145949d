//! The MRCLAM cameras' radial range distortion: at the Vicon poses of Dataset6, the fitted
//! correction (`FITTED_RANGE_DISTORTION`) explains most of the range error.

use crate::common::dataset6_scans_at_truth;
use kalmap_cli::dataset::mrclam::MrclamConfig;
use kalmap_datasets::mrclam::FITTED_RANGE_DISTORTION;
use kalmap_ekf::angle::wrap_angle;

/// Relative range errors (reported / true − 1) of every landmark sighting of every robot at
/// its ground-truth pose, gross outliers (bearing off by > 0.2 rad or range by > 1 m) left out,
/// with the sighting's bearing.
fn relative_range_errors(config: &MrclamConfig) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for robot in 1..=5 {
        let (scans, landmarks) = dataset6_scans_at_truth(robot, config);
        for (pose, observations) in &scans {
            for o in observations {
                let Some(landmark) = landmarks.get(o.landmark_id) else {
                    continue;
                };
                let d = landmark.position_m - pose.xy();
                let range_m = d.norm();
                let bearing_error = wrap_angle(o.z.bearing_rad - (d.y.atan2(d.x) - pose[2]));
                if bearing_error.abs() < 0.2 && (o.z.range_m - range_m).abs() < 1.0 {
                    out.push((o.z.range_m / range_m - 1.0, o.z.bearing_rad));
                }
            }
        }
    }
    out
}

fn sigma(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[test]
fn the_fitted_range_distortion_removes_most_of_dataset6s_range_error() {
    let corrected = MrclamConfig::default();
    assert_eq!(
        corrected.calibration.range_distortion, FITTED_RANGE_DISTORTION,
        "on by default"
    );
    let mut raw = corrected;
    raw.calibration.range_distortion = [0.0, 0.0];

    let before = relative_range_errors(&raw);
    let after = relative_range_errors(&corrected);
    assert!(before.len() > 15_000, "{} sightings", before.len());
    let (_, raw_sigma) = sigma(before.iter().map(|e| e.0));
    let (after_mean, after_sigma) = sigma(after.iter().map(|e| e.0));
    // Uncorrected, the error depends on where the landmark is in the image: long ahead, short
    // at the edges.
    let ahead = sigma(before.iter().filter(|e| e.1.abs() < 0.1).map(|e| e.0)).0;
    let edges = sigma(before.iter().filter(|e| e.1.abs() > 0.4).map(|e| e.0)).0;
    println!(
        "relative range error σ {raw_sigma:.4} raw ({ahead:+.3} ahead, {edges:+.3} at the edges), \
         {after_sigma:.4} corrected (mean {after_mean:+.4}), {} sightings",
        before.len()
    );
    assert!(ahead > 0.02 && edges < -0.05, "{ahead} {edges}");
    assert!(raw_sigma > 0.04, "{raw_sigma}");
    assert!(after_sigma < 0.016, "{after_sigma}");
    assert!(after_mean.abs() < 0.005, "{after_mean}");
}
