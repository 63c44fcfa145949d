//! `kalmap eval --dataset mcap:FILE.mcap`: the filter re-run offline over a recording's raw
//! inputs (`/kalmap/odometry`, `/kalmap/scan`), set up from its `kalmap.run` metadata
//! (`dataset`, `seed`, `robot`) and the mode and association of its first estimate.
//!
//! The inputs are taken in the order the estimator process releases them (stamp, odometry
//! before scan, seq) and converted as it converts them; an estimate is taken after every scan,
//! and an empty scan leaves the filter as it is, as in the process. So a recording of a run
//! that lost nothing and switched no mode is reproduced bit for bit.

use kalmap_ekf::{AssociationMethod, Estimator, Input, Mode};
use kalmap_protocol::{Association, Odometry, Scan, estimate_flags};
use kalmap_run_setup::ConfigSource;
use kalmap_run_setup::filter_source::{FilterSource, FilterSourceError};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error(transparent)]
    Read(#[from] kalmap_recording::ReadError),
    #[error("decoding a {topic} message: {reason}")]
    Decode {
        topic: &'static str,
        reason: serde_json::Error,
    },
    #[error("the recording has no `kalmap.run` metadata naming its dataset")]
    NoDataset,
    #[error("metadata {key} = {value:?} is not a number")]
    BadMetadata { key: &'static str, value: String },
    #[error("the recording has no estimate to take the mode and association from")]
    NoEstimate,
    #[error("the first recorded estimate {0}")]
    Unsupported(String),
    #[error(transparent)]
    Source(#[from] FilterSourceError),
}

/// The pose part of a recorded estimate (the whole message is 112 KiB; this is what is
/// compared).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct RecordedPose {
    pub stamp_ns: u64,
    pub seq: u64,
    pub mode: u32,
    pub association: u32,
    pub flags: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub pose_cov: [f64; 9],
    /// The estimator's count of inputs it lost or dropped so far.
    #[serde(default)]
    pub inputs_dropped: u64,
}

/// A recorded run, read back.
#[derive(Debug, Clone)]
pub struct RecordedRun {
    pub dataset: String,
    pub seed: u64,
    pub robot: u32,
    pub odometry: Vec<Odometry>,
    pub scans: Vec<Scan>,
    pub estimates: Vec<RecordedPose>,
    pub truth: Vec<(u64, Vector3<f64>)>,
    /// The `--dataset-config` file the group ran with, as the logger recorded it.
    pub dataset_config: Option<String>,
}

fn decode<T: serde::de::DeserializeOwned>(
    m: &kalmap_recording::Recorded,
    topic: &'static str,
) -> Result<T, McapError> {
    m.decode()
        .map_err(|reason| McapError::Decode { topic, reason })
}

fn number(
    meta: Option<&std::collections::BTreeMap<String, String>>,
    key: &'static str,
    default: u64,
) -> Result<u64, McapError> {
    match meta.and_then(|m| m.get(key)) {
        None => Ok(default),
        Some(v) => v.parse().map_err(|_| McapError::BadMetadata {
            key,
            value: v.clone(),
        }),
    }
}

/// Reads the inputs, estimates and ground truth of a recording, one message at a time (the
/// recording's JSON is never held whole: Victoria Park's has ~7 000 maps of hundreds of
/// landmarks).
pub fn read(path: &Path) -> Result<RecordedRun, McapError> {
    read_visiting(path, |_| {})
}

/// The topics [`read`] takes a run from.
const RUN_TOPICS: [&str; 4] = [
    "/kalmap/odometry",
    "/kalmap/scan",
    "/kalmap/estimate",
    "/kalmap/ground_truth",
];

/// [`read`], showing each of its messages to `also` first (to take more from the same pass).
pub fn read_visiting(
    path: &Path,
    mut also: impl FnMut(&kalmap_recording::Recorded),
) -> Result<RecordedRun, McapError> {
    let mut odometry = Vec::new();
    let mut scans = Vec::new();
    let mut estimates = Vec::new();
    let mut truth = Vec::new();
    let info = kalmap_recording::visit_topics(path, &RUN_TOPICS, |m| {
        also(&m);
        match m.topic.as_str() {
            "/kalmap/odometry" => odometry.push(decode(&m, "/kalmap/odometry")?),
            "/kalmap/scan" => scans.push(decode(&m, "/kalmap/scan")?),
            "/kalmap/estimate" => estimates.push(decode(&m, "/kalmap/estimate")?),
            "/kalmap/ground_truth" => {
                let g: kalmap_protocol::GroundTruth = decode(&m, "/kalmap/ground_truth")?;
                truth.push((g.stamp_ns, Vector3::new(g.x_m, g.y_m, g.theta_rad)));
            }
            _ => {}
        }
        Ok::<(), McapError>(())
    })?;
    let meta = info.metadata.get(kalmap_recording::recorder::RUN_METADATA);
    let dataset = meta
        .and_then(|m| m.get("dataset"))
        .cloned()
        .ok_or(McapError::NoDataset)?;
    Ok(RecordedRun {
        seed: number(meta, "seed", 1)?,
        robot: u32::try_from(number(meta, "robot", 1)?).unwrap_or(u32::MAX),
        dataset,
        odometry,
        scans,
        estimates,
        truth,
        dataset_config: meta
            .and_then(|m| m.get(kalmap_recording::recorder::DATASET_CONFIG_KEY))
            .cloned(),
    })
}

/// The estimator's inputs in its release order, converted as the process converts them.
pub fn inputs(run: &RecordedRun, association: AssociationMethod) -> Vec<Input> {
    // (stamp, stream: odometry 0 / scan 1, seq), as the process's reorder buffer orders them.
    let mut keyed: Vec<((u64, u8, u64), Input)> = Vec::new();
    for o in &run.odometry {
        // Each message by its own control kind: a recording holds the one the group ran.
        let Ok(kind) = o.control_kind() else {
            continue;
        };
        if let Ok(input) = kalmap_wire::input::odometry_input(o, kind) {
            keyed.push(((o.stamp_ns, 0, o.seq), input));
        }
    }
    let associates = association != AssociationMethod::Known;
    for s in &run.scans {
        let observations = s
            .observations
            .iter()
            .filter(|o| o.has_id() || associates)
            .filter_map(|o| kalmap_wire::input::observation(o, f64::INFINITY).ok())
            .collect();
        let input = Input::Scan {
            stamp_ns: s.stamp_ns,
            observations,
        };
        keyed.push(((s.stamp_ns, 1, s.seq), input));
    }
    keyed.sort_by_key(|(k, _)| *k);
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// One re-computed estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reestimate {
    pub stamp_ns: u64,
    pub pose: Vector3<f64>,
    pub pose_cov: Matrix3<f64>,
}

impl Reestimate {
    /// Pose and covariance equal `recorded` bit for bit.
    pub fn equals_bitwise(&self, recorded: &RecordedPose) -> bool {
        let pose = [recorded.x_m, recorded.y_m, recorded.theta_rad];
        self.stamp_ns == recorded.stamp_ns
            && (0..3).all(|i| self.pose[i].to_bits() == pose[i].to_bits())
            && (0..9)
                .all(|k| self.pose_cov[(k / 3, k % 3)].to_bits() == recorded.pose_cov[k].to_bits())
    }
}

/// The mode and association of the recorded run, from its first estimate.
fn recorded_setup(run: &RecordedRun) -> Result<(Mode, AssociationMethod), McapError> {
    let first = run.estimates.first().ok_or(McapError::NoEstimate)?;
    if first.flags & estimate_flags::JOINED_LATE != 0 {
        return Err(McapError::Unsupported(
            "is from an estimator that joined late (its start is not in the recording)".into(),
        ));
    }
    let mode = kalmap_protocol::EstimatorMode::try_from(first.mode)
        .map(kalmap_wire::ekf_mode)
        .map_err(|e| McapError::Unsupported(e.to_string()))?;
    // An estimate names a method, never `keep`; a `keep` reads as `known`.
    let association = Association::try_from(first.association)
        .map(|a| kalmap_wire::ekf_association(a).unwrap_or(AssociationMethod::Known))
        .map_err(|e| McapError::Unsupported(e.to_string()))?;
    Ok((mode, association))
}

/// The dataset configuration a recording re-estimates with: `dataset_config` if the caller
/// gives one (`--dataset-config`), else the one the logger recorded, else the defaults.
pub fn config_source(run: &RecordedRun, dataset_config: Option<&Path>) -> ConfigSource {
    match (dataset_config, &run.dataset_config) {
        (Some(path), _) => ConfigSource::File(path.to_path_buf()),
        (None, Some(text)) => ConfigSource::Recorded {
            label: format!(
                "the recording's {}",
                kalmap_recording::recorder::DATASET_CONFIG_KEY
            ),
            text: text.clone(),
        },
        (None, None) => ConfigSource::Defaults,
    }
}

/// Re-runs the filter over the recorded inputs: the estimate after every scan, and the final
/// filter.
pub fn reestimate(
    run: &RecordedRun,
    linearisation: Option<kalmap_ekf::Linearisation>,
    covariance: Option<kalmap_ekf::CovarianceForm>,
    dataset_config: Option<&Path>,
) -> Result<(Vec<Reestimate>, Estimator), McapError> {
    let (mode, association) = recorded_setup(run)?;
    // The recording does not say which linearisation or covariance form the group ran: the
    // world's defaults unless the caller says (`kalmap eval --linearisation`, `--covariance`).
    let config = config_source(run, dataset_config);
    let mut source = FilterSource::open(&run.dataset, run.robot, run.seed, linearisation, config)?;
    if let Some(form) = covariance {
        source.set_covariance(form);
    }
    let mut estimator = source.initial(mode, association)?;
    // What the robot sent before the run's start (a dataset run starts when the first command
    // takes effect) the estimator dropped unseen, clock scans included.
    let start_ns = estimator.last_stamp_ns().unwrap_or(0);
    let inputs = inputs(run, association);
    if let Some(control) = super::control_in_force(&inputs, start_ns) {
        estimator.set_control(control);
    }
    let mut out = Vec::with_capacity(run.estimates.len());
    for input in inputs.into_iter().filter(|i| i.stamp_ns() >= start_ns) {
        let clock_only =
            matches!(&input, Input::Scan { observations, .. } if observations.is_empty());
        if !clock_only && estimator.process(&input).is_err() {
            continue; // the process drops it too
        }
        if matches!(input, Input::Scan { .. }) {
            let state = estimator.ekf().state();
            out.push(Reestimate {
                stamp_ns: estimator.last_stamp_ns().unwrap_or(0),
                pose: state.pose(),
                pose_cov: state.pose_cov(),
            });
        }
    }
    Ok((out, estimator))
}
