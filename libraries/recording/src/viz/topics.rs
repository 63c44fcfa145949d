//! The visualization channels: MCAP topic, Foxglove schema name and vendored JSON Schema.

/// One visualization channel (JSON messages, `jsonschema` schema encoding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VizTopic {
    /// MCAP channel topic.
    pub channel: &'static str,
    /// Foxglove well-known schema name (exact, or Foxglove does not recognise it).
    pub schema_name: &'static str,
    /// The JSON Schema, vendored from `@foxglove/schemas` 2.1.0.
    pub schema: &'static str,
}

const FRAME_TRANSFORMS: &str = include_str!("../../schemas/foxglove/FrameTransforms.json");
const POSE_IN_FRAME: &str = include_str!("../../schemas/foxglove/PoseInFrame.json");
const POSES_IN_FRAME: &str = include_str!("../../schemas/foxglove/PosesInFrame.json");
const SCENE_UPDATE: &str = include_str!("../../schemas/foxglove/SceneUpdate.json");

/// `map → base_link` (estimate) and `map → base_link_truth` (ground truth).
pub const TF: VizTopic = VizTopic {
    channel: "/tf",
    schema_name: "foxglove.FrameTransforms",
    schema: FRAME_TRANSFORMS,
};
/// The estimated pose in `map`, after every estimate.
pub const POSE: VizTopic = VizTopic {
    channel: "/kalmap/viz/pose",
    schema_name: "foxglove.PoseInFrame",
    schema: POSE_IN_FRAME,
};
/// The estimated path so far, decimated.
pub const PATH: VizTopic = VizTopic {
    channel: "/kalmap/viz/path",
    schema_name: "foxglove.PosesInFrame",
    schema: POSES_IN_FRAME,
};
/// The true path so far, decimated.
pub const TRUTH_PATH: VizTopic = VizTopic {
    channel: "/kalmap/viz/truth_path",
    schema_name: "foxglove.PosesInFrame",
    schema: POSES_IN_FRAME,
};
/// Estimated landmarks with 95 % ellipses and id labels, and the robot's 95 % ellipse.
pub const MAP: VizTopic = VizTopic {
    channel: "/kalmap/viz/map",
    schema_name: "foxglove.SceneUpdate",
    schema: SCENE_UPDATE,
};
/// The true landmarks (another colour), from `--dataset`.
pub const TRUTH_MAP: VizTopic = VizTopic {
    channel: "/kalmap/viz/truth_map",
    schema_name: "foxglove.SceneUpdate",
    schema: SCENE_UPDATE,
};

/// All visualization channels.
pub const ALL: [VizTopic; 6] = [TF, POSE, PATH, TRUTH_PATH, MAP, TRUTH_MAP];
