//! Limits on what the estimator accepts as input, from the command line.

use anyhow::{Result, bail};

/// Inputs beyond these limits are refused with a reason (`kalmap status` counts them). The
/// defaults are generous on purpose: they catch corrupt or unit-confused messages (a range in
/// millimetres, a speed in km/h), not a fast robot.
#[derive(Debug, Clone, Copy, PartialEq, clap::Args)]
pub struct InputLimits {
    /// Longest observation range accepted, m.
    #[arg(long, default_value_t = 100.0)]
    pub max_range_m: f64,
    /// Largest |forward speed| accepted in odometry, m/s.
    #[arg(long, default_value_t = 20.0)]
    pub max_speed_mps: f64,
    /// Largest |yaw rate| accepted in odometry, rad/s (default 2π: a turn per second).
    #[arg(long, default_value_t = std::f64::consts::TAU)]
    pub max_yaw_rate_radps: f64,
    /// Most observations accepted in one scan; a longer scan is refused whole.
    #[arg(long, default_value_t = kalmap_protocol::MAX_OBSERVATIONS)]
    pub max_observations: usize,
    /// Largest step forward in time accepted, s: an input stamped more than this after the
    /// newest one so far is refused (`stamp_jump`) unless the next input confirms the new
    /// time. Guards the clock against one corrupt stamp.
    #[arg(long, default_value_t = 60.0)]
    pub max_stamp_jump_s: f64,
}

impl Default for InputLimits {
    fn default() -> Self {
        Self {
            max_range_m: 100.0,
            max_speed_mps: 20.0,
            max_yaw_rate_radps: std::f64::consts::TAU,
            max_observations: kalmap_protocol::MAX_OBSERVATIONS,
            max_stamp_jump_s: 60.0,
        }
    }
}

impl InputLimits {
    /// Refuses limits that would refuse everything or nothing.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("--max-range-m", self.max_range_m),
            ("--max-speed-mps", self.max_speed_mps),
            ("--max-yaw-rate-radps", self.max_yaw_rate_radps),
            ("--max-stamp-jump-s", self.max_stamp_jump_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{name} must be a positive number, not {v}");
            }
        }
        if self.max_observations == 0 {
            bail!("--max-observations must be at least 1");
        }
        Ok(())
    }
}
