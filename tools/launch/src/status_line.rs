//! The periodic status line: what a person watching the run wants to know, from one snapshot.
//!
//! Pure formatting, so the plain form (pipes, log files) is tested to carry no escape byte.

use kalmap_protocol::Health;

use crate::run_stats::{EstimateSample, PoseError, RunStats};

/// Where the line goes: a terminal gets the health in colour, anything else plain text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Plain,
    Terminal,
}

/// Everything the line shows, at one moment.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Since the launch, s.
    pub wall_s: f64,
    pub estimator: Option<EstimatorView>,
    /// Restarts of every process so far.
    pub restarts: u32,
    /// `name state` of each process that is not running (restarting, exited, failed).
    pub not_running: Vec<String>,
}

/// The estimator's side of a [`Snapshot`].
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorView {
    pub latest: EstimateSample,
    /// Sim time since the first estimate, s.
    pub sim_s: f64,
    /// Sim seconds per wall second, once measurable.
    pub rate: Option<f64>,
    /// Against the ground truth of the latest matched stamp; `None` without ground truth.
    pub error: Option<PoseError>,
    /// A replay's progress 0..=1 and its length in sim s.
    pub replay: Option<(f64, f64)>,
}

impl EstimatorView {
    pub fn of(stats: &RunStats) -> Option<Self> {
        Some(Self {
            latest: *stats.latest()?,
            sim_s: stats.sim_s()?,
            rate: stats.rate(),
            error: stats.latest_error(),
            replay: stats.replay(),
        })
    }

    /// Wall seconds left in a replay at the current rate.
    pub fn eta_s(&self) -> Option<f64> {
        let (done, total_s) = self.replay?;
        let rate = self.rate.filter(|r| *r > 0.0)?;
        Some((1.0 - done) * total_s / rate)
    }
}

/// `1 h 02 m`, `3 m 07 s`, `42 s`.
pub fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} m {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} m", s / 3600, (s % 3600) / 60),
    }
}

fn health_word(h: Option<Health>, style: Style) -> String {
    let Some(h) = h else {
        return "unknown".to_owned();
    };
    match style {
        Style::Plain => h.as_str().to_owned(),
        Style::Terminal => {
            let colour = match h {
                Health::Ok => "32",
                Health::Degraded => "33",
                Health::Lost => "31;1",
            };
            format!("\x1b[{colour}m{h}\x1b[0m")
        }
    }
}

/// The line. `with_replay`: show the replay's progress and ETA in the text (where no
/// progress bar draws them).
pub fn format(s: &Snapshot, style: Style, with_replay: bool) -> String {
    parts(s, style, with_replay).join(SEPARATOR)
}

const SEPARATOR: &str = "  ";

/// Where a continued line starts: under the first field after `[launch] `.
const CONTINUATION: &str = "         ";

/// [`format`] in lines of at most `columns` (a terminal's width), broken between fields, so
/// a narrow terminal keeps every field instead of cutting the end off. A field wider than
/// the terminal gets a line of its own.
pub fn format_wrapped(s: &Snapshot, style: Style, with_replay: bool, columns: usize) -> String {
    let mut lines: Vec<String> = Vec::new();
    for part in parts(s, style, with_replay) {
        let width = console::measure_text_width(&part);
        match lines.last_mut() {
            Some(line)
                if console::measure_text_width(line) + SEPARATOR.len() + width <= columns =>
            {
                line.push_str(SEPARATOR);
                line.push_str(&part);
            }
            Some(_) => lines.push(format!("{CONTINUATION}{part}")),
            None => lines.push(part),
        }
    }
    lines.join("\n")
}

/// The line's fields, in the order shown.
fn parts(s: &Snapshot, style: Style, with_replay: bool) -> Vec<String> {
    let mut parts = vec![format!("[launch] {:>6.1} s", s.wall_s)];
    match &s.estimator {
        None => parts.push("waiting for the first estimate".to_owned()),
        Some(v) => {
            let e = &v.latest;
            let rate = v.rate.map_or_else(String::new, |r| format!(" ×{r:.2}"));
            parts.push(format!("sim {:.1} s{rate}", v.sim_s));
            if with_replay && let Some((done, _)) = v.replay {
                let eta = v
                    .eta_s()
                    .map_or_else(String::new, |t| format!(" ETA {}", duration(t)));
                parts.push(format!("replay {:.0} %{eta}", done * 100.0));
            }
            parts.push(format!("mode {}", e.mode_name()));
            parts.push(format!("health {}", health_word(e.health(), style)));
            parts.push(format!(
                "pose ({:.2}, {:.2}) m {:.3} rad σ {:.3} m {:.3} rad",
                e.pose[0],
                e.pose[1],
                e.pose[2],
                e.sigma_position_m(),
                e.sigma_heading_rad()
            ));
            parts.push(format!("landmarks {}", e.landmarks));
            if let Some(err) = v.error {
                parts.push(format!(
                    "error {:.3} m {:.3} rad",
                    err.position_m, err.heading_rad
                ));
            }
            parts.push(format!("dropped {}", e.inputs_dropped));
        }
    }
    parts.push(format!("restarts {}", s.restarts));
    parts.extend(s.not_running.iter().cloned());
    parts
}

