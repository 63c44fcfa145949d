//! The simulated range-bearing sensor: range and field-of-view limits, Gaussian noise, a fixed
//! scan period, true landmark ids; optional clutter, misses, hidden ids and a range-bias fault.

use super::rng::{Stream, stream_rng};
use super::scenario::SensorConfig;
use super::world::World;
use kalmap_ekf::UNKNOWN_ID;
use kalmap_ekf::angle::wrap_angle;
use kalmap_ekf::observation::RangeBearingModel;
use nalgebra::Vector3;
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rand_distr::{Distribution, Poisson};

/// A noisy observation: the id the sensor reports, and (for scoring only) what caused it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueObservation {
    /// The reported id; [`kalmap_ekf::UNKNOWN_ID`] when ids are hidden or for clutter.
    pub landmark_id: u32,
    /// The landmark that caused it; `None` for clutter.
    pub true_id: Option<u32>,
    pub range_m: f64,
    pub bearing_rad: f64,
}

pub(crate) fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

#[derive(Debug, Clone)]
pub struct SensorSim {
    world: World,
    config: SensorConfig,
    model: RangeBearingModel,
    epoch_ns: u64,
    period_ns: u64,
    rng: ChaCha8Rng,
}

impl SensorSim {
    pub fn new(world: World, config: SensorConfig, epoch_ns: u64, seed: u64) -> Self {
        Self {
            model: RangeBearingModel::new(config.offset_m),
            period_ns: (config.period_s * 1e9).round() as u64,
            world,
            config,
            epoch_ns,
            rng: stream_rng(seed, Stream::Sensor),
        }
    }

    /// Whether a scan is taken at `stamp_ns` (every `period_s` from the epoch).
    pub fn is_due(&self, stamp_ns: u64) -> bool {
        stamp_ns >= self.epoch_ns
            && (stamp_ns - self.epoch_ns).is_multiple_of(self.period_ns.max(1))
    }

    /// The injected range bias at `stamp_ns` (0 outside the configured window).
    fn range_bias_at(&self, stamp_ns: u64) -> f64 {
        let t_s = stamp_ns.saturating_sub(self.epoch_ns) as f64 * 1e-9;
        self.config
            .range_bias
            .filter(|b| (b.from_s..b.until_s).contains(&t_s))
            .map_or(0.0, |b| b.bias_m)
    }

    /// Scans from the true pose, if a scan is due at `stamp_ns`. Landmarks in id order.
    pub fn observe(&mut self, stamp_ns: u64, truth: &Vector3<f64>) -> Option<Vec<TrueObservation>> {
        if !self.is_due(stamp_ns) {
            return None;
        }
        let mut scan = Vec::new();
        let half_fov = 0.5 * self.config.fov_rad;
        let bias_m = self.range_bias_at(stamp_ns);
        for (id, position) in &self.world.landmarks {
            let Some(pred) = self.model.predict(truth, position) else {
                continue;
            };
            let (range, bearing) = (pred.z[0], pred.z[1]);
            if range > self.config.max_range_m || bearing.abs() > half_fov {
                continue;
            }
            // Draw both numbers for every visible landmark so the stream stays aligned.
            let noisy_range = range + self.config.range_sigma_m * gaussian(&mut self.rng) + bias_m;
            let noisy_bearing =
                wrap_angle(bearing + self.config.bearing_sigma_rad * gaussian(&mut self.rng));
            // A miss is drawn only when misses are configured, so runs without them keep their stream.
            let missed = self.config.miss_probability > 0.0
                && self.rng.random::<f64>() < self.config.miss_probability;
            if noisy_range > 0.0 && !missed {
                let reported = if self.config.hide_ids {
                    UNKNOWN_ID
                } else {
                    *id
                };
                scan.push(TrueObservation {
                    landmark_id: reported,
                    true_id: Some(*id),
                    range_m: noisy_range,
                    bearing_rad: noisy_bearing,
                });
            }
        }
        if self.config.clutter_per_scan > 0.0 {
            let count = Poisson::new(self.config.clutter_per_scan)
                .map_or(0.0, |p| p.sample(&mut self.rng)) as usize;
            for _ in 0..count {
                let range_m = self.rng.random_range(0.5..self.config.max_range_m.max(0.6));
                let bearing_rad = self.rng.random_range(-half_fov..=half_fov);
                scan.push(TrueObservation {
                    landmark_id: UNKNOWN_ID,
                    true_id: None,
                    range_m,
                    bearing_rad,
                });
            }
        }
        if self.config.hide_ids || self.config.clutter_per_scan > 0.0 {
            // The order must not give away which detections are clutter.
            scan.shuffle(&mut self.rng);
        }
        Some(scan)
    }
}
