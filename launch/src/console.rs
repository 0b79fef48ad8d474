//! What the launcher says, said so that it can never end a run: a closed or
//! broken stdout or stderr (`teleop run 2>&1 | head -3`) makes a write fail,
//! and the failure is ignored, and every line also goes to `DIR/launch.log` once
//! the run directory exists. (`println!` would panic on the first such write;
//! every command leaves SIGPIPE ignored, so a closed pipe is an error to
//! ignore, not a signal that kills the launcher and, through PDEATHSIG, its
//! children before their logs are converted, and the exit code stays the
//! command's own.) Nothing in `teleop` prints any other way.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::{Mutex, OnceLock};

/// The run directory's `launch.log`, once opened.
static LOG: OnceLock<Mutex<File>> = OnceLock::new();

/// The log file's name in a run directory.
pub const LAUNCH_LOG: &str = teleop_record::dir::LAUNCH_LOG;

/// Starts copying every line to `dir/launch.log` (once per process).
pub fn log_to(dir: &Path) -> std::io::Result<()> {
    let file = File::options().create(true).append(true).open(dir.join(LAUNCH_LOG))?;
    let _ = LOG.set(Mutex::new(file));
    Ok(())
}

fn to_log(text: &str) {
    if let Some(log) = LOG.get()
        && let Ok(mut f) = log.lock()
    {
        let _ = writeln!(f, "{text}");
    }
}

/// Text to stdout as it is (a table, a file's text), never logged; a write
/// error (a closed pipe, a full disk behind `>`) is ignored.
pub fn print(text: &str) {
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(text.as_bytes());
    let _ = o.flush();
}

/// A line to stdout (results, tables), and to the log.
pub fn out(text: &str) {
    let _ = writeln!(std::io::stdout().lock(), "{text}");
    to_log(text);
}

/// The live status line on stderr, while one is shown (never logged).
static STATUS: Mutex<Option<String>> = Mutex::new(None);

/// A line to stderr (progress, the processes' logs, errors), and to the log.
/// A live status line, if shown, is cleared first and redrawn after.
pub fn err(text: &str) {
    let status = STATUS.lock().ok();
    let shown = status.as_ref().and_then(|s| s.as_ref());
    let mut e = std::io::stderr().lock();
    let _ = match shown {
        Some(line) => write!(e, "\r\x1b[K{text}\n{line}"),
        None => writeln!(e, "{text}"),
    };
    let _ = e.flush();
    to_log(text);
}

/// Shows (or redraws) the one-line live status on stderr; only for a
/// terminal (the caller checks).
pub fn status(line: &str) {
    if let Ok(mut s) = STATUS.lock() {
        let mut e = std::io::stderr().lock();
        let _ = write!(e, "\r\x1b[K{line}");
        let _ = e.flush();
        *s = Some(line.to_string());
    }
}

/// Removes the live status line.
pub fn status_clear() {
    if let Ok(mut s) = STATUS.lock()
        && s.take().is_some()
    {
        let mut e = std::io::stderr().lock();
        let _ = write!(e, "\r\x1b[K");
        let _ = e.flush();
    }
}
