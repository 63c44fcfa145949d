//! Faults under the launcher: `kill -9` of the robot, the sensor, the estimator and the logger
//! in turn during one run. The launcher restarts each; the others never exit (same pids, no
//! restarts); the recordings stay readable and every odometry `seq` is recorded across the
//! robot's restart; the estimator resumes from its checkpoint (not from ground truth), keeps
//! its estimate seqs unique, and its position error is back under the run's bound within 5 s
//! of simulated time.
//!
//! A resumed estimator gets the inputs it missed from the inputs' history: it re-processes
//! what its predecessor did after the last checkpoint and reproduces those estimates bit for
//! bit, then goes on with the inputs sent while no estimator ran; no estimate tick is skipped.

use super::support::{Proc, TestDomain, read, status_json, topic, wait_until};
use kalmap_protocol::{Estimate, GroundTruth, Ipc, Odometry, Supervision, estimate_flags};
use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

/// The group's tracking bound on sim:loop seed 1 (see tracking.rs).
const POSITION_BOUND_M: f64 = 2.5;
const RECOVERY_NS: u64 = 5_000_000_000;
const CHECKPOINT_EVERY: u64 = 10;
/// The simulator's control (and ground-truth) period: one scan, one estimate per tick.
const TICK_NS: u64 = 100_000_000;

/// One estimate as the test saw it.
#[derive(Debug, Clone, Copy)]
struct Seen {
    stamp_ns: u64,
    seq: u64,
    instance: u64,
    flags: u32,
    x_m: f64,
    y_m: f64,
    steps: u64,
    /// The newest ground-truth stamp the test had when the estimate arrived.
    newest_truth_ns: u64,
}

/// Reads the launcher's table and the estimates and truth live, from the test process.
struct Watch {
    _node: iceoryx2::prelude::Node<Ipc>,
    table: iceoryx2::port::subscriber::Subscriber<Ipc, Supervision, ()>,
    estimates: iceoryx2::port::subscriber::Subscriber<Ipc, Estimate, ()>,
    truth: iceoryx2::port::subscriber::Subscriber<Ipc, GroundTruth, ()>,
    latest: Option<Supervision>,
    seen: Vec<Seen>,
    true_pose: BTreeMap<u64, (f64, f64)>,
}

impl Watch {
    fn new(domain: &TestDomain) -> Self {
        let node = kalmap_protocol::create_node(&domain.name, "faults-watch").expect("node");
        let s = kalmap_protocol::services::supervision_service(&node).expect("service");
        let e = kalmap_protocol::services::estimate_service(&node).expect("service");
        let t = kalmap_protocol::services::ground_truth_service(&node).expect("service");
        Self {
            table: s.subscriber_builder().create().expect("subscriber"),
            estimates: e.subscriber_builder().create().expect("subscriber"),
            truth: t.subscriber_builder().create().expect("subscriber"),
            _node: node,
            latest: None,
            seen: Vec::new(),
            true_pose: BTreeMap::new(),
        }
    }

    fn poll(&mut self) -> &mut Self {
        while let Ok(Some(t)) = self.table.receive() {
            self.latest = Some(*t);
        }
        // Truth first: an estimate's newest-truth figure is then a lower bound of how far the
        // robot had got when the estimate arrived.
        while let Ok(Some(g)) = self.truth.receive() {
            self.true_pose.insert(g.stamp_ns, (g.x_m, g.y_m));
        }
        let newest_truth = self.true_pose.keys().next_back().copied().unwrap_or(0);
        while let Ok(Some(e)) = self.estimates.receive() {
            self.seen.push(Seen {
                stamp_ns: e.stamp_ns,
                seq: e.seq,
                instance: e.estimator_instance,
                flags: e.flags,
                x_m: e.x_m,
                y_m: e.y_m,
                steps: e.steps,
                newest_truth_ns: newest_truth,
            });
        }
        self
    }

    /// (pid, restarts, state) of `name`.
    fn process(&mut self, name: &str) -> Option<(u32, u32, u32)> {
        self.poll();
        let t = self.latest.as_ref()?;
        t.processes()
            .iter()
            .find(|p| p.name() == name)
            .map(|p| (p.pid, p.restarts, p.state))
    }

    fn estimates(&mut self) -> usize {
        self.poll().seen.len()
    }
}

const NAMES: [&str; 4] = ["logger", "estimator", "sensor", "robot"];

