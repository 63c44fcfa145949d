//! The values a dataset configuration file may give: a σ that is not a positive number, a
//! probability outside (0, 1) or a noise density below zero would run to NaN or nonsense, so a
//! file with one is refused, naming the key.

use super::mrclam::MrclamConfig;
use super::victoria_park::VictoriaConfig;
use kalmap_ekf::FilterConfig;
use kalmap_ekf::{AssociationConfig, AssociationMethod};

/// A configuration whose values can be checked.
pub trait CheckedConfig {
    /// The first key whose value is out of range, with what it must be.
    fn check(&self) -> Result<(), String>;
}

fn positive(key: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("`{key}` = {v} must be a number > 0"))
    }
}

fn non_negative(key: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(format!("`{key}` = {v} must be a number ≥ 0")),
        None => Ok(()),
    }
}

fn finite(key: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(format!("`{key}` = {v} must be a finite number")),
        None => Ok(()),
    }
}

fn probability(key: &str, p: f64) -> Result<(), String> {
    if p > 0.0 && p < 1.0 {
        Ok(())
    } else {
        Err(format!("`{key}` = {p} must be a probability in (0, 1)"))
    }
}

fn check_filter(f: &FilterConfig) -> Result<(), String> {
    positive("filter.range_sigma_m", f.range_sigma_m)?;
    positive("filter.bearing_sigma_rad", f.bearing_sigma_rad)?;
    probability("filter.gate_probability", f.gate_probability)?;
    non_negative("filter.stamp_sigma_s", &[f.stamp_sigma_s])?;
    non_negative("filter.range_sigma_per_m", &[f.range_sigma_per_m])?;
    non_negative("filter.cauchy_half_weight_nis", &[f.cauchy_half_weight_nis])?;
    finite("filter.sensor.offset_m", &f.sensor.offset_m)?;
    if f.update_iterations == 0 {
        return Err("`filter.update_iterations` = 0 must be at least 1".into());
    }
    Ok(())
}

fn check_association(a: &AssociationConfig) -> Result<(), String> {
    probability("association.match_probability", a.match_probability)?;
    probability(
        "association.new_landmark_probability",
        a.new_landmark_probability,
    )?;
    probability("association.joint_probability", a.joint_probability)?;
    non_negative("association.search_margin_m", &[a.search_margin_m])?;
    non_negative("association.clutter_density", &[a.clutter_density])?;
    if !(a.detection_probability > 0.0 && a.detection_probability <= 1.0) {
        return Err(format!(
            "`association.detection_probability` = {} must be in (0, 1]",
            a.detection_probability
        ));
    }
    positive("association.min_likelihood_ratio", a.min_likelihood_ratio)?;
    if !(0.0..1.0).contains(&a.min_match_posterior) {
        return Err(format!(
            "`association.min_match_posterior` = {} must be in [0, 1)",
            a.min_match_posterior
        ));
    }
    if !(0.0..1.0).contains(&a.merge_probability) {
        return Err(format!(
            "`association.merge_probability` = {} must be in [0, 1) (0: no merging)",
            a.merge_probability
        ));
    }
    if let Some(noise) = a.range_noise {
        positive("association.range_noise.sigma_m", noise.sigma_m)?;
        non_negative("association.range_noise.sigma_per_m", &[noise.sigma_per_m])?;
    }
    let p = &a.provisional;
    if !(p.confirm_hits >= 1 && p.confirm_hits <= p.window_scans) {
        return Err(format!(
            "`association.provisional.confirm_hits` = {} must be 1..=window_scans ({})",
            p.confirm_hits, p.window_scans
        ));
    }
    let score = &p.score;
    if !(score.delete_llr.is_finite() && score.delete_llr < 0.0) {
        return Err(format!(
            "`association.provisional.score.delete_llr` = {} must be a number < 0",
            score.delete_llr
        ));
    }
    positive(
        "association.provisional.score.confirm_llr",
        score.confirm_llr,
    )?;
    if a.jcbb_max_nodes == 0 {
        return Err("`association.jcbb_max_nodes` = 0 must be at least 1".into());
    }
    if let Some(view) = a.view {
        positive("association.view.max_range_m", view.max_range_m)?;
        positive("association.view.fov_rad", view.fov_rad)?;
    }
    Ok(())
}

impl CheckedConfig for MrclamConfig {
    fn check(&self) -> Result<(), String> {
        check_filter(&self.filter)?;
        let n = &self.noise;
        let densities = [n.v_const, n.v_per_v2, n.v_per_w2, n.w_const, n.w_per_v2];
        non_negative(
            "noise",
            &[&densities[..], &[n.w_per_w2], &n.additive].concat(),
        )?;
        let c = &self.calibration;
        finite("calibration.control_delay_s", &[c.control_delay_s])?;
        finite("calibration.measurement_delay_s", &[c.measurement_delay_s])?;
        positive("calibration.v_scale", c.v_scale)?;
        positive("calibration.w_scale", c.w_scale)?;
        finite("calibration.range_distortion", &c.range_distortion)?;
        non_negative("initial_pose_sigma", &self.initial_pose_sigma)?;
        non_negative("global_init_sigma", &self.global_init_sigma)?;
        check_odometry_scale(&self.odometry_scale)?;
        check_recovery(&self.recovery)
    }
}

