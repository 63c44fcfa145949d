//! Visualization channels derived from the raw topics, with Foxglove's well-known schemas:
//! open a recording in Foxglove or Lichtblick, pick the 3D panel, and the robot, its 95 %
//! ellipse, the landmarks with theirs, the true landmarks and both paths are there.
//!
//! * [`topics`]: channels, schema names and the vendored JSON Schemas.
//! * [`foxglove`]: the message structs.
//! * [`scene`]: the `SceneUpdate` entities.
//!
//! Rates (sim time): `/tf` and the pose on every estimate and ground truth; the map scene at
//! most every [`VizConfig::scene_period_ns`]; each path at most every
//! [`VizConfig::path_period_ns`], its poses [`VizConfig::path_step_m`] apart. A scene holds
//! every landmark and a path message the whole path, so big maps and long paths are sent less
//! often: at most every [`VizConfig::scene_ns_per_landmark`] per landmark and
//! [`VizConfig::path_ns_per_pose`] per pose. That bounds the landmarks and poses written per
//! sim second, so the file grows linearly with the run rather than with the map's size or
//! quadratically with the path's length (Victoria Park's 512 landmarks: a scene every 5 s).

pub mod foxglove;
pub mod scene;
pub mod topics;

use std::collections::BTreeSet;

use kalmap_protocol::{Estimate, GroundTruth, estimate_flags};
use serde::Serialize;

use foxglove::{
    DELETE_MATCHING_ID, FrameTransform, FrameTransforms, Pose, PoseInFrame, PosesInFrame,
    Quaternion, SceneEntityDeletion, SceneUpdate, Time, Vector3,
};
use topics::VizTopic;

pub const MAP_FRAME: &str = "map";
pub const ESTIMATE_FRAME: &str = "base_link";
pub const TRUTH_FRAME: &str = "base_link_truth";

/// How often the derived channels are written, and the world's true landmarks.
#[derive(Debug, Clone, PartialEq)]
pub struct VizConfig {
    pub scene_period_ns: u64,
    /// A scene of n landmarks comes at least n times this after the last one.
    pub scene_ns_per_landmark: u64,
    pub path_period_ns: u64,
    /// A path of n poses comes at least n times this after the last one.
    pub path_ns_per_pose: u64,
    pub path_step_m: f64,
    /// How often the (static) true landmarks are repeated, so a viewer that seeks finds them.
    pub truth_period_ns: u64,
    /// `(id, [x_m, y_m])` of the true landmarks; empty when the world is unknown.
    pub truth_landmarks: Vec<(u32, [f64; 2])>,
}

impl Default for VizConfig {
    fn default() -> Self {
        Self {
            scene_period_ns: 200_000_000,
            scene_ns_per_landmark: 10_000_000,
            path_period_ns: 1_000_000_000,
            path_ns_per_pose: 2_000_000,
            path_step_m: 0.25,
            truth_period_ns: 5_000_000_000,
            truth_landmarks: Vec::new(),
        }
    }
}

/// One derived message, serialized.
#[derive(Debug, Clone, PartialEq)]
pub struct VizMessage {
    pub topic: VizTopic,
    pub stamp_ns: u64,
    pub json: Vec<u8>,
}

/// A message-rate limiter on sim time.
#[derive(Debug, Clone, Default)]
struct Due(Option<u64>);

impl Due {
    /// Whether `stamp_ns` is due; if so the next one is `period_ns` later.
    fn take(&mut self, stamp_ns: u64, period_ns: u64) -> bool {
        if self.0.is_some_and(|due| stamp_ns < due) {
            return false;
        }
        self.0 = Some(stamp_ns.saturating_add(period_ns));
        true
    }
}

/// A decimated path.
#[derive(Debug, Clone, Default)]
struct Track {
    poses: Vec<Pose>,
    last_m: Option<[f64; 2]>,
    due: Due,
}

impl Track {
    fn push(&mut self, x_m: f64, y_m: f64, theta_rad: f64, step_m: f64) {
        let far = self
            .last_m
            .is_none_or(|[x, y]| (x_m - x).hypot(y_m - y) >= step_m);
        if far {
            self.poses.push(Pose::planar(x_m, y_m, 0.0, theta_rad));
            self.last_m = Some([x_m, y_m]);
        }
    }
}

