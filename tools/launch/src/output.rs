//! Launcher output: child lines prefixed with `[name]`, and one live status line.
//!
//! All writes go through one lock so lines never interleave. On a terminal the status line
//! sits at the bottom of stderr and is cleared before any other line is printed.

use std::io::{BufRead, BufReader, IsTerminal, Read, Write};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

static LOCK: Mutex<()> = Mutex::new(());
static STATUS_SHOWN: AtomicBool = AtomicBool::new(false);

/// Whether the live (redrawn) status line is used.
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

fn clear_status(err: &mut impl Write) {
    if STATUS_SHOWN.swap(false, Ordering::Relaxed) {
        let _ = write!(err, "\r\x1b[2K");
    }
}

/// Print one line to stdout or stderr.
pub fn line(to_stderr: bool, text: &str) {
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let mut err = std::io::stderr().lock();
    clear_status(&mut err);
    if to_stderr {
        let _ = writeln!(err, "{text}");
    } else {
        let _ = err.flush();
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{text}");
        let _ = out.flush();
    }
}

/// Draw the status line: redrawn in place on a terminal, a plain line otherwise.
pub fn status(text: &str, live: bool) {
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let mut err = std::io::stderr().lock();
    if live {
        let _ = write!(err, "\r\x1b[2K{text}");
        STATUS_SHOWN.store(true, Ordering::Relaxed);
    } else {
        clear_status(&mut err);
        let _ = writeln!(err, "{text}");
    }
    let _ = err.flush();
}

/// Remove the live status line (before exiting).
pub fn finish() {
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let mut err = std::io::stderr().lock();
    clear_status(&mut err);
    let _ = err.flush();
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
        let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
        let mut err = std::io::stderr().lock();
        clear_status(&mut err);
        err.write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}
