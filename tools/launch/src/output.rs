//! Launcher output: child lines prefixed with `[name]`, the status line, the summary.
//!
//! All writes go through one lock so lines never interleave. On a terminal the status line is
//! an indicatif bar at the bottom of stderr ([`set_bar`]): every other line is printed above
//! it, with the bar lifted while it is written.

use std::io::{BufRead, BufReader, IsTerminal, Read, Write};
use std::sync::Mutex;

use indicatif::ProgressBar;

static LOCK: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Whether the live (redrawn) status line is used.
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// The bar other output must be printed around (`None`: none drawn).
pub fn set_bar(bar: Option<ProgressBar>) {
    *LOCK.lock().unwrap_or_else(|p| p.into_inner()) = bar;
}

/// Runs `write` under the lock, with the bar (if any) cleared meanwhile and redrawn after.
fn around_bar<R>(write: impl FnOnce() -> R) -> R {
    let guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    match guard.as_ref() {
        Some(bar) => bar.suspend(write),
        None => write(),
    }
}

/// Print one line to stdout or stderr.
pub fn line(to_stderr: bool, text: &str) {
    around_bar(|| {
        if to_stderr {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "{text}");
            let _ = err.flush();
        } else {
            let _ = std::io::stderr().flush();
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{text}");
            let _ = out.flush();
        }
    });
}

/// A status line printed as a line of its own (on stderr, with the launcher's messages).
pub fn status(text: &str) {
    line(true, text);
}

/// Copy a child's pipe line by line with a `[name]` prefix (on its own thread).
pub fn forward(name: String, pipe: impl Read + Send + 'static, to_stderr: bool) {
    std::thread::spawn(move || {
        let mut reader = BufReader::new(pipe);
        let mut buf = Vec::new();
        loop {
            buf.clear();
            match reader.read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let text = String::from_utf8_lossy(&buf);
                    line(
                        to_stderr,
                        &format!("[{name}] {}", text.trim_end_matches(['\n', '\r'])),
                    );
                }
            }
        }
    });
}

/// `tracing` writer that respects the status line.
pub struct Sink;

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        around_bar(|| std::io::stderr().lock().write_all(buf))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}
