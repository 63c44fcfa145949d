//! Property test of the input boundary: random and adversarial odometry, scans and mode
//! requests go through the same validation, reorder and mode-request code the process runs
//! (no iceoryx2). Every message is either queued for the filter or counted with a reason;
//! every observation of a queued scan is either passed on or counted with a reason; where the
//! generator planted exactly one defect, the reason must be that defect; and the counters in
//! the estimate add up to the harness's own tally. `--nocapture` prints the counts.

use super::convert::{queue_odometry, queue_scan, validate_observation};
use super::limits::InputLimits;
use super::mode_server::apply;
use super::rejections::Rejections;
use super::reorder::ReorderBuffer;
use super::{Core, wire};
use kalmap_ekf::{AssociationMethod, Estimator, Input, Mode};
use kalmap_protocol::{
    Association, ControlKind, ModeRequest, Odometry, Rejection, RejectionCounts, Scan, Sighting,
    UNKNOWN_LANDMARK, Vector,
};
use kalmap_run_setup::filter_source::FilterSource;
use kalmap_sim::Scenario;
use rand::seq::IndexedRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::time::{Duration, Instant};

/// The fuzz's draws, on a seeded ChaCha8 stream (`rand`).
trait Draw: RngExt {
    /// One of `items` (not empty), uniformly.
    fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        *items.choose(self).expect("something to pick from")
    }

    /// Any bit pattern, or one of the values that break careless code.
    fn nasty(&mut self) -> f64 {
        if self.random_bool(0.3) {
            return f64::from_bits(self.random());
        }
        self.pick(&[
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -1.0,
            1e300,
            PI,
            -PI,
            PI.next_up(),
            (-PI).next_up(),
            1e-300,
        ])
    }
}

impl<R: RngExt> Draw for R {}

fn non_finite(rng: &mut ChaCha8Rng) -> f64 {
    rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN])
}

/// What the generator planted: `None` = random, anything may happen; `Some(None)` = valid.
type Expect = Option<Option<Rejection>>;

const IDS: u32 = 40;

fn limits() -> InputLimits {
    InputLimits {
        max_range_m: 30.0,
        max_speed_mps: 5.0,
        max_yaw_rate_radps: 2.0,
        // Below the 64 a message can hold, so over-long scans can be sent.
        max_observations: 48,
        max_stamp_jump_s: 60.0,
    }
}

fn observation(rng: &mut ChaCha8Rng, l: &InputLimits, core: &Core) -> (Sighting, Expect) {
    let ekf = core.estimator.ekf();
    let known = ekf.association().method == AssociationMethod::Known;
    let localization = ekf.mode() == Mode::Localization;
    let mut o = Sighting {
        landmark_id: rng.random_range(0..IDS),
        // Truth is only scored, never estimated with: any value must be harmless.
        truth_id: rng.random(),
        range_m: rng.random_range(0.5..l.max_range_m),
        bearing_rad: rng.random_range(-PI..PI).max((-PI).next_up()),
    };
    let kind = rng.random_range(0..10);
    let expect = match kind {
        0 => {
            if rng.random_bool(0.5) {
                o.range_m = non_finite(rng);
            } else {
                o.bearing_rad = non_finite(rng);
            }
            Some(Some(Rejection::NonFinite))
        }
        1 => {
            o.range_m = -rng.random_range(f64::MIN_POSITIVE..1e6);
            Some(Some(Rejection::RangeNegative))
        }
        2 => {
            o.range_m = rng.pick(&[0.0, l.max_range_m.next_up(), 1e9, f64::MAX]);
            Some(Some(Rejection::RangeOutOfLimits))
        }
        3 => {
            o.bearing_rad = rng.pick(&[-PI, PI.next_up(), 7.0, -100.0, f64::MAX]);
            Some(Some(Rejection::BearingOutOfRange))
        }
        4 => {
            o.landmark_id = UNKNOWN_LANDMARK;
            Some(known.then_some(Rejection::MissingLandmarkId))
        }
        5 => {
            o.landmark_id = IDS + 1_000 + rng.random_range(0..8);
            // Ids outside the map only matter in known-association localization (a map frozen
            // from SLAM may hold such ids: they were valid new landmarks then).
            let lacks = localization && ekf.fixed_map().get(o.landmark_id).is_none();
            Some((known && lacks).then_some(Rejection::UnknownLandmarkId))
        }
        6 => {
            let any: u32 = rng.random();
            o.landmark_id = rng.pick(&[any, UNKNOWN_LANDMARK, 0, u32::MAX - 1, 1_000_000]);
            o.range_m = rng.nasty();
            o.bearing_rad = rng.nasty();
            None
        }
        _ => {
            let fixed_map_lacks = localization && ekf.fixed_map().get(o.landmark_id).is_none();
            Some((known && fixed_map_lacks).then_some(Rejection::UnknownLandmarkId))
        }
    };
    (o, expect)
}