/// Turns estimates and ground truth into visualization messages.
#[derive(Debug, Clone)]
pub struct Visualizer {
    config: VizConfig,
    scene: Due,
    truth_scene: Due,
    path: Track,
    truth_path: Track,
    shown: BTreeSet<u32>,
}

fn push<T: Serialize>(
    out: &mut Vec<VizMessage>,
    topic: VizTopic,
    stamp_ns: u64,
    msg: &T,
) -> Result<(), serde_json::Error> {
    out.push(VizMessage {
        topic,
        stamp_ns,
        json: serde_json::to_vec(msg)?,
    });
    Ok(())
}

fn transform(stamp_ns: u64, child: &str, x_m: f64, y_m: f64, theta_rad: f64) -> FrameTransforms {
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Time::from_ns(stamp_ns),
            parent_frame_id: MAP_FRAME.to_owned(),
            child_frame_id: child.to_owned(),
            translation: Vector3 {
                x: x_m,
                y: y_m,
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(theta_rad),
        }],
    }
}

impl Visualizer {
    pub fn new(config: VizConfig) -> Self {
        Self {
            config,
            scene: Due::default(),
            truth_scene: Due::default(),
            path: Track::default(),
            truth_path: Track::default(),
            shown: BTreeSet::new(),
        }
    }

    /// Messages derived from one estimate.
    pub fn on_estimate(
        &mut self,
        e: &Estimate,
        out: &mut Vec<VizMessage>,
    ) -> Result<(), serde_json::Error> {
        let t = e.stamp_ns;
        if [e.x_m, e.y_m, e.theta_rad].iter().all(|v| v.is_finite()) {
            push(
                out,
                topics::TF,
                t,
                &transform(t, ESTIMATE_FRAME, e.x_m, e.y_m, e.theta_rad),
            )?;
            push(
                out,
                topics::POSE,
                t,
                &PoseInFrame {
                    timestamp: Time::from_ns(t),
                    frame_id: MAP_FRAME.to_owned(),
                    pose: Pose::planar(e.x_m, e.y_m, 0.0, e.theta_rad),
                },
            )?;
            self.path
                .push(e.x_m, e.y_m, e.theta_rad, self.config.path_step_m);
        }
        if self.path.due.take(t, self.path_period_ns(&self.path)) {
            push(out, topics::PATH, t, &path_message(t, &self.path))?;
        }
        // A mode switch changes the map at once: show it without waiting for the period.
        let forced = e.has_flag(estimate_flags::MODE_CHANGED);
        let scene_period_ns = self
            .config
            .scene_period_ns
            .max((e.landmarks.len() as u64).saturating_mul(self.config.scene_ns_per_landmark));
        if self.scene.take(t, scene_period_ns) || forced {
            push(out, topics::MAP, t, &self.map_update(e))?;
        }
        Ok(())
    }

    /// Messages derived from one ground-truth sample.
    pub fn on_ground_truth(
        &mut self,
        g: &GroundTruth,
        out: &mut Vec<VizMessage>,
    ) -> Result<(), serde_json::Error> {
        let t = g.stamp_ns;
        if [g.x_m, g.y_m, g.theta_rad].iter().all(|v| v.is_finite()) {
            push(
                out,
                topics::TF,
                t,
                &transform(t, TRUTH_FRAME, g.x_m, g.y_m, g.theta_rad),
            )?;
            self.truth_path
                .push(g.x_m, g.y_m, g.theta_rad, self.config.path_step_m);
        }
        if self
            .truth_path
            .due
            .take(t, self.path_period_ns(&self.truth_path))
        {
            push(
                out,
                topics::TRUTH_PATH,
                t,
                &path_message(t, &self.truth_path),
            )?;
        }
        if !self.config.truth_landmarks.is_empty()
            && self.truth_scene.take(t, self.config.truth_period_ns)
        {
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![scene::truth_entity(t, &self.config.truth_landmarks)],
            };
            push(out, topics::TRUTH_MAP, t, &update)?;
        }
        Ok(())
    }

    /// The time between two messages of `track`: longer for a longer path.
    fn path_period_ns(&self, track: &Track) -> u64 {
        let per_pose = (track.poses.len() as u64).saturating_mul(self.config.path_ns_per_pose);
        self.config.path_period_ns.max(per_pose)
    }

    fn map_update(&mut self, e: &Estimate) -> SceneUpdate {
        let entities = scene::landmark_entities(e);
        let now: BTreeSet<u32> = e
            .landmarks
            .iter()
            .filter(|l| l.x_m.is_finite() && l.y_m.is_finite())
            .map(|l| l.landmark_id)
            .collect();
        // Landmarks that left the estimate (e.g. a restarted estimator) are deleted.
        let mut deletions: Vec<SceneEntityDeletion> = self
            .shown
            .difference(&now)
            .map(|id| SceneEntityDeletion {
                timestamp: Time::from_ns(e.stamp_ns),
                kind: DELETE_MATCHING_ID,
                id: scene::landmark_entity_id(*id),
            })
            .collect();
        self.shown = now;
        let mut update = SceneUpdate {
            deletions: Vec::new(),
            entities,
        };
        match scene::robot_entity(e) {
            Some(robot) => update.entities.push(robot),
            None => deletions.push(SceneEntityDeletion {
                timestamp: Time::from_ns(e.stamp_ns),
                kind: DELETE_MATCHING_ID,
                id: scene::ROBOT_COV_ID.to_owned(),
            }),
        }
        update.deletions = deletions;
        update
    }
}

