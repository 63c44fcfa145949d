//! The `foxglove.SceneUpdate` contents: estimated landmarks (sphere, 95 % ellipse, id label),
//! the robot's 95 % ellipse, and the true landmarks. Entity ids are stable
//! (`landmark/<id>`, `robot/cov`, `truth/landmarks`), so each update replaces the last.

use kalmap_protocol::Estimate;

use super::foxglove::{
    Color, LINE_LOOP, LinePrimitive, Pose, SceneEntity, ShapePrimitive, TextPrimitive, Vector3,
};
use crate::ellipse::{CHI2_2DOF_95, Ellipse};

pub const FRAME: &str = "map";
pub const ROBOT_COV_ID: &str = "robot/cov";
pub const TRUTH_LANDMARKS_ID: &str = "truth/landmarks";

/// Points on each ellipse outline.
const ELLIPSE_POINTS: usize = 36;
const ESTIMATE_COLOR: Color = Color {
    r: 1.0,
    g: 0.55,
    b: 0.0,
    a: 1.0,
};
const ROBOT_COLOR: Color = Color {
    r: 0.15,
    g: 0.45,
    b: 1.0,
    a: 1.0,
};
const TRUTH_COLOR: Color = Color {
    r: 0.1,
    g: 0.75,
    b: 0.25,
    a: 1.0,
};

pub fn landmark_entity_id(landmark_id: u32) -> String {
    format!("landmark/{landmark_id}")
}

fn ellipse_line(e: &Ellipse, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind: LINE_LOOP,
        pose: Pose::identity(),
        thickness: 2.0,
        scale_invariant: true,
        points: e
            .outline(ELLIPSE_POINTS)
            .into_iter()
            .map(|[x, y]| Vector3 { x, y, z: 0.02 })
            .collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn label(x_m: f64, y_m: f64, text: String, color: Color) -> TextPrimitive {
    TextPrimitive {
        pose: Pose::planar(x_m + 0.4, y_m + 0.4, 0.3, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color,
        text,
    }
}

/// One entity per estimated landmark with finite values.
pub fn landmark_entities(e: &Estimate) -> Vec<SceneEntity> {
    e.landmarks
        .iter()
        .filter(|l| l.x_m.is_finite() && l.y_m.is_finite())
        .map(|l| {
            let mut entity = SceneEntity::new(e.stamp_ns, FRAME, landmark_entity_id(l.landmark_id));
            entity.spheres.push(ShapePrimitive {
                pose: Pose::planar(l.x_m, l.y_m, 0.0, 0.0),
                size: Vector3 {
                    x: 0.3,
                    y: 0.3,
                    z: 0.3,
                },
                color: ESTIMATE_COLOR,
            });
            if let Some(ellipse) = Ellipse::from_cov([l.x_m, l.y_m], l.cov_m2, CHI2_2DOF_95) {
                entity.lines.push(ellipse_line(&ellipse, ESTIMATE_COLOR));
            }
            entity.texts.push(label(
                l.x_m,
                l.y_m,
                l.landmark_id.to_string(),
                ESTIMATE_COLOR,
            ));
            entity
        })
        .collect()
}

/// The robot's 95 % position ellipse (the x, y marginal of `pose_cov`), if finite.
pub fn robot_entity(e: &Estimate) -> Option<SceneEntity> {
    let c = &e.pose_cov;
    let ellipse = Ellipse::from_cov([e.x_m, e.y_m], [c[0], c[1], c[3], c[4]], CHI2_2DOF_95)?;
    let mut entity = SceneEntity::new(e.stamp_ns, FRAME, ROBOT_COV_ID.to_owned());
    entity.lines.push(ellipse_line(&ellipse, ROBOT_COLOR));
    Some(entity)
}

/// The true landmarks as green cubes with id labels, in one entity.
pub fn truth_entity(stamp_ns: u64, landmarks: &[(u32, [f64; 2])]) -> SceneEntity {
    let mut entity = SceneEntity::new(stamp_ns, FRAME, TRUTH_LANDMARKS_ID.to_owned());
    for (id, [x, y]) in landmarks {
        entity.cubes.push(ShapePrimitive {
            pose: Pose::planar(*x, *y, 0.0, 0.0),
            size: Vector3 {
                x: 0.25,
                y: 0.25,
                z: 0.25,
            },
            color: TRUTH_COLOR,
        });
        entity
            .texts
            .push(label(*x, *y - 0.8, format!("{id}*"), TRUTH_COLOR));
    }
    entity
}