/// The harness's own bookkeeping, checked against the estimator's counters at the end.
#[derive(Default)]
struct Tally {
    messages: u64,
    /// The filter's global updates (compressed) by the end.
    global_updates: u64,
    queued: u64,
    refused: u64,
    observations: u64,
    observations_passed: u64,
    by_reason: BTreeMap<Rejection, u64>,
    planted_checked: u64,
    mode_requests: u64,
    mode_accepted: u64,
    filter_inputs: u64,
}

impl Tally {
    fn count(&mut self, r: Rejection) {
        *self.by_reason.entry(r).or_default() += 1;
    }
}

/// Per-stream clocks of the generator.
struct Streams {
    stamp_ns: [u64; 2],
    seq: [u64; 2],
}

impl Streams {
    /// Mostly advancing stamps and seqs, sometimes a step back, a repeat, or one stamp far in
    /// the future (a corrupt clock: refused, and the stream goes on at its own time).
    fn next(&mut self, rng: &mut ChaCha8Rng, k: usize) -> (u64, u64) {
        let r = rng.random_range(0..100);
        if r < 2 {
            // Back in time (still queued if the buffer has not released that far).
            let back = rng.random_range(0..3_000_000_000);
            return (self.stamp_ns[k].saturating_sub(back), self.seq[k] + 1);
        }
        if r < 4 {
            return (self.stamp_ns[k], self.seq[k]); // a repeat: same seq, same stamp
        }
        if r < 5 {
            let ahead = 61_000_000_000 + rng.random_range(0..u64::MAX / 2);
            return (self.stamp_ns[k].saturating_add(ahead), self.seq[k] + 1);
        }
        self.stamp_ns[k] += 1 + rng.random_range(0..200_000_000);
        self.seq[k] += 1;
        (self.stamp_ns[k], self.seq[k])
    }
}

struct Files {
    dir: std::path::PathBuf,
}

