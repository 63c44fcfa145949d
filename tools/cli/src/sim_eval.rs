//! A run over a simulated scenario: the filter in-process over the scenario's inputs, scored
//! against its truth (what `kalmap eval --dataset sim:…` reports, and the claims tests run).

use crate::sim_inputs::{SimInputs, TickInputs};
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::map::LandmarkMap;
use kalmap_ekf::{AssociationConfig, Estimator, HealthTime, Mode};
use kalmap_ekf::{AssociationReport, AssociationTally};
use kalmap_sim::{Scenario, World};
use nalgebra::{Matrix3, Vector3};
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    pub scenario: Scenario,
    pub mode: Mode,
    pub seed: u64,
    /// Priors for prior-slam (default: the scenario's).
    pub prior: Option<LandmarkMap>,
    /// The map for localization (default: the scenario's known map).
    pub map: Option<LandmarkMap>,
    /// Data association (default: known ids).
    pub association: AssociationConfig,
}

/// The estimate after every input of one tick, beside the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    pub stamp_ns: u64,
    pub truth: Vector3<f64>,
    pub pose: Vector3<f64>,
    pub pose_cov: Matrix3<f64>,
}

impl StepRecord {
    pub fn position_error_m(&self) -> f64 {
        (self.pose.fixed_rows::<2>(0) - self.truth.fixed_rows::<2>(0)).norm()
    }

    pub fn heading_error_rad(&self) -> f64 {
        wrap_angle(self.pose[2] - self.truth[2])
    }

    /// Pose NEES `eᵀ P⁻¹ e` (3 degrees of freedom).
    pub fn nees(&self) -> f64 {
        crate::nees::pose_nees(&self.pose, &self.truth, &self.pose_cov).unwrap_or(f64::INFINITY)
    }
}

/// The JSON report of `kalmap eval` (keys are a stable interface).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    pub position_rmse_m: f64,
    pub heading_rmse_rad: f64,
    pub final_position_error_m: f64,
    pub landmark_rmse_m: Option<f64>,
    pub landmarks_mapped: usize,
    pub nees_mean: f64,
    pub nis_mean: f64,
    pub observations_used: u64,
    pub observations_rejected: u64,
    pub steps: usize,
    pub wall_s: f64,
    /// Re-localizations after the filter was lost (see `kalmap_ekf::recovery`).
    pub recoveries: u64,
    /// Sim time spent ok / degraded / lost: a divergence shows without ground truth.
    pub health_time: HealthTime,
    /// Association scored against the truth (simulation), where the data has it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub association: Option<AssociationReport>,
}

/// A finished run: the report, every step, and the final filter.
pub struct EvalRun {
    pub report: EvalReport,
    pub steps: Vec<StepRecord>,
    pub estimator: Estimator,
    pub world: World,
}

impl EvalRun {
    /// The trajectory in TUM format, one pose per tick.
    pub fn trajectory_tum(&self) -> String {
        crate::tum::trajectory(self.steps.iter().map(|s| (s.stamp_ns, &s.pose)))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Scenario(#[from] kalmap_sim::ScenarioError),
    #[error(transparent)]
    Setup(#[from] kalmap_sim::SetupError),
}

/// A filter set up for the scenario and mode, before any input.
pub fn initial_estimator(options: &EvalOptions) -> Result<Estimator, EvalError> {
    let ekf = options.scenario.filter_for(
        options.mode,
        options.seed,
        options.association,
        options.map.as_ref(),
        options.prior.as_ref(),
    )?;
    Ok(Estimator::new(ekf))
}

/// When a tick hook is called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickPhase {
    /// Before the tick's inputs are processed.
    Before,
    /// After all of them.
    After,
}

/// Runs the whole scenario; `hook` sees the estimator before and after every tick (tests use
/// it to look inside the filter at particular moments).
pub fn run_with(
    options: &EvalOptions,
    mut hook: impl FnMut(TickPhase, &TickInputs, &Estimator),
) -> Result<EvalRun, EvalError> {
    let started = Instant::now();
    let world = options.scenario.world()?;
    let mut estimator = initial_estimator(options)?;
    let mut steps = Vec::new();
    let mut tally = AssociationTally::default();
    for tick in SimInputs::new(&options.scenario, options.seed)? {
        hook(TickPhase::Before, &tick, &estimator);
        for input in &tick.inputs {
            // Simulated inputs are in stamp order by construction, so none is refused.
            if let Ok(fates) = estimator.process(input)
                && matches!(input, kalmap_ekf::Input::Scan { .. })
            {
                tally.observe(&fates, &tick.scan_truth, estimator.ekf());
            }
        }
        hook(TickPhase::After, &tick, &estimator);
        let state = estimator.ekf().state();
        steps.push(StepRecord {
            stamp_ns: tick.stamp_ns,
            truth: tick.truth,
            pose: state.pose(),
            pose_cov: state.pose_cov(),
        });
    }
    let report = score(
        &steps,
        &estimator,
        &world,
        started.elapsed().as_secs_f64(),
        &tally,
    );
    Ok(EvalRun {
        report,
        steps,
        estimator,
        world,
    })
}

/// Runs the whole scenario.
pub fn run(options: &EvalOptions) -> Result<EvalRun, EvalError> {
    run_with(options, |_, _, _| {})
}

/// Root mean square landmark position error over the mapped landmarks that exist in `world`.
pub fn landmark_rmse(map: &LandmarkMap, world: &World) -> Option<f64> {
    let errors: Vec<f64> = map
        .iter()
        .filter_map(|l| {
            world
                .position(l.id)
                .map(|t| (l.position_m - t).norm_squared())
        })
        .collect();
    if errors.is_empty() {
        None
    } else {
        Some((errors.iter().sum::<f64>() / errors.len() as f64).sqrt())
    }
}

fn score(
    steps: &[StepRecord],
    estimator: &Estimator,
    world: &World,
    wall_s: f64,
    tally: &AssociationTally,
) -> EvalReport {
    let n = steps.len().max(1) as f64;
    let ekf = estimator.ekf();
    let c = ekf.counters();
    let slam = ekf.mode() != Mode::Localization;
    let map = ekf.current_map();
    EvalReport {
        position_rmse_m: (steps
            .iter()
            .map(|s| s.position_error_m().powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        heading_rmse_rad: (steps
            .iter()
            .map(|s| s.heading_error_rad().powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        final_position_error_m: steps.last().map_or(0.0, |s| s.position_error_m()),
        landmark_rmse_m: if slam {
            landmark_rmse(&map, world)
        } else {
            None
        },
        landmarks_mapped: if slam {
            ekf.confirmed_landmarks().count()
        } else {
            0
        },
        nees_mean: steps.iter().map(|s| s.nees()).sum::<f64>() / n,
        nis_mean: if c.observations_used > 0 {
            c.nis_sum / c.observations_used as f64
        } else {
            0.0
        },
        observations_used: c.observations_used,
        observations_rejected: c.observations_rejected,
        steps: steps.len(),
        wall_s,
        recoveries: estimator.recoveries(),
        health_time: estimator.health_time(),
        association: Some(tally.report(ekf)),
    }
}
