//! The end-of-run summary: how well the run went and how to look at its recording.

use std::path::{Path, PathBuf};

use kalmap_ekf::HealthTime;

use crate::run_stats::{PoseError, RunStats};

/// What the summary reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Sim time covered by the estimates, s (`None`: no estimate seen).
    pub sim_s: Option<f64>,
    pub wall_s: f64,
    pub estimates_seen: u64,
    /// Estimates the launcher did not read (it loses samples rather than slow the group).
    pub estimates_missed: u64,
    /// Matched with ground truth of their stamp.
    pub estimates_scored: u64,
    pub position_rmse_m: Option<f64>,
    pub final_error: Option<PoseError>,
    pub nees_mean: Option<f64>,
    pub landmarks: Option<u64>,
    pub inputs_dropped: Option<u64>,
    pub health: HealthTime,
    pub restarts: u32,
    /// The recordings the logger wrote (a restarted logger writes a new file).
    pub recordings: Vec<PathBuf>,
    /// How to run `kalmap` (its path next to the launcher, or the bare name).
    pub kalmap: String,
}

impl Summary {
    pub fn of(stats: &RunStats, wall_s: f64, restarts: u32, recordings: Vec<PathBuf>) -> Self {
        let latest = stats.latest();
        Self {
            sim_s: stats.sim_s(),
            wall_s,
            estimates_seen: stats.estimates_seen(),
            estimates_missed: stats.estimates_missed(),
            estimates_scored: stats.matched(),
            position_rmse_m: stats.position_rmse_m(),
            final_error: stats.latest_error(),
            nees_mean: stats.nees_mean(),
            landmarks: latest.map(|e| e.landmarks),
            inputs_dropped: latest.map(|e| e.inputs_dropped),
            health: stats.health_time(),
            restarts,
            recordings,
            kalmap: kalmap_command(),
        }
    }
}

/// `kalmap` as the user can type it: the sibling of this executable (relative to the
/// working directory when inside it), else the bare name for a `PATH` lookup.
fn kalmap_command() -> String {
    let path = crate::child::resolve("kalmap");
    let shown = std::env::current_dir()
        .ok()
        .and_then(|cwd| path.strip_prefix(cwd).ok().map(Path::to_path_buf))
        .unwrap_or(path);
    shown.display().to_string()
}

/// The figure `kalmap plot` writes beside the recording.
fn svg_beside(recording: &Path) -> PathBuf {
    recording.with_extension("svg")
}

/// The summary as lines for a terminal or a log (plain text).
pub fn format(s: &Summary) -> String {
    let mut out = vec!["[launch] summary".to_owned()];
    match s.sim_s {
        None => out.push("  no estimate seen".to_owned()),
        Some(sim_s) => {
            let rate = if s.wall_s > 0.0 {
                format!(" (×{:.2})", sim_s / s.wall_s)
            } else {
                String::new()
            };
            let missed = if s.estimates_missed > 0 {
                format!(", {} not read by the launcher", s.estimates_missed)
            } else {
                String::new()
            };
            out.push(format!(
                "  sim time {sim_s:.1} s in {:.1} s{rate}; {} estimates{missed}",
                s.wall_s, s.estimates_seen
            ));
        }
    }
    match (s.position_rmse_m, s.final_error) {
        (Some(rmse), Some(fin)) => {
            out.push(format!(
                "  position RMSE {rmse:.3} m over {} estimates with ground truth; final error {:.3} m {:.3} rad",
                s.estimates_scored, fin.position_m, fin.heading_rad
            ));
            if let Some(nees) = s.nees_mean {
                out.push(format!("  NEES mean {nees:.2} (3 dof: 3 when consistent)"));
            }
        }
        _ if s.sim_s.is_some() => out.push("  no ground truth: no error to report".to_owned()),
        _ => {}
    }
    if let (Some(landmarks), Some(dropped)) = (s.landmarks, s.inputs_dropped) {
        out.push(format!(
            "  landmarks {landmarks}  inputs dropped {dropped}  restarts {}",
            s.restarts
        ));
        let h = &s.health;
        out.push(format!(
            "  health ok {:.1} s, degraded {:.1} s, lost {:.1} s",
            h.ok_s, h.degraded_s, h.lost_s
        ));
    } else {
        out.push(format!("  restarts {}", s.restarts));
    }
    match s.recordings.as_slice() {
        [] => out.push("  no recording".to_owned()),
        recs => {
            for r in recs {
                out.push(format!("  recording {}", r.display()));
            }
            let first = &recs[0];
            out.push(format!(
                "    figure:   {} plot {} --out {}",
                s.kalmap,
                first.display(),
                svg_beside(first).display()
            ));
            out.push(format!(
                "    Foxglove: File → Open local file… → {}",
                first.display()
            ));
        }
    }
    out.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary() -> Summary {
        Summary {
            sim_s: Some(150.04),
            wall_s: 151.2,
            estimates_seen: 3001,
            estimates_missed: 0,
            estimates_scored: 3001,
            position_rmse_m: Some(0.1423),
            final_error: Some(PoseError {
                position_m: 0.0931,
                heading_rad: 0.0042,
            }),
            nees_mean: Some(2.914),
            landmarks: Some(24),
            inputs_dropped: Some(0),
            health: HealthTime {
                ok_s: 148.0,
                degraded_s: 2.04,
                lost_s: 0.0,
            },
            restarts: 0,
            recordings: vec![PathBuf::from("runs/sim-20250101-000000.mcap")],
            kalmap: "target/release/kalmap".to_owned(),
        }
    }

    #[test]
    fn the_summary_scores_the_run_and_says_how_to_look_at_it() {
        let text = format(&summary());
        assert_eq!(
            text,
            "[launch] summary\n\
             \x20 sim time 150.0 s in 151.2 s (×0.99); 3001 estimates\n\
             \x20 position RMSE 0.142 m over 3001 estimates with ground truth; final error 0.093 m 0.004 rad\n\
             \x20 NEES mean 2.91 (3 dof: 3 when consistent)\n\
             \x20 landmarks 24  inputs dropped 0  restarts 0\n\
             \x20 health ok 148.0 s, degraded 2.0 s, lost 0.0 s\n\
             \x20 recording runs/sim-20250101-000000.mcap\n\
             \x20   figure:   target/release/kalmap plot runs/sim-20250101-000000.mcap --out runs/sim-20250101-000000.svg\n\
             \x20   Foxglove: File → Open local file… → runs/sim-20250101-000000.mcap"
        );
        assert!(!text.contains('\u{1b}'));
    }

    #[test]
    fn without_ground_truth_no_error_is_reported() {
        let mut s = summary();
        s.position_rmse_m = None;
        s.final_error = None;
        s.nees_mean = None;
        s.estimates_scored = 0;
        let text = format(&s);
        assert!(!text.contains("RMSE") && !text.contains("NEES"), "{text}");
        assert!(text.contains("no ground truth"), "{text}");
        assert!(text.contains("landmarks 24"), "{text}");
    }

    #[test]
    fn without_estimates_or_recording_it_says_so() {
        let mut s = summary();
        s.sim_s = None;
        s.position_rmse_m = None;
        s.final_error = None;
        s.landmarks = None;
        s.inputs_dropped = None;
        s.recordings.clear();
        let text = format(&s);
        assert_eq!(
            text,
            "[launch] summary\n  no estimate seen\n  restarts 0\n  no recording"
        );
    }
}