#[cfg(test)]
pub mod tests {
    use super::*;
    use kalmap_protocol::EstimatorMode;
    use nalgebra::Vector3;

    pub fn view(error: Option<PoseError>, health: Health) -> EstimatorView {
        EstimatorView {
            latest: EstimateSample {
                stamp_ns: 42_000_000_000,
                seq: 420,
                estimator_instance: 1,
                mode: EstimatorMode::Slam.as_u32(),
                health: health.as_u32(),
                pose: Vector3::new(12.345, -4.0, 1.25),
                pose_cov: [0.0016, 0.0, 0.0, 0.0, 0.0009, 0.0, 0.0, 0.0, 0.0001],
                landmarks: 17,
                inputs_dropped: 2,
            },
            sim_s: 41.84,
            rate: Some(1.004),
            error,
            replay: None,
        }
    }

    fn snapshot(estimator: Option<EstimatorView>) -> Snapshot {
        Snapshot {
            wall_s: 42.03,
            estimator,
            restarts: 1,
            not_running: vec!["sensor restarting".to_owned()],
        }
    }

    #[test]
    fn the_plain_line_says_everything_without_escapes() {
        let err = PoseError {
            position_m: 0.0814,
            heading_rad: -0.0042,
        };
        let line = format(
            &snapshot(Some(view(Some(err), Health::Lost))),
            Style::Plain,
            true,
        );
        assert_eq!(
            line,
            "[launch]   42.0 s  sim 41.8 s ×1.00  mode slam  health lost  \
             pose (12.35, -4.00) m 1.250 rad σ 0.050 m 0.010 rad  landmarks 17  \
             error 0.081 m -0.004 rad  dropped 2  restarts 1  sensor restarting"
        );
        assert!(!line.contains('\u{1b}'));
    }

    #[test]
    fn a_narrow_terminal_gets_every_field_in_lines_that_fit() {
        let err = PoseError {
            position_m: 0.0814,
            heading_rad: -0.0042,
        };
        let s = snapshot(Some(view(Some(err), Health::Ok)));
        let one_line = format(&s, Style::Terminal, false);
        assert_eq!(format_wrapped(&s, Style::Terminal, false, 400), one_line);
        let wrapped = format_wrapped(&s, Style::Terminal, false, 80);
        for line in wrapped.lines() {
            assert!(console::measure_text_width(line) <= 80, "{line:?}");
        }
        assert!(wrapped.lines().count() > 1, "{wrapped}");
        let fields = |t: &str| {
            t.split("  ")
                .map(str::trim)
                .filter(|f| !f.is_empty())
                .map(str::to_owned)
                .collect::<Vec<_>>()
        };
        assert_eq!(
            fields(&wrapped.replace('\n', "  ")),
            fields(&one_line),
            "the same fields, in order"
        );
        assert_eq!(
            wrapped.lines().nth(1).map(|l| l.starts_with(CONTINUATION)),
            Some(true)
        );
    }

    #[test]
    fn without_ground_truth_there_is_no_error_field() {
        let line = format(&snapshot(Some(view(None, Health::Ok))), Style::Plain, true);
        assert!(!line.contains("error"), "{line}");
        assert!(line.contains("landmarks 17"), "{line}");
    }

    #[test]
    fn a_replay_shows_its_progress_and_eta_where_no_bar_draws_them() {
        let mut v = view(None, Health::Ok);
        v.replay = Some((0.25, 1200.0));
        v.rate = Some(10.0);
        assert_eq!(v.eta_s(), Some(90.0));
        let s = snapshot(Some(v));
        let plain = format(&s, Style::Plain, true);
        assert!(plain.contains("replay 25 % ETA 1 m 30 s"), "{plain}");
        assert!(!format(&s, Style::Plain, false).contains("replay"));
    }

    #[test]
    fn on_a_terminal_the_health_is_coloured_and_before_an_estimate_it_waits() {
        let line = format(
            &snapshot(Some(view(None, Health::Degraded))),
            Style::Terminal,
            false,
        );
        assert!(line.contains("\x1b[33mdegraded\x1b[0m"), "{line}");
        let waiting = format(&snapshot(None), Style::Plain, false);
        assert_eq!(
            waiting,
            "[launch]   42.0 s  waiting for the first estimate  restarts 1  sensor restarting"
        );
        assert_eq!(duration(3725.0), "1 h 02 m");
        assert_eq!(duration(187.4), "3 m 07 s");
    }
}
