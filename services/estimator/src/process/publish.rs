//! Publishing the estimate (every scan) and the full state (every N-th estimate).
//!
//! Both are written straight into the loaned shared-memory sample: the estimate with
//! `placement_default`, the state slice by contiguous copies of the ids, the mean and P's rows
//! (`SymmetricCov::write_row_major`), so nothing large is built on the stack or copied twice.
//! Covariances are written row-major.

use super::{Core, wire};
use anyhow::{Context, Result};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2_bb_container::vector::Vector;
use kalmap_ekf::state::POSE_DIM;
use kalmap_protocol::services::{self, qos};
use kalmap_protocol::{
    Estimate, HealthReport, Ipc, LandmarkEstimate, MAX_LANDMARKS, StateHeader, estimate_flags,
    state_len,
};
use std::time::{Duration, Instant};

/// The filter's health verdict in its wire form, with how often it inflated its pose covariance
/// and how often it re-localized.
pub fn health_report(
    h: &kalmap_ekf::HealthStatus,
    pose_inflations: u64,
    recoveries: u64,
) -> HealthReport {
    HealthReport {
        state: kalmap_wire::health_code(h.health),
        window_observations: h.window_observations as u32,
        // JSON has no infinity: a gated-out innovation with an infinite NIS is sent as MAX.
        nis_sum: h.nis_sum.min(f64::MAX),
        dof: h.dof,
        pose_inflations: u32::try_from(pose_inflations).unwrap_or(u32::MAX),
        recoveries: u32::try_from(recoveries).unwrap_or(u32::MAX),
        reserved: 0,
        degraded_above: h.degraded_above,
        lost_above: h.lost_above,
        since_accepted_s: h.since_accepted_s,
        lost_after_s: h.lost_after_s,
    }
}

pub struct Publisher {
    estimate: iceoryx2::port::publisher::Publisher<Ipc, Estimate, ()>,
    estimate_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    state: iceoryx2::port::publisher::Publisher<Ipc, [f64], StateHeader>,
    state_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    state_every: u64,
    /// The state topic counts its own messages (seq is per publisher).
    state_seq: u64,
    /// When the oldest estimate not yet notified was sent.
    unnotified_since: Option<Instant>,
}

/// How long estimates published back to back may wait for one notification: consumers drain
/// everything queued when woken, so a burst of inputs wakes them once, not once per estimate.
const NOTIFY_COALESCE: Duration = Duration::from_millis(1);

impl Publisher {
    pub fn new(node: &Node<Ipc>, state_every: u64) -> Result<Self> {
        Ok(Self {
            estimate: services::estimate_service(node)?
                .publisher_builder()
                .create()
                .context("estimate publisher")?,
            estimate_notifier: services::estimate_events(node)?
                .notifier_builder()
                .create()
                .context("estimate notifier")?,
            state: services::state_service(node)?
                .publisher_builder()
                .initial_max_slice_len(qos::STATE_INITIAL_SLICE_LEN)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .create()
                .context("state publisher")?,
            state_notifier: services::state_events(node)?
                .notifier_builder()
                .create()
                .context("state notifier")?,
            state_every: state_every.max(1),
            state_seq: 0,
            unnotified_since: None,
        })
    }

    /// Serves history to late subscribers even while no estimate is being published.
    pub fn update_connections(&self) {
        let _ = self.estimate.update_connections();
        let _ = self.state.update_connections();
    }

    /// Notifies the estimates sent since the last notification: at once with `now`, else
    /// once the oldest has waited [`NOTIFY_COALESCE`].
    pub fn notify_estimates(&mut self, now: bool) {
        let due = self
            .unnotified_since
            .is_some_and(|since| now || since.elapsed() >= NOTIFY_COALESCE);
        if due {
            let _ = self.estimate_notifier.notify();
            self.unnotified_since = None;
        }
    }