fn path_message(stamp_ns: u64, track: &Track) -> PosesInFrame {
    PosesInFrame {
        timestamp: Time::from_ns(stamp_ns),
        frame_id: MAP_FRAME.to_owned(),
        poses: track.poses.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kalmap_protocol::{LandmarkEstimate, Vector};

    fn estimate(stamp_ns: u64, x_m: f64, landmarks: u32) -> Box<Estimate> {
        let mut e: Box<Estimate> = serde_json::from_value(serde_json::json!({
            "stamp_ns": stamp_ns, "seq": 0, "mode": 1, "flags": 1, "association": 1,
            "x_m": x_m, "y_m": 0.0, "theta_rad": 0.0,
            "pose_cov": [0.1, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.01],
            "input_seq": 0, "observations_used": 0, "observations_rejected": 0,
            "inputs_dropped": 0, "steps": 0, "estimator_instance": 1,
            "landmarks_total": landmarks, "landmarks": [],
        }))
        .expect("estimate from json");
        for id in 0..landmarks {
            let l = LandmarkEstimate {
                landmark_id: id,
                x_m: f64::from(id),
                cov_m2: [0.1, 0.0, 0.0, 0.1],
                ..Default::default()
            };
            assert!(e.landmarks.push(l).is_ok());
        }
        e
    }

    /// Scenes and poses per path message over `seconds` of estimates every 100 ms, the robot
    /// moving 1 m per estimate (so the path gains 10 poses a second).
    fn run(landmarks: u32, seconds: u64) -> (usize, Vec<usize>) {
        let mut viz = Visualizer::new(VizConfig::default());
        let mut out = Vec::new();
        for k in 0..seconds * 10 {
            viz.on_estimate(&estimate(k * 100_000_000, k as f64, landmarks), &mut out)
                .expect("viz");
        }
        let scenes = out.iter().filter(|m| m.topic == topics::MAP).count();
        let paths = out
            .iter()
            .filter(|m| m.topic == topics::PATH)
            .map(|m| {
                let v: serde_json::Value = serde_json::from_slice(&m.json).expect("json");
                v["poses"].as_array().map_or(0, Vec::len)
            })
            .collect();
        (scenes, paths)
    }

    #[test]
    fn big_maps_and_long_paths_are_sent_less_often() {
        // 5 landmarks: a scene every 200 ms; 300: every 3 s (10 ms each).
        assert_eq!(run(5, 60).0, 300);
        assert_eq!(run(300, 60).0, 20);
        // A path message of n poses comes at least n × 2 ms after the last, so over T seconds
        // at most T / 2 ms poses are written, plus the last message's (once a second, the
        // 400 s path would write 802 000).
        let (_, paths) = run(5, 400);
        let last = *paths.last().expect("path messages");
        // The last one, up to 8 s (4 000 × 2 ms) before the end, holds nearly the whole path.
        assert!(
            (3_900..=4_000).contains(&last),
            "{last} poses in the last message"
        );
        let written: usize = paths.iter().sum();
        assert!(written <= 200_000 + last, "{written} poses written");
        assert!(
            written > 150_000,
            "{written}: not sent less often than it must"
        );
        // Until the path holds 500 poses (50 s): once a second.
        assert_eq!(
            paths[..50],
            (0..50).map(|s| s * 10 + 1).collect::<Vec<_>>()[..]
        );
    }
}