fn check_odometry_scale(s: &kalmap_ekf::OdometryScaleConfig) -> Result<(), String> {
    for sigma in s.prior_sigma {
        positive("odometry_scale.prior_sigma", sigma)?;
    }
    non_negative(
        "odometry_scale.drift_sigma_per_sqrt_s",
        &s.drift_sigma_per_sqrt_s,
    )
}

fn check_recovery(r: &kalmap_ekf::RecoveryConfig) -> Result<(), String> {
    if r.min_landmarks < 3 {
        return Err(format!(
            "`recovery.min_landmarks` = {} must be at least 3 (fewer cannot fix a pose)",
            r.min_landmarks
        ));
    }
    positive("recovery.max_window_s", r.max_window_s)?;
    non_negative("recovery.retry_s", &[r.retry_s])?;
    for (key, v) in [
        ("recovery.min_explained", r.min_explained),
        ("recovery.rejected_fraction", r.rejected_fraction),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(format!("`{key}` = {v} must be in [0, 1]"));
        }
    }
    for s in r.pose_sigma {
        positive("recovery.pose_sigma", s)?;
    }
    Ok(())
}

impl CheckedConfig for VictoriaConfig {
    fn check(&self) -> Result<(), String> {
        check_filter(&self.filter)?;
        let n = &self.noise;
        non_negative(
            "noise",
            &[&[n.speed_density, n.steering_density][..], &n.additive].concat(),
        )?;
        check_association(&self.association)?;
        // Its detections carry no ids.
        if self.association.method == AssociationMethod::Known {
            return Err(format!(
                "`association.method` = {:?}: Victoria Park runs NearestNeighbor or Jcbb (its \
                 detections carry no ids)",
                self.association.method
            ));
        }
        let l = &self.limits;
        if !(l.min_m.is_finite() && l.min_m >= 0.0 && l.max_m.is_finite() && l.min_m < l.max_m) {
            return Err(format!(
                "`limits` {}..{} m must satisfy 0 ≤ min_m < max_m",
                l.min_m, l.max_m
            ));
        }
        non_negative("initial_pose_sigma", &self.initial_pose_sigma)?;
        check_odometry_scale(&self.odometry_scale)?;
        non_negative("heading_alignment_s", &[self.heading_alignment_s])?;
        positive("heading_baseline_m", self.heading_baseline_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass() {
        assert_eq!(MrclamConfig::default().check(), Ok(()));
        assert_eq!(VictoriaConfig::default().check(), Ok(()));
    }

    #[test]
    fn values_out_of_range_are_named() {
        let refused = |edit: fn(&mut MrclamConfig), key: &str| {
            let mut c = MrclamConfig::default();
            edit(&mut c);
            let e = c.check().expect_err(key);
            assert!(e.contains(key), "{key}: {e}");
        };
        refused(|c| c.filter.range_sigma_m = 0.0, "filter.range_sigma_m");
        refused(
            |c| c.filter.range_sigma_per_m = -0.1,
            "filter.range_sigma_per_m",
        );
        refused(|c| c.recovery.min_landmarks = 2, "recovery.min_landmarks");
        refused(
            |c| c.recovery.min_explained = f64::NAN,
            "recovery.min_explained",
        );
        refused(|c| c.recovery.pose_sigma[2] = 0.0, "recovery.pose_sigma");
        refused(
            |c| c.odometry_scale.prior_sigma[1] = 0.0,
            "odometry_scale.prior_sigma",
        );
        refused(
            |c| c.odometry_scale.drift_sigma_per_sqrt_s[0] = -1e-3,
            "odometry_scale.drift_sigma_per_sqrt_s",
        );
        refused(
            |c| c.filter.bearing_sigma_rad = f64::NAN,
            "filter.bearing_sigma_rad",
        );
        refused(
            |c| c.filter.gate_probability = 1.0,
            "filter.gate_probability",
        );
        refused(
            |c| c.filter.update_iterations = 0,
            "filter.update_iterations",
        );
        refused(|c| c.noise.w_per_w2 = -1.0, "noise");
        refused(|c| c.calibration.v_scale = 0.0, "calibration.v_scale");
        refused(
            |c| c.calibration.control_delay_s = f64::INFINITY,
            "control_delay_s",
        );
        refused(|c| c.initial_pose_sigma[2] = -0.1, "initial_pose_sigma");
        let mut v = VictoriaConfig::default();
        v.limits.min_m = 80.0;
        assert!(v.check().unwrap_err().contains("limits"));
        let mut v = VictoriaConfig::default();
        v.association.method = AssociationMethod::Known;
        assert!(v.check().unwrap_err().contains("association.method"));
        v.association.method = AssociationMethod::Jcbb;
        assert_eq!(v.check(), Ok(()));
        v.association.merge_probability = 1.0;
        assert!(v.check().unwrap_err().contains("merge_probability"));
        v.association.merge_probability = 0.0;
        v.heading_alignment_s = -1.0;
        assert!(v.check().unwrap_err().contains("heading_alignment_s"));
        let mut v = VictoriaConfig::default();
        v.association.provisional.score.confirm_llr = f64::NAN;
        assert!(v.check().unwrap_err().contains("score.confirm_llr"));
        let mut v = VictoriaConfig::default();
        v.association.provisional.confirm_hits = 9;
        assert!(v.check().unwrap_err().contains("confirm_hits"));
        let mut v = VictoriaConfig::default();
        v.association.match_probability = 0.0;
        assert!(
            v.check()
                .unwrap_err()
                .contains("association.match_probability")
        );
    }
}
