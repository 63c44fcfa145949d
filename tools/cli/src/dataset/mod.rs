//! `kalmap eval` on recorded datasets: the same [`Estimator`] pipeline as the simulator path,
//! fed by `kalmap-datasets`, scored against the dataset's ground truth.
//!
//! Scoring: the estimate is recorded at every *record stamp* (for MRCLAM every distinct
//! odometry stamp, after every input up to that stamp) and compared with the ground truth
//! interpolated at that stamp, over the stamps inside the ground-truth span. The frame is the
//! dataset's world frame, fixed by the initial pose; nothing is aligned or fitted, except
//! `aligned_landmark_rmse_m`, which is the map error after a rigid 2-D alignment.

pub mod align;
pub mod mcap;
pub mod report;

// The setup lives in `kalmap-datasets`, shared with the process group.
pub use kalmap_run_setup::{
    DatasetSpec, RunError, RunSetup, control_in_force, global_init, initial_estimator, mrclam,
    victoria_park,
};

use kalmap_ekf::{Estimator, Fate, Input};
use nalgebra::{Matrix3, Vector3};
use std::time::Instant;

pub use report::DatasetReport;

/// The estimate at one record stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseRecord {
    pub stamp_ns: u64,
    pub pose: Vector3<f64>,
    pub pose_cov: Matrix3<f64>,
}

/// A finished dataset run.
pub struct DatasetRun {
    pub records: Vec<PoseRecord>,
    pub estimator: Estimator,
    pub wall_s: f64,
}

impl DatasetRun {
    /// TUM trajectory, one pose per record stamp.
    pub fn trajectory_tum(&self) -> String {
        crate::tum::trajectory(self.records.iter().map(|r| (r.stamp_ns, &r.pose)))
    }

    /// The largest distance between this run's positions and `other`'s, record by record (two
    /// runs of one dataset: the same records).
    pub fn largest_position_difference_m(&self, other: &DatasetRun) -> f64 {
        self.records
            .iter()
            .zip(&other.records)
            .map(|(a, b)| (a.pose.fixed_rows::<2>(0) - b.pose.fixed_rows::<2>(0)).norm())
            .fold(0.0, f64::max)
    }
}

/// Runs every input through the estimator, recording the estimate at the record stamps.
/// Inputs before the start stamp are skipped (the initial pose holds from there).
pub fn run(spec: &DatasetSpec, setup: RunSetup) -> Result<DatasetRun, RunError> {
    run_with(spec, setup, |_, _, _| {})
}

/// An injected fault: `after_s` of sim time into the run, the filter's pose estimate is moved
/// by `offset` (x_m, y_m, θ_rad in the map frame) with its covariance left as it is: a
/// kidnapped robot, or a filter that fused something badly wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kidnap {
    pub after_s: f64,
    pub offset: nalgebra::Vector3<f64>,
}

impl std::str::FromStr for Kidnap {
    type Err = String;

    /// `AFTER_S,DX_M,DY_M,DTHETA_RAD`.
    fn from_str(text: &str) -> Result<Self, String> {
        let values: Option<Vec<f64>> = text.split(',').map(|v| v.trim().parse().ok()).collect();
        match values.as_deref() {
            Some(&[after_s, dx, dy, dtheta])
                if after_s >= 0.0 && [dx, dy, dtheta].iter().all(|v| v.is_finite()) =>
            {
                Ok(Self {
                    after_s,
                    offset: nalgebra::Vector3::new(dx, dy, dtheta),
                })
            }
            _ => Err(format!(
                "{text:?}: expected AFTER_S,DX_M,DY_M,DTHETA_RAD (four numbers, AFTER_S >= 0)"
            )),
        }
    }
}

/// [`run`], calling `after_input(index into spec.inputs, fates, estimator)` after each input.
pub fn run_with(
    spec: &DatasetSpec,
    setup: RunSetup,
    after_input: impl FnMut(usize, &[Fate], &Estimator),
) -> Result<DatasetRun, RunError> {
    run_with_kidnap(spec, setup, None, after_input)
}

/// [`run_with`], with the filter kidnapped as `kidnap` says.
pub fn run_with_kidnap(
    spec: &DatasetSpec,
    setup: RunSetup,
    mut kidnap: Option<Kidnap>,
    mut after_input: impl FnMut(usize, &[Fate], &Estimator),
) -> Result<DatasetRun, RunError> {
    let started = Instant::now();
    let start_ns = setup.start_stamp_ns;
    let mut estimator = initial_estimator(setup)?;
    if let Some(control) = control_in_force(&spec.inputs, start_ns) {
        estimator.set_control(control);
    }
    let mut records = Vec::with_capacity(spec.record_stamps_ns.len());
    let mut next_record = spec.record_stamps_ns.partition_point(|&s| s < start_ns);
    let inputs: Vec<(usize, &Input)> = spec
        .inputs
        .iter()
        .enumerate()
        .filter(|(_, i)| i.stamp_ns() >= start_ns)
        .collect();
    for (k, (index, input)) in inputs.iter().enumerate() {
        if let Some(fault) = kidnap
            && input.stamp_ns().saturating_sub(start_ns) as f64 * 1e-9 >= fault.after_s
        {
            estimator.ekf_mut().displace_pose(fault.offset);
            kidnap = None;
        }
        let fates = estimator.process(input)?;
        after_input(*index, &fates, &estimator);
        let stamp = input.stamp_ns();
        let last_at_stamp = inputs.get(k + 1).is_none_or(|(_, n)| n.stamp_ns() > stamp);
        if !last_at_stamp {
            continue;
        }
        while next_record < spec.record_stamps_ns.len()
            && spec.record_stamps_ns[next_record] <= stamp
        {
            // Record stamps are input stamps, so the state is exactly at the record stamp.
            let state = estimator.ekf().state();
            records.push(PoseRecord {
                stamp_ns: spec.record_stamps_ns[next_record],
                pose: state.pose(),
                pose_cov: state.pose_cov(),
            });
            next_record += 1;
        }
    }
    Ok(DatasetRun {
        records,
        estimator,
        wall_s: started.elapsed().as_secs_f64(),
    })
}
