//! Every analytic Jacobian against central finite differences (relative error ≤ 1e-6).

use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::motion::{AckermannModel, AckermannNoise, MotionModel, VelocityModel};
use kalmap_ekf::observation::{RangeBearing, RangeBearingModel};
use nalgebra::{DMatrix, Vector2, Vector3};

const TOLERANCE: f64 = 1e-6;

/// Central differences of `f` (R^n → R^m) at `x`; `angular` output rows are wrapped.
fn numeric(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], angular_rows: &[usize]) -> DMatrix<f64> {
    let m = f(x).len();
    let mut jac = DMatrix::zeros(m, x.len());
    for j in 0..x.len() {
        let h = 1e-6 * x[j].abs().max(1.0);
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[j] += h;
        minus[j] -= h;
        let (fp, fm) = (f(&plus), f(&minus));
        for i in 0..m {
            let mut d = fp[i] - fm[i];
            if angular_rows.contains(&i) {
                d = wrap_angle(d);
            }
            jac[(i, j)] = d / (2.0 * h);
        }
    }
    jac
}

fn assert_close(name: &str, analytic: DMatrix<f64>, numeric: DMatrix<f64>) {
    let scale = analytic.norm().max(numeric.norm()).max(1e-12);
    let relative = (&analytic - &numeric).norm() / scale;
    assert!(
        relative <= TOLERANCE,
        "{name}: relative error {relative:e}\nanalytic {analytic}\nnumeric {numeric}"
    );
}

fn to_dmatrix<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

#[test]
fn velocity_model_jacobians_match_finite_differences() {
    let model = VelocityModel::default();
    let dt = 0.37;
    // ω = 0 exactly, tiny ω on both sides of the series switch, ordinary turns, reversing.
    for &(v, w) in &[
        (1.3, 0.0),
        (1.3, 1e-9),
        (1.3, -1e-6),
        (0.8, 0.0269), // φ = ω dt just below the series limit
        (0.8, 0.0272), // just above
        (1.1, 0.7),
        (-0.5, -2.3),
        (0.0, 1.0),
    ] {
        for &theta in &[0.3, -2.9, 3.1] {
            let pose = Vector3::new(1.5, -0.7, theta);
            let control = Vector2::new(v, w);
            let step = model.step(&pose, &control, dt);
            let f_pose = |x: &[f64]| {
                let s = model.step(&Vector3::new(x[0], x[1], x[2]), &control, dt);
                vec![s.pose[0], s.pose[1], s.pose[2]]
            };
            let f_control = |u: &[f64]| {
                let s = model.step(&pose, &Vector2::new(u[0], u[1]), dt);
                vec![s.pose[0], s.pose[1], s.pose[2]]
            };
            let label = format!("v={v} ω={w} θ={theta}");
            assert_close(
                &format!("F {label}"),
                to_dmatrix(&step.jac_pose),
                numeric(&f_pose, pose.as_slice(), &[2]),
            );
            assert_close(
                &format!("V {label}"),
                to_dmatrix(&step.jac_control),
                numeric(&f_control, control.as_slice(), &[2]),
            );
        }
    }
}

#[test]
fn straight_line_limit_is_continuous() {
    // The exact arc must approach the straight line smoothly as ω → 0.
    let model = VelocityModel::default();
    let pose = Vector3::new(0.0, 0.0, 0.4);
    let straight = model.step(&pose, &Vector2::new(2.0, 0.0), 1.0);
    for w in [1e-12, 1e-9, 1e-6] {
        let arc = model.step(&pose, &Vector2::new(2.0, w), 1.0);
        assert!((arc.pose - straight.pose).norm() < 10.0 * w, "ω = {w}");
        assert!((arc.jac_control - straight.jac_control).norm() < 10.0 * w);
    }
}