    /// Sends the estimate (and every `state_every`-th time the full state); the estimate's
    /// notification may be deferred to [`Self::notify_estimates`], the state's is not.
    pub fn publish(&mut self, core: &mut Core) -> Result<()> {
        let seq = core.next_estimate_seq;
        core.next_estimate_seq += 1;
        let ekf = core.estimator.ekf();
        let state = ekf.state();
        let stamp_ns = core.estimator.last_stamp_ns().unwrap_or(0);
        let mut sample =
            kalmap_protocol::loan_default(&self.estimate).context("loaning an estimate")?;
        let e = sample.payload_mut();
        let pose = state.pose();
        let cov = state.pose_cov();
        e.stamp_ns = stamp_ns;
        e.seq = seq;
        e.mode = wire::mode_code(ekf.mode());
        e.association = wire::association_code(ekf.association().method);
        e.flags = estimate_flags::INITIALIZED;
        e.x_m = pose[0];
        e.y_m = pose[1];
        e.theta_rad = pose[2];
        for r in 0..3 {
            for c in 0..3 {
                e.pose_cov[3 * r + c] = cov[(r, c)];
            }
        }
        let counters = ekf.counters();
        e.input_seq = core.last_input_seq;
        e.observations_used = counters.observations_used;
        e.observations_rejected = counters.observations_rejected;
        // Whole messages refused (the reorder buffer's drops are among them).
        e.inputs_dropped = core.rejections.messages + core.estimator.inputs_refused();
        e.steps = core.estimator.inputs_processed();
        e.estimator_instance = core.instance;
        // Only confirmed landmarks are published; tentative ones are still being vetted.
        e.landmarks_total = ekf.confirmed_landmarks().count() as u64;
        for (id, mean, c) in ekf.confirmed_landmarks().take(MAX_LANDMARKS) {
            let lm = LandmarkEstimate {
                landmark_id: id,
                x_m: mean[0],
                y_m: mean[1],
                cov_m2: [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]],
                ..LandmarkEstimate::default()
            };
            // Capacity is MAX_LANDMARKS and we take at most that many.
            let _ = e.landmarks.push(lm);
        }
        if e.landmarks_total as usize > MAX_LANDMARKS {
            e.flags |= estimate_flags::LANDMARKS_TRUNCATED;
        }
        if core.joined_late {
            e.flags |= estimate_flags::JOINED_LATE;
        }
        e.rejected = *core.rejections.counts();
        let recoveries = core.estimator.recoveries();
        e.health = health_report(
            &core.estimator.health(),
            core.estimator.pose_inflations(),
            recoveries,
        );
        if recoveries > core.published_recoveries {
            e.flags |= estimate_flags::RECOVERED;
            core.published_recoveries = recoveries;
        }
        e.association_stats = core.scoring.stats(ekf);
        if core.resume.resumed {
            e.flags |= estimate_flags::RESUMED_FROM_CHECKPOINT;
        }
        if core.resume.controls_missed.is_some_and(|n| n > 0) {
            e.flags |= estimate_flags::CONTROLS_MISSED;
        }
        sample.send().context("sending an estimate")?;
        self.unnotified_since.get_or_insert_with(Instant::now);
        if seq.is_multiple_of(self.state_every) {
            // The state takes a while at scale: let the estimate's consumers go on first.
            self.notify_estimates(true);
            self.publish_state(core, stamp_ns)?;
        }
        Ok(())
    }

    fn publish_state(&mut self, core: &Core, stamp_ns: u64) -> Result<()> {
        let seq = self.state_seq;
        self.state_seq += 1;
        let ekf = core.estimator.ekf();
        let state = ekf.state();
        let n = state.landmark_count();
        let d = POSE_DIM + 2 * n;
        let ids = state.landmark_ids();
        let mean = state.mean();
        let cov = ekf.covariance_now();
        let mut sample = self
            .state
            .loan_slice_uninit(state_len(n))
            .context("loaning the state")?;
        *sample.user_header_mut() = StateHeader {
            stamp_ns,
            seq,
            mode: wire::mode_code(ekf.mode()),
            n_landmarks: n as u32,
            input_seq: core.last_input_seq,
            estimator_instance: core.instance,
            association: wire::association_code(ekf.association().method),
            ..StateHeader::default()
        };
        anyhow::ensure!(
            ids.len() == n && mean.len() == d && cov.dim() == d,
            "inconsistent filter state: {} ids, {} means, P {}² for {n} landmarks",
            ids.len(),
            mean.len(),
            cov.dim()
        );
        let payload = sample.payload_mut();
        let (ids_out, rest) = payload.split_at_mut(n);
        let (mean_out, cov_out) = rest.split_at_mut(d);
        for (o, id) in ids_out.iter_mut().zip(ids) {
            o.write(f64::from(*id));
        }
        for (o, m) in mean_out.iter_mut().zip(mean.iter()) {
            o.write(*m);
        }
        cov.write_row_major(cov_out);
        // SAFETY: the payload is n + d + d² elements (state_len); the lengths were checked
        // above, so the two loops write the first n + d and write_row_major all d² of the rest.
        let sample = unsafe { sample.assume_init() };
        sample.send().context("sending the state")?;
        let _ = self.state_notifier.notify();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kalmap_ekf::observation::RangeBearing;
    use kalmap_ekf::{AssociationMethod, Input, Mode, Observation};
    use kalmap_protocol::Health;

    #[test]
    fn the_health_report_carries_the_inflations_and_recoveries_and_saturates() {
        let status = kalmap_ekf::HealthStatus {
            health: kalmap_ekf::Health::Lost,
            window_observations: 3,
            nis_sum: f64::INFINITY,
            dof: 6,
            degraded_above: 12.0,
            lost_above: 20.0,
            since_accepted_s: 7.5,
            lost_after_s: 5.0,
        };
        let report = health_report(&status, 17, 2);
        assert_eq!((report.pose_inflations, report.recoveries), (17, 2));
        assert_eq!(report.health().expect("valid"), Health::Lost);
        assert_eq!(report.nis_sum, f64::MAX, "JSON has no infinity");
        let saturated = health_report(&status, u64::MAX, u64::MAX);
        assert_eq!(
            (saturated.pose_inflations, saturated.recoveries),
            (u32::MAX, u32::MAX)
        );
    }

    /// The state message, received through shared memory, equals the filter's ids, mean and
    /// covariance in every element (P row-major, both triangles).
    #[test]
    fn the_state_message_equals_the_filter_element_by_element() {
        let domain = kalmap_test_support::TestDomain::new("pubstate");
        let node = kalmap_protocol::create_node(domain.name(), "test").expect("node");
        let mut core = super::super::fuzz::core(Mode::Slam, AssociationMethod::Known);
        // 45 landmarks ahead of the robot: P is 93 × 93, across the copy's 32-row tiles.
        let observations: Vec<Observation> = (0..45u32)
            .map(|k| Observation {
                landmark_id: 100 + k,
                z: RangeBearing {
                    range_m: 3.0 + 0.2 * f64::from(k % 9),
                    bearing_rad: -1.2 + 0.05 * f64::from(k),
                },
            })
            .collect();
        for (step, stamp_ns) in [1_000_000_000u64, 1_100_000_000].into_iter().enumerate() {
            let input = Input::Scan {
                stamp_ns,
                observations: observations[..20 + 25 * step].to_vec(),
            };
            core.estimator.process(&input).expect("in order");
        }
        let states = services::state_service(&node)
            .expect("state service")
            .subscriber_builder()
            .create()
            .expect("state subscriber");
        let mut publisher = Publisher::new(&node, 1).expect("publisher");
        publisher.publish(&mut core).expect("published");
        publisher.notify_estimates(true);

        let sample = states.receive().expect("receive").expect("a state");
        let state = core.estimator.ekf().state();
        let n = state.landmark_count();
        let d = kalmap_protocol::state_dim(n);
        assert_eq!(n, 45);
        assert_eq!(sample.user_header().n_landmarks as usize, n);
        let payload = sample.payload();
        assert_eq!(payload.len(), state_len(n));
        for (i, id) in state.landmark_ids().iter().enumerate() {
            assert_eq!(payload[i], f64::from(*id), "id {i}");
        }
        for (i, m) in state.mean().iter().enumerate() {
            assert_eq!(payload[n + i], *m, "mean {i}");
        }
        let cov = state.cov();
        for r in 0..d {
            for c in 0..d {
                assert_eq!(payload[n + d + r * d + c], cov[(r, c)], "P({r}, {c})");
            }
        }
    }
}
