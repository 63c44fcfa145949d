//! The Foxglove well-known message types the logger writes, as serde structs matching the
//! vendored JSON Schemas (`schemas/foxglove/`, from `@foxglove/schemas` 2.1.0).
//!
//! Every array the schemas mark `required` is always serialized, empty or not (no
//! `skip_serializing_if`): Foxglove refuses a `SceneEntity` without its `arrows`, `models`, ….

use serde::Serialize;

/// `time`: seconds and nanoseconds since the epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// From a stamp in ns (seconds saturate at `u32::MAX`, past the year 2106).
    pub fn from_ns(stamp_ns: u64) -> Self {
        Self {
            sec: u32::try_from(stamp_ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (stamp_ns % 1_000_000_000) as u32,
        }
    }
}

/// `duration`; zero means "forever" for an entity's lifetime.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `yaw_rad` about +z.
    pub fn from_yaw(yaw_rad: f64) -> Self {
        let half = 0.5 * yaw_rad;
        Self {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// A planar pose at height `z_m`.
    pub fn planar(x_m: f64, y_m: f64, z_m: f64, yaw_rad: f64) -> Self {
        Self {
            position: Vector3 {
                x: x_m,
                y: y_m,
                z: z_m,
            },
            orientation: Quaternion::from_yaw(yaw_rad),
        }
    }

    pub fn identity() -> Self {
        Self::planar(0.0, 0.0, 0.0, 0.0)
    }
}

/// RGBA, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseInFrame {
    pub timestamp: Time,
    pub frame_id: String,
    pub pose: Pose,
}

/// `foxglove.PosesInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PosesInFrame {
    pub timestamp: Time,
    pub frame_id: String,
    pub poses: Vec<Pose>,
}

/// `foxglove.LinePrimitive` type: 0 = LINE_STRIP, 1 = LINE_LOOP, 2 = LINE_LIST.
pub const LINE_LOOP: u8 = 1;
pub const LINE_STRIP: u8 = 0;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.SpherePrimitive` / `foxglove.CubePrimitive` (same fields; `size` is the full
/// extent per axis).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// Primitive kinds the logger never draws: always empty arrays.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Unused {}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<Unused>,
    pub cubes: Vec<ShapePrimitive>,
    pub spheres: Vec<ShapePrimitive>,
    pub cylinders: Vec<Unused>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<Unused>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<Unused>,
}

impl SceneEntity {
    /// An empty entity in `frame_id` that lives until replaced (lifetime 0).
    pub fn new(stamp_ns: u64, frame_id: &str, id: String) -> Self {
        Self {
            timestamp: Time::from_ns(stamp_ns),
            frame_id: frame_id.to_owned(),
            id,
            lifetime: Duration::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneEntityDeletion` type 0: the entity with this id.
pub const DELETE_MATCHING_ID: u8 = 0;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u8,
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}
