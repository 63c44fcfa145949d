//! The built-in scenarios.

use super::scenario::{KidnapConfig, PathConfig, PriorConfig, Scenario, SensorConfig, WorldConfig};
use kalmap_ekf::motion::VelocityNoise;

fn base(
    name: &str,
    landmarks: Vec<[f64; 3]>,
    path: PathConfig,
    initial_pose: [f64; 3],
) -> Scenario {
    Scenario {
        name: name.to_string(),
        control_period_s: 0.1,
        max_duration_s: 3600.0,
        epoch_ns: 1_767_225_600_000_000_000,
        world: WorldConfig {
            landmarks,
            map_file: None,
        },
        path,
        sensor: SensorConfig::default(),
        noise: VelocityNoise {
            v_const: 1e-5,
            v_per_v2: 5e-4,
            v_per_w2: 0.0,
            w_const: 2e-5,
            w_per_v2: 0.0,
            w_per_w2: 2e-3,
            additive: [0.0; 3],
        },
        initial_pose,
        initial_pose_sigma: [0.01, 0.01, 0.001],
        // A surveyed map (1 mm, like MRCLAM's Vicon landmarks). Localization treats map error as
        // independent per observation, which is only honest while σ_map ≪ the pose σ.
        map_sigma_m: 0.001,
        // Every built-in world has priors for two landmarks, so prior-slam works without a file.
        priors: Some(PriorConfig {
            ids: vec![3, 5],
            sigma_m: 0.1,
        }),
        linearisation: Default::default(),
        covariance: Default::default(),
        kidnap: None,
    }
}

/// Landmarks beside a polyline: every `spacing_m` along each segment, alternating `±offset_m`
/// to the side, ids in the order the robot passes them.
fn landmarks_along(corners: &[[f64; 2]], spacing_m: f64, offset_m: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    let mut side = 1.0;
    for seg in corners.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let (ux, uy) = (dx / len, dy / len);
        let count = (len / spacing_m).floor() as usize;
        for k in 0..count {
            let s = (k as f64 + 0.5) * len / count as f64;
            let id = out.len() as f64 + 1.0;
            out.push([
                id,
                a[0] + ux * s - uy * offset_m * side,
                a[1] + uy * s + ux * offset_m * side,
            ]);
            side = -side;
        }
    }
    out
}

/// A 60 m × 40 m rectangle driven once and on past the start, so the first landmarks are seen
/// again: the loop-closure scenario.
pub(super) fn loop_scenario() -> Scenario {
    let corners = [
        [0.0, 0.0],
        [60.0, 0.0],
        [60.0, 40.0],
        [0.0, 40.0],
        [0.0, 0.0],
    ];
    let landmarks = landmarks_along(&corners, 10.0, 4.0);
    let path = PathConfig {
        waypoints: vec![[60.0, 0.0], [60.0, 40.0], [0.0, 40.0], [0.0, 0.0]],
        laps: 1,
        then: vec![[30.0, 0.0]],
        speed_mps: 1.5,
        max_turn_rate_radps: 0.6,
        reach_radius_m: 2.0,
    };
    let mut s = base("loop", landmarks, path, [0.0, 0.0, 0.0]);
    s.sensor.max_range_m = 8.0;
    s
}

/// The loop driven twice, with the robot carried 2 m and turned 90° at 190 s, on the second
/// lap: where every mode has a map to find itself in (slam's own, from the first lap). A
/// kidnap into unmapped ground is not detectable by slam until it sees its map again.
pub(super) fn kidnap() -> Scenario {
    let mut s = loop_scenario();
    s.name = "kidnap".to_string();
    s.path.laps = 2;
    s.kidnap = Some(KidnapConfig {
        at_s: 190.0,
        dx_m: -2.0,
        dy_m: 0.0,
        dtheta_rad: std::f64::consts::FRAC_PI_2,
    });
    s
}

