//! The launcher against `sh` children: ordering, escalation, restarts, exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use kalmap_test_support::{Proc, bin};

struct Launcher {
    process: Proc,
    _dir: tempfile::TempDir,
    log: PathBuf,
    // One launcher at a time: the tests time signals against children's shells, which a
    // loaded 2-core machine delays unpredictably when several groups run at once.
    _serial: std::sync::MutexGuard<'static, ()>,
}

impl Launcher {
    /// Write `toml` (with `@LOG@` replaced by a log file path) and start the launcher.
    fn start(toml: &str, extra: &[&str]) -> Self {
        let serial = kalmap_test_support::exclusive();
        let dir = tempfile::tempdir().expect("tempdir");
        let log = dir.path().join("events.log");
        let cfg = dir.path().join("launch.toml");
        std::fs::write(&cfg, toml.replace("@LOG@", &log.display().to_string()))
            .expect("write config");
        let process = Proc::start(
            "launcher",
            Command::new(bin("kalmap-launch"))
                .arg(&cfg)
                .args(extra)
                .stdin(Stdio::null())
                .stdout(Stdio::null()),
        );
        Self {
            process,
            _dir: dir,
            log,
            _serial: serial,
        }
    }

    fn signal(&self, sig: i32) {
        self.process.signal(sig);
    }

    fn wait(&mut self, timeout: Duration) -> ExitStatus {
        self.process.wait(timeout)
    }

    fn events(&self) -> Vec<String> {
        read_lines(&self.log)
    }

    /// Wait until the log holds `n` lines matching `pat`.
    fn wait_for(&self, pat: &str, n: usize) {
        let t0 = Instant::now();
        while self.events().iter().filter(|l| l.contains(pat)).count() < n {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no {n}x {pat:?}: {:?}",
                self.events()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn read_lines(p: &Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// A child that logs its start, logs SIGINT and exits on it.
fn polite(name: &str) -> String {
    format!(
        r#"
[[process]]
name = "{name}"
bin = "sh"
args = ["-c", "trap 'echo {name}:int >> \"$LOG\"; exit 0' INT; echo {name}:start:$KALMAP_DOMAIN >> \"$LOG\"; while :; do sleep 0.05; done"]
env = {{ LOG = "@LOG@" }}
"#
    )
}

const HEADER: &str = "[launch]\nname = \"t\"\ndomain = \"tdom\"\ngrace_period_s = 0.5\n";

#[test]
fn sigint_stops_in_reverse_order_and_exits_130() {
    let toml = format!(
        "{HEADER}{}{}{}",
        polite("logger"),
        polite("estimator"),
        polite("robot")
    );
    let mut l = Launcher::start(&toml, &[]);
    l.wait_for(":start", 3);
    // The launcher spawns in file order, but each child reports its own start whenever its
    // shell gets to run, so on a loaded machine only the set is certain.
    let mut starts: Vec<_> = l
        .events()
        .into_iter()
        .filter(|e| e.contains(":start"))
        .collect();
    starts.sort();
    assert_eq!(
        starts,
        [
            "estimator:start:tdom".to_owned(),
            "logger:start:tdom".to_owned(),
            "robot:start:tdom".to_owned()
        ]
    );
    l.signal(libc::SIGINT);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(130));
    let stops: Vec<_> = l
        .events()
        .into_iter()
        .filter(|e| e.contains(":int"))
        .collect();
    assert_eq!(stops, ["robot:int", "estimator:int", "logger:int"]);
}

#[test]
fn stop_after_is_ordered_and_exits_0() {
    let toml = format!("{HEADER}{}{}", polite("logger"), polite("robot"));
    let mut l = Launcher::start(&toml, &["--stop-after", "0.5", "--domain", "other"]);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(0));
    let ev = l.events();
    assert!(ev.contains(&"logger:start:other".to_owned()), "{ev:?}");
    let stops: Vec<_> = ev.into_iter().filter(|e| e.contains(":int")).collect();
    assert_eq!(stops, ["robot:int", "logger:int"]);
}

#[test]
fn escalates_to_sigterm_when_sigint_is_ignored() {
    let stubborn = r#"
[[process]]
name = "stubborn"
bin = "sh"
args = ["-c", "trap '' INT; trap 'echo term >> \"$LOG\"; exit 0' TERM; echo start >> \"$LOG\"; while :; do sleep 0.05; done"]
env = { LOG = "@LOG@" }
"#;
    let mut l = Launcher::start(&format!("{HEADER}{stubborn}"), &[]);
    l.wait_for("start", 1);
    let t0 = Instant::now();
    l.signal(libc::SIGTERM);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(130));
    assert!(
        t0.elapsed() >= Duration::from_millis(450),
        "grace period honoured"
    );
    assert!(l.events().contains(&"term".to_owned()), "{:?}", l.events());
}

#[test]
#[allow(unsafe_code)] // kill(pid, 0)
fn second_signal_kills_everything_at_once() {
    let deaf = r#"
[launch]
grace_period_s = 30.0

[[process]]
name = "deaf"
bin = "sh"
args = ["-c", "trap '' INT TERM; echo $$ >> \"$LOG\"; while :; do sleep 0.05; done"]
env = { LOG = "@LOG@" }
"#;
    let mut l = Launcher::start(deaf, &[]);
    l.wait_for("", 1);
    let pid: i32 = l.events()[0].trim().parse().expect("pid");
    l.signal(libc::SIGINT);
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    l.signal(libc::SIGINT);
    let st = l.wait(Duration::from_secs(5));
    assert!(t0.elapsed() < Duration::from_secs(3));
    assert_eq!(st.code(), Some(130));
    // SAFETY: signal 0 only checks existence; the child was reaped by the launcher.
    let alive = unsafe { libc::kill(pid, 0) } == 0;
    assert!(!alive, "child must be killed and reaped");
}

#[test]
fn restarts_on_failure_then_fails_the_run() {
    let flaky = r#"
[[process]]
name = "flaky"
bin = "sh"
args = ["-c", "echo run >> \"$LOG\"; exit 3"]
env = { LOG = "@LOG@" }
restart = "on-failure"
max_restarts = 2
restart_delay_s = 0.05
"#;
    let mut l = Launcher::start(&format!("{HEADER}{flaky}"), &[]);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(1), "required child failed for good");
    assert_eq!(l.events(), ["run", "run", "run"], "1 start + 2 restarts");
}

