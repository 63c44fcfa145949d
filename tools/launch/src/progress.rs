//! Where the status line is drawn: on a terminal, redrawn in place at the bottom (an
//! indicatif bar, with a progress bar and ETA once the run is a replay of known length);
//! anywhere else, one plain line per period.

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::output;
use crate::status_line::{self, Snapshot, Style};

pub struct StatusDisplay {
    bar: Option<ProgressBar>,
    /// The bar's length is set (the replay's end is known).
    replay: bool,
}

/// A template of ours; a typo in it would only lose the bar, never the run.
fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar())
}

/// Milliseconds of sim time, the bar's unit (its ETA follows their rate).
fn ms(s: f64) -> u64 {
    (s.max(0.0) * 1e3) as u64
}

impl StatusDisplay {
    /// `live`: stderr is a terminal.
    pub fn new(live: bool) -> Self {
        let bar = live.then(|| {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            bar.set_style(style("{msg}"));
            output::set_bar(Some(bar.clone()));
            bar
        });
        Self { bar, replay: false }
    }

    /// How often a new line is due: a redrawn line can change every second, a printed one
    /// should not flood a log.
    pub fn period(&self) -> Duration {
        if self.bar.is_some() {
            Duration::from_secs(1)
        } else {
            Duration::from_secs(5)
        }
    }

    pub fn show(&mut self, snapshot: &Snapshot) {
        let Some(bar) = &self.bar else {
            output::status(&status_line::format(snapshot, Style::Plain, true));
            return;
        };
        if let Some((done, total_s)) = snapshot.estimator.as_ref().and_then(|v| v.replay) {
            if !self.replay {
                bar.set_style(style(
                    "{msg}\n[launch] replay {wide_bar} {percent:>3} %  ETA {eta}",
                ));
                bar.set_length(ms(total_s));
                bar.reset_eta();
                self.replay = true;
            }
            bar.set_position(ms(done * total_s));
        }
        // Broken between fields at the terminal's width (read each time: it can be resized).
        let (_, columns) = console::Term::stderr().size();
        bar.set_message(status_line::format_wrapped(
            snapshot,
            Style::Terminal,
            false,
            usize::from(columns),
        ));
    }

    /// The line at the end of the run, left in place (before the summary).
    pub fn last(&mut self, snapshot: &Snapshot) {
        let style = if self.bar.is_some() {
            Style::Terminal
        } else {
            Style::Plain
        };
        self.finish();
        output::status(&status_line::format(snapshot, style, true));
    }

    /// Removes the redrawn line.
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            output::set_bar(None);
            bar.finish_and_clear();
        }
    }
}

impl Drop for StatusDisplay {
    fn drop(&mut self) {
        self.finish();
    }
}