impl Files {
    fn new(core: &Core) -> Self {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("kalmap-fuzz-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let map = sim_scenario(core).known_map(1).expect("map");
        std::fs::write(dir.join("good.txt"), map.to_text()).expect("write");
        std::fs::write(dir.join("malformed.txt"), "1 0 0 1 0 1\n2 0 zero 1 0 1\n").expect("w");
        std::fs::write(dir.join("npsd.txt"), "3 0 0 1 2 1\n").expect("write");
        Self { dir }
    }
    fn path(&self, name: &str) -> String {
        self.dir.join(name).to_string_lossy().into_owned()
    }
}

impl Drop for Files {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn mode_request(rng: &mut ChaCha8Rng, files: &Files, seq: u64) -> (ModeRequest, Option<Rejection>) {
    let mode = rng.pick(&[0u32, 1, 2, 0, 1, 2, 3, u32::MAX]);
    let association = rng.pick(&[0u32, 1, 2, 1, 0, 4, u32::MAX]);
    let mut request = ModeRequest {
        seq,
        mode,
        association,
        ..ModeRequest::default()
    };
    let file = rng.pick(&[
        "",
        "",
        "good.txt",
        "missing.txt",
        "malformed.txt",
        "npsd.txt",
    ]);
    let file_reason = match file {
        "missing.txt" => Some(Rejection::UnreadableFile),
        "malformed.txt" => Some(Rejection::MalformedFile),
        "npsd.txt" => Some(Rejection::NonPsdCovariance),
        _ => None,
    };
    if !file.is_empty() {
        let path = files.path(file);
        request = if rng.random_bool(0.5) {
            request.with_map_path(&path)
        } else {
            request.with_prior_path(&path)
        }
        .expect("short ASCII path");
    }
    // Checked in this order by the server; a valid request may still not apply.
    let expect = if mode > 2 {
        Some(Rejection::UnknownMode)
    } else if association > 3 {
        Some(Rejection::UnknownAssociation)
    } else {
        file_reason
    };
    (request, expect)
}

/// The simulated world the fuzzed core runs on.
fn sim_scenario(core: &Core) -> &Scenario {
    match &core.source {
        FilterSource::Sim { scenario, .. } => scenario,
        FilterSource::Dataset(_) => unreachable!("the fuzz core runs on sim:loop"),
    }
}

pub(super) fn core(mode: Mode, method: AssociationMethod) -> Core {
    let scenario = Scenario::builtin("loop").expect("built-in");
    let association = scenario.association_config(method);
    let ekf = scenario
        .filter_for(mode, 1, association, None, None)
        .expect("filter");
    Core {
        source: FilterSource::Sim {
            scenario: Box::new(scenario),
            seed: 1,
        },
        estimator: Estimator::new(ekf),
        reorder: ReorderBuffer::new(Duration::from_millis(500), Duration::from_secs(60)),
        instance: 0,
        next_estimate_seq: 0,
        last_input_seq: 0,
        joined_late: false,
        initialised: true,
        limits: limits(),
        rejections: Rejections::default(),
        resume: super::checkpoint::Resume::default(),
        no_truth_warnings: 0,
        located_at_ns: None,
        scoring: super::scoring::Scoring::default(),
        published_recoveries: 0,
    }
}

/// Drains what the reorder buffer releases into the filter (the first `filter_budget`
/// inputs; after that only counted, to keep the run short).
fn drain(core: &mut Core, now: Instant, tally: &mut Tally, filter_budget: u64) {
    while let Some((_, input)) = core.reorder.pop_ready(now) {
        tally.filter_inputs += 1;
        if tally.filter_inputs <= filter_budget
            && let Err(e) = core.estimator.process(&input)
        {
            panic!("the reorder buffer released an input out of order: {e}");
        }
    }
}

/// Runs `messages` messages from `seed`; returns the tally.
fn fuzz(messages: u64, seed: u64, start: (Mode, AssociationMethod), budget: u64) -> Tally {
    fuzz_core(core(start.0, start.1), messages, seed, budget)
}

fn fuzz_core(mut core: Core, messages: u64, seed: u64, budget: u64) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let files = Files::new(&core);
    let l = core.limits;
    let mut tally = Tally::default();
    let mut streams = Streams {
        stamp_ns: [sim_scenario(&core).epoch_ns; 2],
        seq: [0; 2],
    };
    let t0 = Instant::now();
    for m in 0..messages {
        tally.messages += 1;
        let now = t0 + Duration::from_millis(m);
        let before = *core.rejections.counts();
        let kind = rng.random_range(0..1000);
        if kind < 5 {
            // A mode request (the server counts a refusal; no reply without iceoryx2).
            tally.mode_requests += 1;
            let (request, expect) = mode_request(&mut rng, &files, m);
            let outcome = apply(&mut core, &request);
            match (&outcome, expect) {
                (Ok(_), None) => {
                    tally.mode_accepted += 1;
                    tally.queued += 1;
                }
                (Err((r, words)), Some(e)) => {
                    assert_eq!(*r, e, "mode request {request:?}: {words}");
                    assert!(!words.is_empty());
                    tally.planted_checked += 1;
                }
                (Err((r, words)), None) => {
                    assert_eq!(*r, Rejection::ModeNotApplicable, "{request:?}: {words}");
                }
                (Ok(mode), Some(e)) => panic!("{request:?} accepted ({mode}), expected {e}"),
            }
            if let Err((r, words)) = outcome {
                core.rejections.refuse(r, "mode request", m, &words);
                tally.count(r);
                tally.refused += 1;
            }
        } else if kind < 500 {
            let (stamp_ns, seq) = streams.next(&mut rng, 0);
            let mut o = Odometry {
                stamp_ns,
                seq,
                v_mps: rng.random_range(-l.max_speed_mps..l.max_speed_mps),
                omega_radps: rng.random_range(-l.max_yaw_rate_radps..l.max_yaw_rate_radps),
                steer_rad: 0.0,
                model: ControlKind::Unicycle.as_u32(),
                _pad: 0,
                end_stamp_ns: 0,
            };
            let expect: Expect = match rng.random_range(0..10) {
                0 => {
                    match rng.random_range(0..3) {
                        0 => o.v_mps = non_finite(&mut rng),
                        1 => o.omega_radps = non_finite(&mut rng),
                        _ => o.steer_rad = non_finite(&mut rng),
                    }
                    Some(Some(Rejection::NonFinite))
                }
                1 => {
                    o.model = rng.pick(&[ControlKind::Ackermann.as_u32(), 2, u32::MAX]);
                    Some(Some(Rejection::MotionModelMismatch))
                }
                2 => {
                    if rng.random_bool(0.5) {
                        o.v_mps = l.max_speed_mps.next_up() * rng.pick(&[1.0, -1.0, 1e6]);
                    } else {
                        o.omega_radps =
                            -l.max_yaw_rate_radps.next_up() * rng.random_range(1.0..1e3);
                    }
                    Some(Some(Rejection::ControlOutOfLimits))
                }
                3 => {
                    o.v_mps = rng.nasty();
                    o.omega_radps = rng.nasty();
                    o.steer_rad = rng.nasty();
                    let any: u32 = rng.random();
                    o.model = rng.pick(&[0, 0, 1, any]);
                    None
                }
                _ => Some(None),
            };
            let queued = queue_odometry(&mut core, &o, now);
            account(&mut tally, &before, core.rejections.counts(), queued, 0, 0);
            if let Some(planted) = expect {
                check_planted(&mut tally, &before, &core, queued, planted, "odometry");
            }
        } else {
            let (stamp_ns, seq) = streams.next(&mut rng, 1);
            let mut scan = Scan {
                stamp_ns,
                seq,
                ..Scan::default()
            };
            let n = if rng.random_bool(0.05) {
                l.max_observations + 1 + rng.random_range(0..16)
            } else {
                rng.random_range(0..12)
            };
            let mut planted = Vec::new();
            for _ in 0..n.min(kalmap_protocol::MAX_OBSERVATIONS) {
                let (o, e) = observation(&mut rng, &l, &core);
                planted.push((o, e));
                let _ = scan.observations.push(o);
            }
            let n = scan.observations.len();
            let queued = queue_scan(&mut core, &scan, now);
            let after = *core.rejections.counts();
            let dropped = if queued {
                after.total() - before.total()
            } else {
                0
            };
            account(&mut tally, &before, &after, queued, n as u64, dropped);
            if n > l.max_observations {
                check_planted(
                    &mut tally,
                    &before,
                    &core,
                    queued,
                    Some(Rejection::TooManyObservations),
                    "scan",
                );
            } else if queued {
                // Each planted defect is the reason counted for its observation.
                let mut expected = RejectionCounts::default();
                let mut exact = true;
                for (o, e) in &planted {
                    match e {
                        Some(Some(r)) => expected.add(*r),
                        Some(None) => {}
                        None => {
                            exact = false;
                            // Random: whatever it is, the validator must say the same again.
                            if let Err(r) = validate_observation(o, &l, core.estimator.ekf()) {
                                expected.add(r);
                            }
                        }
                    }
                }
                let mut delta = RejectionCounts::default();
                for r in Rejection::ALL {
                    for _ in 0..after.get(*r) - before.get(*r) {
                        delta.add(*r);
                    }
                }
                assert_eq!(delta, expected, "scan {scan:?}");
                if exact {
                    tally.planted_checked += 1;
                }
            }
        }
        drain(&mut core, now, &mut tally, budget);
    }
    // Let every stream stall: everything still queued is released.
    drain(
        &mut core,
        t0 + Duration::from_secs(1 << 30),
        &mut tally,
        budget,
    );
    assert_eq!(core.reorder.pending(), 0);
    let accepted_inputs = tally.queued - tally.mode_accepted;
    assert_eq!(
        tally.filter_inputs, accepted_inputs,
        "every queued input reached the filter"
    );
    // The estimator's counters are the harness's tally.
    let counts = core.rejections.counts();
    for r in Rejection::ALL {
        assert_eq!(
            counts.get(*r),
            tally.by_reason.get(r).copied().unwrap_or(0),
            "{r}"
        );
    }
    assert_eq!(tally.queued + tally.refused, tally.messages);
    assert_eq!(
        tally.observations,
        tally.observations_passed + observation_rejections(&tally)
    );
    let health = core.estimator.health();
    assert!(health.nis_sum >= 0.0 && health.degraded_above.is_finite());
    let _ = wire::mode_code(core.estimator.ekf().mode());
    tally.global_updates = core.estimator.ekf().global_updates();
    tally
}

/// Books one odometry or scan message: queued or refused with exactly one reason; a queued
/// scan's observations passed or dropped with a reason each.
fn account(
    tally: &mut Tally,
    before: &RejectionCounts,
    after: &RejectionCounts,
    queued: bool,
    observations: u64,
    dropped: u64,
) {
    for r in Rejection::ALL {
        for _ in 0..after.get(*r) - before.get(*r) {
            tally.count(*r);
        }
    }
    if queued {
        tally.queued += 1;
        tally.observations += observations;
        tally.observations_passed += observations - dropped;
        assert_eq!(after.total() - before.total(), dropped);
    } else {
        tally.refused += 1;
        assert_eq!(after.total() - before.total(), 1, "one reason per refusal");
    }
}

fn observation_rejections(tally: &Tally) -> u64 {
    // Observation-level reasons counted for queued scans only.
    tally.observations - tally.observations_passed
}

/// A message with one planted defect is refused for it; a valid one is queued unless the
/// reorder buffer refused it (late or repeated), which is counted too.
fn check_planted(
    tally: &mut Tally,
    before: &RejectionCounts,
    core: &Core,
    queued: bool,
    planted: Option<Rejection>,
    what: &str,
) {
    let after = core.rejections.counts();
    let reason = Rejection::ALL
        .iter()
        .copied()
        .find(|r| after.get(*r) > before.get(*r));
    match planted {
        Some(p) => {
            assert!(!queued, "{what} with {p} was queued");
            assert_eq!(reason, Some(p), "{what}");
        }
        None if !queued => assert!(
            matches!(
                reason,
                Some(Rejection::StampTooOld | Rejection::DuplicateSeq | Rejection::StampJump)
            ),
            "a valid {what} refused for {reason:?}"
        ),
        None => {}
    }
    tally.planted_checked += 1;
}

fn report(name: &str, t: &Tally, elapsed: Duration) {
    eprintln!(
        "{name}: {} messages ({} queued, {} refused; {} mode requests, {} accepted), {} observations ({} passed), {} planted defects checked, {} filter inputs, {:.1} s",
        t.messages,
        t.queued,
        t.refused,
        t.mode_requests,
        t.mode_accepted,
        t.observations,
        t.observations_passed,
        t.planted_checked,
        t.filter_inputs,
        elapsed.as_secs_f64()
    );
    for (r, n) in &t.by_reason {
        eprintln!("  {r}: {n}");
    }
}

const STARTS: [(Mode, AssociationMethod); 4] = [
    (Mode::Slam, AssociationMethod::Known),
    (Mode::Localization, AssociationMethod::Known),
    (Mode::PriorSlam, AssociationMethod::NearestNeighbor),
    (Mode::Localization, AssociationMethod::Jcbb),
];

/// A million messages in four quarters, one per start (separate tests, so the harness runs
/// them side by side), every queued input through the real filter.
fn fuzz_a_quarter_million_messages(k: usize) {
    let started = Instant::now();
    let start = STARTS[k];
    let t = fuzz(250_000, 0xf00d + k as u64, start, u64::MAX);
    report(&format!("{start:?}"), &t, started.elapsed());
    assert_eq!(t.messages, 250_000);
}

#[test]
fn fuzz_a_quarter_million_messages_in_slam_known() {
    fuzz_a_quarter_million_messages(0);
}

#[test]
fn fuzz_a_quarter_million_messages_in_localization_known() {
    fuzz_a_quarter_million_messages(1);
}

#[test]
fn fuzz_a_quarter_million_messages_in_prior_slam_nn() {
    fuzz_a_quarter_million_messages(2);
}

#[test]
fn fuzz_a_quarter_million_messages_in_localization_jcbb() {
    fuzz_a_quarter_million_messages(3);
}

/// The same through the compressed filter (mode switches settle it, landmarks come and go).
#[test]
fn fuzz_the_compressed_filter() {
    let started = Instant::now();
    for (k, start) in STARTS.iter().enumerate() {
        let mut c = core(start.0, start.1);
        c.estimator.ekf_mut().set_compressed(true);
        c.estimator.ekf_mut().set_compressed_caps(16, 32);
        let t = fuzz_core(c, 50_000, 0xc0ffee + k as u64, u64::MAX);
        assert_eq!(t.messages, 50_000);
        assert!(t.global_updates > 0, "{start:?}: the compressed filter ran");
        report(&format!("compressed {start:?}"), &t, started.elapsed());
    }
}

#[test]
fn refusals_of_mode_requests_say_why() {
    let mut core = core(Mode::Slam, AssociationMethod::Known);
    let files = Files::new(&core);
    let cases = [
        (
            ModeRequest::new(1, kalmap_protocol::EstimatorMode::Slam, Association::Known),
            None,
        ),
        (
            ModeRequest {
                mode: 7,
                ..ModeRequest::default()
            },
            Some((Rejection::UnknownMode, "invalid mode value 7")),
        ),
        (
            ModeRequest::new(
                2,
                kalmap_protocol::EstimatorMode::Localization,
                Association::Keep,
            )
            .with_map_path(&files.path("missing.txt"))
            .expect("path"),
            Some((Rejection::UnreadableFile, "cannot read map file")),
        ),
        (
            ModeRequest::new(
                3,
                kalmap_protocol::EstimatorMode::PriorSlam,
                Association::Keep,
            )
            .with_prior_path(&files.path("npsd.txt"))
            .expect("path"),
            Some((Rejection::NonPsdCovariance, "npsd.txt:1: landmark 3")),
        ),
        (
            ModeRequest::new(
                4,
                kalmap_protocol::EstimatorMode::Localization,
                Association::Keep,
            )
            .with_map_path(&files.path("malformed.txt"))
            .expect("path"),
            Some((
                Rejection::MalformedFile,
                "malformed.txt:2: \"zero\" is not a number",
            )),
        ),
    ];
    for (request, expect) in cases {
        match (apply(&mut core, &request), expect) {
            (Ok(_), None) => {}
            (Err((r, words)), Some((e, text))) => {
                assert_eq!(r, e);
                assert!(words.contains(text), "{words}");
            }
            (outcome, expect) => panic!("{request:?}: {outcome:?}, expected {expect:?}"),
        }
    }
}

#[test]
fn observations_are_dropped_one_by_one_and_the_rest_of_the_scan_is_used() {
    let mut core = core(Mode::Localization, AssociationMethod::Known);
    let now = Instant::now();
    let mut scan = Scan::default();
    let good = |id| Sighting {
        landmark_id: id,
        truth_id: id,
        range_m: 5.0,
        bearing_rad: 0.5,
    };
    for o in [
        good(1),
        Sighting {
            range_m: f64::NAN,
            ..good(2)
        },
        Sighting {
            range_m: -1.0,
            ..good(3)
        },
        Sighting {
            bearing_rad: -PI,
            ..good(4)
        },
        good(UNKNOWN_LANDMARK),
        good(99_999),
        good(5),
    ] {
        let _ = scan.observations.push(o);
    }
    assert!(queue_scan(&mut core, &scan, now));
    let c = core.rejections.counts();
    assert_eq!(
        c.nonzero().collect::<Vec<_>>(),
        vec![
            ("non_finite", 1),
            ("range_negative", 1),
            ("bearing_out_of_range", 1),
            ("missing_landmark_id", 1),
            ("unknown_landmark_id", 1),
        ]
    );
    let _ = queue_odometry(&mut core, &Odometry::default(), now);
    let mut released = Vec::new();
    while let Some((_, input)) = core.reorder.pop_ready(now + Duration::from_secs(10)) {
        released.push(input);
    }
    let ids: Vec<u32> = released
        .iter()
        .filter_map(|i| match i {
            Input::Scan { observations, .. } => Some(
                observations
                    .iter()
                    .map(|o| o.landmark_id)
                    .collect::<Vec<_>>(),
            ),
            Input::Control { .. } => None,
        })
        .flatten()
        .collect();
    assert_eq!(ids, vec![1, 5], "the two good observations are used");
    assert_eq!(core.rejections.messages, 0, "no message was refused whole");
}