#[test]
fn clean_exit_of_required_child_ends_run_with_0() {
    let once = r#"
[[process]]
name = "once"
bin = "sh"
args = ["-c", "echo done >> \"$LOG\"; exit 0"]
env = { LOG = "@LOG@" }
restart = "on-failure"
"#;
    let toml = format!("{HEADER}{}{once}", polite("logger"));
    let mut l = Launcher::start(&toml, &[]);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(0));
    let ev = l.events();
    assert_eq!(
        ev.iter().filter(|e| *e == "done").count(),
        1,
        "no restart after success"
    );
    assert!(
        ev.contains(&"logger:int".to_owned()),
        "others stopped: {ev:?}"
    );
}

#[test]
fn missing_binary_of_required_process_fails() {
    let toml = format!(
        "{HEADER}{}[[process]]\nname = \"ghost\"\nbin = \"kalmap-no-such-binary\"\n",
        polite("logger")
    );
    let mut l = Launcher::start(&toml, &[]);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(1));
    // The logger is stopped: it logs the SIGINT, or it was interrupted before its shell had
    // installed the trap (then it never logged its start either).
    let events = l.events();
    assert!(
        events.contains(&"logger:int".to_owned())
            || !events.iter().any(|e| e.starts_with("logger:start")),
        "started ones are stopped: {events:?}"
    );
}

#[test]
fn restart_delay_doubles_and_children_learn_their_restart_count() {
    let flaky = r#"
[[process]]
name = "flaky"
bin = "sh"
args = ["-c", "echo \"$KALMAP_RESTART x{restart} $(date +%s.%N)\" >> \"$LOG\"; exit 3"]
env = { LOG = "@LOG@" }
restart = "on-failure"
max_restarts = 3
restart_delay_s = 0.2
"#;
    let mut l = Launcher::start(&format!("{HEADER}{flaky}"), &[]);
    let st = l.wait(Duration::from_secs(20));
    assert_eq!(st.code(), Some(1), "failed for good after the restarts");
    let lines = l.events();
    let fields: Vec<Vec<&str>> = lines.iter().map(|l| l.split(' ').collect()).collect();
    let tags: Vec<(&str, &str)> = fields.iter().map(|f| (f[0], f[1])).collect();
    assert_eq!(
        tags,
        [
            ("0", "x"),
            ("1", "x-restart1"),
            ("2", "x-restart2"),
            ("3", "x-restart3")
        ],
        "KALMAP_RESTART and {{restart}} per start: {lines:?}"
    );
    let at: Vec<f64> = fields
        .iter()
        .map(|f| f[2].parse().expect("a time"))
        .collect();
    for (k, w) in at.windows(2).enumerate() {
        let wanted = 0.2 * f64::from(1u32 << k);
        assert!(
            w[1] - w[0] >= wanted - 0.01,
            "restart {} came {:.3} s after the exit, back-off is {wanted} s",
            k + 1,
            w[1] - w[0]
        );
    }
}

#[test]
fn restart_never_leaves_a_failed_child_down() {
    let flaky = r#"
[[process]]
name = "flaky"
bin = "sh"
args = ["-c", "echo run >> \"$LOG\"; exit 3"]
env = { LOG = "@LOG@" }
restart = "never"
"#;
    let mut l = Launcher::start(&format!("{HEADER}{flaky}"), &[]);
    let st = l.wait(Duration::from_secs(10));
    assert_eq!(st.code(), Some(1), "a required child failed");
    assert_eq!(l.events(), ["run"], "not restarted");
}

#[test]
fn kalmap_domain_from_the_environment_reaches_every_process() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/sim.toml");
    let out = Command::new(bin("kalmap-launch"))
        .arg(config)
        .arg("--dry-run")
        .env("KALMAP_DOMAIN", "envdomain")
        .stdin(Stdio::null())
        .output()
        .expect("runs");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 4, "{text}");
    for line in &lines {
        assert!(line.contains("--domain envdomain"), "{line}");
    }
    // The flag still wins over the environment.
    let out = Command::new(bin("kalmap-launch"))
        .args([config, "--dry-run", "--domain", "flagdomain"])
        .env("KALMAP_DOMAIN", "envdomain")
        .stdin(Stdio::null())
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.lines().all(|l| l.contains("--domain flagdomain")),
        "{text}"
    );
}
