//! Pose NEES, as every scorer defines it (`kalmap_ekf::nees`).

pub use kalmap_ekf::nees::pose_nees;