#[test]
fn the_launcher_restarts_each_process_after_kill_9_and_nothing_is_lost() {
    let _serial = super::support::exclusive();
    let domain = TestDomain::new("flt");
    let record = domain.path("faults{restart}.mcap");
    let checkpoint = domain.path("estimator.ckpt");
    let config = domain.path("group.toml");
    let toml = format!(
        r#"
[launch]
name = "faults"
grace_period_s = 5.0
record = "{record}"

[[process]]
name = "logger"
bin = "kalmap-logger"
args = ["--out", "{{record}}"]
restart = "on-failure"
restart_delay_s = 0.2

[[process]]
name = "estimator"
bin = "kalmap-estimator"
args = ["--dataset", "sim:loop", "--seed", "1", "--checkpoint", "{checkpoint}", "--checkpoint-every", "{CHECKPOINT_EVERY}"]
restart = "on-failure"
restart_delay_s = 0.2

[[process]]
name = "sensor"
bin = "kalmap-sensor"
restart = "on-failure"
restart_delay_s = 0.2

[[process]]
name = "robot"
bin = "kalmap-robot"
args = ["--rate", "5"]
restart = "on-failure"
restart_delay_s = 0.2
"#,
        record = record.display(),
        checkpoint = checkpoint.display(),
    );
    std::fs::write(&config, toml).expect("config");
    let mut launcher = Proc::spawn(
        &domain,
        "launch",
        "kalmap-launch",
        &[config.to_str().expect("utf-8"), "--domain", &domain.name],
    );
    let mut watch = Watch::new(&domain);
    wait_until("the group to run", Duration::from_secs(30), || {
        watch.estimates() >= 30
    });
    let mut pids: BTreeMap<&str, u32> = NAMES
        .iter()
        .map(|&n| (n, watch.process(n).expect("in the table").0))
        .collect();
    let mut restarted: BTreeSet<&str> = BTreeSet::new();
    let mut estimator_kill_at = 0;

    for victim in ["robot", "sensor", "estimator", "logger"] {
        let before = watch.estimates();
        if victim == "estimator" {
            estimator_kill_at = watch.seen.len();
            // Let it write a checkpoint or two first.
            wait_until("a checkpoint on disk", Duration::from_secs(10), || {
                checkpoint.exists()
            });
        }
        // SAFETY: kill(2) on a pid our launcher owns and still reports as running.
        unsafe {
            libc::kill(pids[victim] as i32, libc::SIGKILL);
        }
        wait_until(
            &format!("{victim} restarted"),
            Duration::from_secs(15),
            || {
                watch.process(victim).is_some_and(|(pid, restarts, state)| {
                    restarts == 1 && state == 0 && pid != pids[victim]
                })
            },
        );
        restarted.insert(victim);
        pids.insert(victim, watch.process(victim).expect("listed").0);
        wait_until(
            &format!("estimates after {victim} came back"),
            Duration::from_secs(20),
            || watch.estimates() >= before + 40,
        );
        for other in NAMES.iter().filter(|n| **n != victim) {
            let (pid, restarts, state) = watch.process(other).expect("listed");
            assert_eq!(state, 0, "{other} still running after {victim} was killed");
            assert_eq!(pid, pids[other], "{other} kept its pid");
            assert_eq!(
                restarts,
                u32::from(restarted.contains(other)),
                "{other} was not restarted because of {victim}"
            );
        }
    }

    let status = status_json(&domain, "0.5", Duration::from_secs(10));
    assert_eq!(
        status["estimator"]["resumed_from_checkpoint"], true,
        "{status}"
    );
    assert_eq!(status["estimator"]["joined_late"], false, "{status}");
    for name in NAMES {
        let row = status["supervision"]
            .as_array()
            .and_then(|t| t.iter().find(|p| p["name"] == name))
            .unwrap_or_else(|| panic!("{name} in the status table: {status}"));
        assert_eq!(row["restarts"], 1, "{name}: {row}");
        assert_eq!(row["state"], "running", "{name}: {row}");
    }

    launcher.signal(libc::SIGINT);
    let exit = launcher.wait(Duration::from_secs(40));
    assert_eq!(exit.code(), Some(130), "launcher: {}", launcher.log());
    watch.poll();

    // The estimator: the instance after the kill resumed from its checkpoint.
    let seen = &watch.seen;
    let old = seen[estimator_kill_at.saturating_sub(1)];
    let resumed: Vec<_> = seen
        .iter()
        .filter(|e| e.flags & estimate_flags::RESUMED_FROM_CHECKPOINT != 0)
        .copied()
        .collect();
    let first = *resumed
        .first()
        .expect("estimates from the resumed estimator");
    assert!(
        resumed
            .iter()
            .all(|e| e.flags & estimate_flags::JOINED_LATE == 0),
        "resumed, not re-initialised from ground truth"
    );
    assert_ne!(first.instance, old.instance, "a new estimator instance");
    let last_old_seq = seen
        .iter()
        .filter(|e| e.instance == old.instance)
        .map(|e| e.seq)
        .max()
        .expect("old estimates");
    assert!(
        first.seq > last_old_seq,
        "seqs stay unique: resumed at {} after {last_old_seq}",
        first.seq
    );
    // It processed the inputs it missed instead of predicting across them: where both
    // instances published an estimate for the same stamp (the old one after its last
    // checkpoint), they agree bit for bit, and the resumed one starts at most one tick after
    // the old one's last estimate.
    let last_old = seen
        .iter()
        .rev()
        .find(|e| e.instance == old.instance)
        .expect("old");
    let t0 = seen[0].stamp_ns;
    eprintln!(
        "estimator gap: last estimate of the old instance at {:.1} s, first resumed at {:.1} s (the robot was at {:.1} s by then), steps {} -> {}",
        (last_old.stamp_ns - t0) as f64 * 1e-9,
        (first.stamp_ns - t0) as f64 * 1e-9,
        (first.newest_truth_ns - t0) as f64 * 1e-9,
        last_old.steps,
        first.steps
    );
    assert!(
        first.newest_truth_ns >= first.stamp_ns + 3 * TICK_NS,
        "the robot ran on while no estimator listened (the gap the history fills is real)"
    );
    assert!(
        first.stamp_ns <= last_old.stamp_ns + TICK_NS,
        "the resumed estimator skipped ticks: first at {} ns, old last at {} ns",
        first.stamp_ns,
        last_old.stamp_ns
    );
    let old_by_stamp: BTreeMap<u64, _> = seen
        .iter()
        .filter(|e| e.instance == old.instance)
        .map(|e| (e.stamp_ns, (e.x_m.to_bits(), e.y_m.to_bits(), e.steps)))
        .collect();
    let mut overlap = 0;
    for e in resumed.iter().filter(|e| e.instance == first.instance) {
        if let Some(o) = old_by_stamp.get(&e.stamp_ns) {
            assert_eq!(
                *o,
                (e.x_m.to_bits(), e.y_m.to_bits(), e.steps),
                "stamp {}: the resumed estimate differs from its predecessor's",
                e.stamp_ns
            );
            overlap += 1;
        }
    }
    eprintln!("{overlap} estimates re-computed after the resume equal the old instance's");
    assert!(
        resumed
            .iter()
            .all(|e| e.flags & estimate_flags::CONTROLS_MISSED == 0),
        "the inputs' history covered the gap"
    );
    let mut worst_after = 0.0_f64;
    let mut worst_before = 0.0_f64;
    for e in &resumed {
        let Some(&(x, y)) = watch.true_pose.get(&e.stamp_ns) else {
            continue;
        };
        let error = (e.x_m - x).hypot(e.y_m - y);
        if e.stamp_ns < first.stamp_ns + RECOVERY_NS {
            worst_before = worst_before.max(error);
        } else {
            worst_after = worst_after.max(error);
        }
    }
    eprintln!(
        "resumed estimator: worst position error {worst_before:.3} m in its first 5 s, {worst_after:.3} m after (bound {POSITION_BOUND_M} m)"
    );
    assert!(
        resumed
            .iter()
            .any(|e| e.stamp_ns >= first.stamp_ns + RECOVERY_NS),
        "ran 5 s past the resume"
    );
    assert!(
        worst_after < POSITION_BOUND_M,
        "position error {worst_after:.3} m more than 5 s after the resume"
    );

    // The recordings: the first (killed) readable up to its last chunk, the second finished.
    let first_rec = read(&domain.path("faults.mcap"));
    let second_rec = read(&domain.path("faults-restart1.mcap"));
    assert!(
        second_rec.complete,
        "the restarted logger finished its file"
    );
    let odometry: Vec<Odometry> = topic(&first_rec, "/kalmap/odometry");
    let seqs: BTreeSet<u64> = odometry.iter().map(|o| o.seq).collect();
    let max = *seqs.last().expect("odometry recorded");
    assert_eq!(
        seqs.len() as u64,
        max + 1,
        "every odometry seq 0..={max} recorded across the robot's restart"
    );
    let second_estimates: Vec<Estimate> = topic(&second_rec, "/kalmap/estimate");
    assert!(
        second_estimates.len() > 20,
        "the restarted logger recorded estimates"
    );

    // The checkpoint written on shutdown is refused by an estimator of another seed, and a
    // damaged copy by any: with the reason, before anything runs.
    let good = std::fs::read(&checkpoint).expect("the final checkpoint");
    let damaged = domain.path("damaged.ckpt");
    let mut bytes = good.clone();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(&damaged, &bytes).expect("write");
    for (file, seed, why) in [
        (&checkpoint, "2", "seed 1"),
        (&damaged, "1", "checksum mismatch"),
    ] {
        let mut e = Proc::spawn(
            &domain,
            "refusing-estimator",
            "kalmap-estimator",
            &[
                "--seed",
                seed,
                "--checkpoint",
                file.to_str().expect("utf-8"),
            ],
        );
        let st = e.wait(Duration::from_secs(20));
        let log = e.log();
        assert!(!st.success(), "refused: {log}");
        assert!(
            log.contains("refusing the checkpoint") && log.contains(why),
            "says why ({why}): {log}"
        );
    }
    assert_eq!(
        std::fs::read(&checkpoint).expect("still there"),
        good,
        "left as it was"
    );
}
