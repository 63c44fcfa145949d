//! The launch file: `[launch]` settings and `[[process]]` entries.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use serde::Deserialize;

/// The built-in default (`tools/launch/configs/sim.toml`).
pub const DEFAULT_CONFIG: &str = include_str!("../configs/sim.toml");

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    #[serde(default)]
    pub launch: Launch,
    #[serde(default, rename = "process")]
    pub processes: Vec<Process>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Launch {
    pub name: String,
    pub domain: Option<String>,
    /// Per escalation step (SIGINT → SIGTERM → SIGKILL).
    pub grace_period_s: f64,
    /// 0 = run until interrupted.
    pub stop_after_s: f64,
    /// MCAP path template; empty = processes using `{record}` are not started.
    pub record: Option<String>,
}

impl Default for Launch {
    fn default() -> Self {
        Self {
            name: "kalmap".into(),
            domain: None,
            grace_period_s: 5.0,
            stop_after_s: 0.0,
            record: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    #[default]
    Never,
    OnFailure,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Process {
    pub name: String,
    pub bin: String,
    #[serde(default)]
    pub args: Vec<String>,
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    /// When it ends for good (not restarted), the whole group shuts down.
    #[serde(default = "yes")]
    pub required: bool,
    #[serde(default)]
    pub restart: Restart,
    #[serde(default = "three")]
    pub max_restarts: u32,
    /// First restart delay; doubles per restart, capped at 30 s.
    #[serde(default = "one")]
    pub restart_delay_s: f64,
}

fn yes() -> bool {
    true
}
fn three() -> u32 {
    3
}
fn one() -> f64 {
    1.0
}

impl LaunchFile {
    /// Parse and validate a launch file's text.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let file: LaunchFile = toml::from_str(text).context("parsing the launch file")?;
        file.validate()?;
        Ok(file)
    }

    /// Load `path`, or the built-in default.
    pub fn load(path: Option<&Path>) -> anyhow::Result<Self> {
        match path {
            None => Self::parse(DEFAULT_CONFIG).context("built-in sim.toml"),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                Self::parse(&text).with_context(|| format!("in {}", p.display()))
            }
        }
    }

    fn validate(&self) -> anyhow::Result<()> {
        let l = &self.launch;
        if !(l.grace_period_s.is_finite() && l.grace_period_s >= 0.0) {
            bail!("grace_period_s must be >= 0");
        }
        if !(l.stop_after_s.is_finite() && l.stop_after_s >= 0.0) {
            bail!("stop_after_s must be >= 0");
        }
        if self.processes.is_empty() {
            bail!("no [[process]] entries");
        }
        let mut seen = std::collections::BTreeSet::new();
        for p in &self.processes {
            if p.name.is_empty() || p.bin.is_empty() {
                bail!("every process needs a name and a bin");
            }
            if !seen.insert(p.name.as_str()) {
                bail!("duplicate process name {:?}", p.name);
            }
            if !(p.restart_delay_s.is_finite() && p.restart_delay_s >= 0.0) {
                bail!("{}: restart_delay_s must be >= 0", p.name);
            }
        }
        Ok(())
    }
}

/// Values substituted for `{name}`, `{domain}`, `{timestamp}`, `{record}`.
#[derive(Debug, Clone)]
pub struct Vars {
    pub name: String,
    pub domain: String,
    pub timestamp: String,
    pub record: Option<String>,
}

impl Vars {
    /// Expand placeholders; `None` if the text needs `{record}` and recording is off.
    pub fn expand(&self, text: &str) -> Option<String> {
        let mut out = text
            .replace("{name}", &self.name)
            .replace("{domain}", &self.domain)
            .replace("{timestamp}", &self.timestamp);
        if out.contains("{record}") {
            out = out.replace("{record}", self.record.as_deref()?);
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_parses() {
        let f = LaunchFile::parse(DEFAULT_CONFIG).expect("default parses");
        let names: Vec<_> = f.processes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["logger", "estimator", "sensor", "robot"]);
        assert!(
            f.processes.iter().all(|p| p.restart == Restart::OnFailure),
            "every process of the default group is restarted on failure"
        );
        assert_eq!(f.launch.grace_period_s, 5.0);
    }

    #[test]
    fn rejects_bad_files() {
        assert!(
            LaunchFile::parse("[launch]\nname='x'\n").is_err(),
            "no processes"
        );
        let dup = "[[process]]\nname='a'\nbin='x'\n[[process]]\nname='a'\nbin='y'\n";
        assert!(LaunchFile::parse(dup).is_err());
        let typo = "[[process]]\nname='a'\nbin='x'\nrestrat='never'\n";
        assert!(LaunchFile::parse(typo).is_err());
        let restart = "[[process]]\nname='a'\nbin='x'\nrestart='always'\n";
        assert!(LaunchFile::parse(restart).is_err());
    }

    #[test]
    fn expands_placeholders() {
        let v = Vars {
            name: "sim".into(),
            domain: "d1".into(),
            timestamp: "20250101-000000".into(),
            record: Some("runs/sim.mcap".into()),
        };
        assert_eq!(
            v.expand("--domain={domain}").as_deref(),
            Some("--domain=d1")
        );
        assert_eq!(v.expand("{record}").as_deref(), Some("runs/sim.mcap"));
        let off = Vars { record: None, ..v };
        assert_eq!(off.expand("{record}"), None);
        assert_eq!(
            off.expand("{name}-{timestamp}").as_deref(),
            Some("sim-20250101-000000")
        );
    }
}