/// A gentle zigzag 125 m long that never returns: no loop closure. Priors on the 3rd and 5th
/// landmarks met along the path (σ 0.1 m), as in the seed experiment.
pub(super) fn open_path() -> Scenario {
    let waypoints = vec![
        [25.0, 5.0],
        [50.0, -5.0],
        [75.0, 5.0],
        [100.0, -5.0],
        [125.0, 0.0],
    ];
    let landmarks = (0..7)
        .map(|k| {
            let x = 8.0 + 18.0 * k as f64;
            let y = if k % 2 == 0 { 5.0 } else { -5.0 };
            [k as f64 + 1.0, x, y]
        })
        .collect();
    let path = PathConfig {
        waypoints,
        laps: 1,
        then: vec![],
        speed_mps: 1.5,
        max_turn_rate_radps: 0.6,
        reach_radius_m: 2.0,
    };
    base("open-path", landmarks, path, [0.0, 0.0, 0.0])
}

/// A lemniscate of half-width 30 m driven twice, crossing itself at the origin.
pub(super) fn figure_eight() -> Scenario {
    let a = 30.0;
    let n = 32;
    let waypoints: Vec<[f64; 2]> = (1..=n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            [a * t.sin(), a * t.sin() * t.cos()]
        })
        .collect();
    let mut landmarks = Vec::new();
    for (i, x) in [-32.0, -20.0, -8.0, 8.0, 20.0, 32.0].iter().enumerate() {
        for (j, y) in [-18.0, -6.0, 6.0, 18.0].iter().enumerate() {
            landmarks.push([(i * 4 + j + 1) as f64, *x, *y]);
        }
    }
    let path = PathConfig {
        waypoints,
        laps: 2,
        then: vec![],
        speed_mps: 1.5,
        max_turn_rate_radps: 0.8,
        reach_radius_m: 2.0,
    };
    // Start heading along the curve's tangent at the origin (45°).
    base(
        "figure-eight",
        landmarks,
        path,
        [0.0, 0.0, std::f64::consts::FRAC_PI_4],
    )
}

fn parse_rows(text: &str) -> Vec<[f64; 2]> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| {
            let mut it = l.split_whitespace().filter_map(|f| f.parse::<f64>().ok());
            Some([it.next()?, it.next()?])
        })
        .collect()
}

/// Tim Bailey's EKF-SLAM simulator maps (landmark id = row number, as in his simulator).
pub(super) fn bailey(map: &str) -> Option<Scenario> {
    let (landmarks, waypoints) = match map {
        "smallmap" => (
            include_str!("../../../data/bailey/example_smallmap_landmarks.txt"),
            include_str!("../../../data/bailey/example_smallmap_waypoints.txt"),
        ),
        "webmap" => (
            include_str!("../../../data/bailey/example_webmap_landmarks.txt"),
            include_str!("../../../data/bailey/example_webmap_waypoints.txt"),
        ),
        "densemap" => (
            include_str!("../../../data/bailey/example_densemap_landmarks.txt"),
            include_str!("../../../data/bailey/example_densemap_waypoints.txt"),
        ),
        "linemap" => (
            include_str!("../../../data/bailey/example_linemap_landmarks.txt"),
            include_str!("../../../data/bailey/example_linemap_waypoints.txt"),
        ),
        _ => return None,
    };
    let landmarks: Vec<[f64; 3]> = parse_rows(landmarks)
        .into_iter()
        .enumerate()
        .map(|(i, [x, y])| [i as f64 + 1.0, x, y])
        .collect();
    let waypoints = parse_rows(waypoints);
    let path = PathConfig {
        waypoints: waypoints.clone(),
        laps: 1,
        then: vec![],
        speed_mps: 3.0,
        max_turn_rate_radps: 0.6,
        reach_radius_m: 1.0,
    };
    // Bailey's vehicle starts at the origin facing +x; his sensor reaches 30 m over a 180° field.
    let mut s = base(&format!("bailey-{map}"), landmarks, path, [0.0, 0.0, 0.0]);
    s.sensor = SensorConfig {
        max_range_m: 30.0,
        ..SensorConfig::default()
    };
    Some(s)
}
