//! `kalmap eval --figure-out` on datasets: the run drawn like `kalmap plot` draws a recording.

use crate::commands::plot::data::{Estimate, Landmark, RunData, Truth};
use crate::commands::plot::trajectory;
use anyhow::{Context, Result};
use kalmap_cli::dataset::{DatasetRun, DatasetSpec};
use std::path::Path;

/// At most this many poses are drawn (the path stays a readable SVG).
const MAX_POSES: usize = 5000;

/// nalgebra is column-major; the figure wants row-major like the messages.
fn row_major_2(m: &nalgebra::Matrix2<f64>) -> [f64; 4] {
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
}

pub fn draw(spec: &DatasetSpec, run: &DatasetRun, out: &Path, title: &str) -> Result<()> {
    let every = run.records.len().div_ceil(MAX_POSES).max(1);
    let mut estimates: Vec<Estimate> = run
        .records
        .iter()
        .step_by(every)
        .map(|r| {
            let c = &r.pose_cov;
            Estimate {
                stamp_ns: r.stamp_ns,
                mode: 0,
                x_m: r.pose[0],
                y_m: r.pose[1],
                theta_rad: r.pose[2],
                pose_cov: [
                    c[(0, 0)],
                    c[(0, 1)],
                    c[(0, 2)],
                    c[(1, 0)],
                    c[(1, 1)],
                    c[(1, 2)],
                    c[(2, 0)],
                    c[(2, 1)],
                    c[(2, 2)],
                ],
                landmarks: Default::default(),
            }
        })
        .collect();
    if let Some(last) = estimates.last_mut() {
        let map = run.estimator.ekf().current_map();
        let landmarks = map.iter().map(|l| Landmark {
            x_m: l.position_m[0],
            y_m: l.position_m[1],
            cov_m2: row_major_2(&l.cov_m2),
        });
        last.landmarks = std::sync::Arc::new(landmarks.collect());
    }
    let (truth, truth_label) = match &spec.truth {
        Some(track) => (
            run.records
                .iter()
                .step_by(every)
                .filter_map(|r| {
                    track.at(r.stamp_ns).map(|t| Truth {
                        stamp_ns: r.stamp_ns,
                        x_m: t[0],
                        y_m: t[1],
                        theta_rad: t[2],
                    })
                })
                .collect(),
            None,
        ),
        None => (
            spec.gps
                .iter()
                .map(|(stamp_ns, p)| Truth {
                    stamp_ns: *stamp_ns,
                    x_m: p[0],
                    y_m: p[1],
                    theta_rad: f64::NAN,
                })
                .collect(),
            Some("GPS".to_owned()),
        ),
    };
    let data = RunData {
        truth,
        estimates,
        inputs: Vec::new(),
        true_landmarks: spec
            .landmark_truth
            .iter()
            .flat_map(|m| m.iter().map(|l| [l.position_m[0], l.position_m[1]]))
            .collect(),
        dataset: None,
        seed: None,
        truth_label,
    };
    // Robot ellipses about 40 times along the path.
    let ellipse_every = (data.estimates.len() / 40).max(1);
    trajectory::draw(&data, out, ellipse_every, title)
        .with_context(|| format!("drawing {}", out.display()))
}
