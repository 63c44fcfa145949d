//! TUM trajectory format: `t x y z qx qy qz qw`, planar (z = 0, yaw-only quaternion).

use nalgebra::Vector3;
use std::fmt::Write as _;

/// One line for a pose at `stamp_ns`.
pub fn tum_line(stamp_ns: u64, pose: &Vector3<f64>) -> String {
    let half = 0.5 * pose[2];
    let mut line = String::new();
    let _ = write!(
        line,
        "{}.{:09} {:?} {:?} 0 0 0 {:?} {:?}",
        stamp_ns / 1_000_000_000,
        stamp_ns % 1_000_000_000,
        pose[0],
        pose[1],
        half.sin(),
        half.cos()
    );
    line
}

/// A trajectory: the header line, then one line per pose, in the order given.
pub fn trajectory<'a>(poses: impl IntoIterator<Item = (u64, &'a Vector3<f64>)>) -> String {
    let mut out = String::from("# timestamp x y z qx qy qz qw\n");
    for (stamp_ns, pose) in poses {
        out.push_str(&tum_line(stamp_ns, pose));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn formats_time_and_yaw_quaternion() {
        let line = super::tum_line(
            1_500_000_123,
            &nalgebra::Vector3::new(1.0, -2.0, std::f64::consts::PI),
        );
        let fields: Vec<&str> = line.split(' ').collect();
        assert_eq!(fields[0], "1.500000123");
        assert_eq!(fields.len(), 8);
        let qz: f64 = fields[6].parse().expect("qz");
        let qw: f64 = fields[7].parse().expect("qw");
        assert!((qz - 1.0).abs() < 1e-15 && qw.abs() < 1e-15);
    }
}