#[test]
fn observation_jacobians_match_finite_differences() {
    for offset in [[0.0, 0.0], [0.3, -0.1]] {
        let model = RangeBearingModel::new(offset);
        for (pose, landmark) in [
            (Vector3::new(0.0, 0.0, 0.0), Vector2::new(4.0, 1.0)),
            (Vector3::new(2.0, -1.0, 2.5), Vector2::new(-3.0, -2.0)),
            // Behind the robot: the bearing is near ±π, where wrapping matters.
            (Vector3::new(1.0, 1.0, 0.0), Vector2::new(-5.0, 1.0 + 1e-3)),
        ] {
            let pred = model
                .predict(&pose, &landmark)
                .expect("landmark away from the sensor");
            let f_pose = |x: &[f64]| {
                let p = model
                    .predict(&Vector3::new(x[0], x[1], x[2]), &landmark)
                    .expect("valid");
                vec![p.z[0], p.z[1]]
            };
            let f_landmark = |l: &[f64]| {
                let p = model
                    .predict(&pose, &Vector2::new(l[0], l[1]))
                    .expect("valid");
                vec![p.z[0], p.z[1]]
            };
            assert_close(
                "H pose",
                to_dmatrix(&pred.jac_pose),
                numeric(&f_pose, pose.as_slice(), &[1]),
            );
            assert_close(
                "H landmark",
                to_dmatrix(&pred.jac_landmark),
                numeric(&f_landmark, landmark.as_slice(), &[1]),
            );

            let z = RangeBearing {
                range_m: pred.z[0],
                bearing_rad: pred.z[1],
            };
            let init = model.initialise(&pose, &z);
            assert!(
                (init.position - landmark).norm() < 1e-9,
                "inverse model inverts the model"
            );
            let g_pose = |x: &[f64]| {
                let l = model
                    .initialise(&Vector3::new(x[0], x[1], x[2]), &z)
                    .position;
                vec![l[0], l[1]]
            };
            let g_z = |m: &[f64]| {
                let l = model
                    .initialise(
                        &pose,
                        &RangeBearing {
                            range_m: m[0],
                            bearing_rad: m[1],
                        },
                    )
                    .position;
                vec![l[0], l[1]]
            };
            assert_close(
                "G pose",
                to_dmatrix(&init.jac_pose),
                numeric(&g_pose, pose.as_slice(), &[]),
            );
            assert_close(
                "G z",
                to_dmatrix(&init.jac_measurement),
                numeric(&g_z, &[z.range_m, z.bearing_rad], &[]),
            );
        }
    }
}

#[test]
fn ackermann_model_jacobians_match_finite_differences() {
    let model = AckermannModel::victoria_park(AckermannNoise::default());
    let dt = 0.025;
    // Straight, left and right turns, reversing, standing still with the wheel turned.
    for &(v, alpha) in &[
        (3.0, 0.0),
        (2.5, 0.3),
        (4.0, -0.45),
        (-1.0, 0.2),
        (0.0, 0.5),
    ] {
        for &phi in &[0.3, -2.9, 3.1] {
            let pose = Vector3::new(-67.0, 41.0, phi);
            let control = Vector2::new(v, alpha);
            let step = model.step(&pose, &control, dt);
            let f_pose = |x: &[f64]| {
                let s = model.step(&Vector3::new(x[0], x[1], x[2]), &control, dt);
                vec![s.pose[0], s.pose[1], s.pose[2]]
            };
            let f_control = |u: &[f64]| {
                let s = model.step(&pose, &Vector2::new(u[0], u[1]), dt);
                vec![s.pose[0], s.pose[1], s.pose[2]]
            };
            let label = format!("v={v} α={alpha} φ={phi}");
            assert_close(
                &format!("F {label}"),
                to_dmatrix(&step.jac_pose),
                numeric(&f_pose, pose.as_slice(), &[2]),
            );
            assert_close(
                &format!("V {label}"),
                to_dmatrix(&step.jac_control),
                numeric(&f_control, control.as_slice(), &[2]),
            );
        }
    }
}
