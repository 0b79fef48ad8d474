//! Helpers shared by the end-to-end tests: the real binary, scratch directories,
//! and a watchdog so that a hung child fails the test instead of stalling CI.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use wait_timeout::ChildExt;

/// The `teleop` binary under test.
pub fn teleop() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleop"))
}

/// Runs `cmd` to completion, killing it and failing the test after `limit`.
pub fn run_with_watchdog(mut cmd: Command, limit: Duration) -> Output {
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
    let mut child = cmd.spawn().expect("spawn teleop");
    // Drain the pipes on threads so that a chatty child cannot block on a full pipe.
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let t_out = std::thread::spawn(move || {
        let mut v = Vec::new();
        std::io::Read::read_to_end(&mut out, &mut v).ok();
        v
    });
    let t_err = std::thread::spawn(move || {
        let mut v = Vec::new();
        std::io::Read::read_to_end(&mut err, &mut v).ok();
        v
    });
    let status = match child.wait_timeout(limit).expect("wait") {
        Some(s) => s,
        None => {
            child.kill().ok();
            child.wait().ok();
            panic!("watchdog: {cmd:?} still running after {limit:?}; killed");
        }
    };
    Output { status, stdout: t_out.join().unwrap_or_default(), stderr: t_err.join().unwrap_or_default() }
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Reads a `summary.json` as the type `teleop` writes.
pub fn read_summary(path: &Path) -> teleop_record::summary::Summary {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A background `teleop` whose stderr lines are collected; killed on drop.
pub struct Background {
    pub child: std::process::Child,
    lines: std::sync::mpsc::Receiver<String>,
    pub seen: Vec<String>,
    stdout: Option<std::thread::JoinHandle<Vec<u8>>>,
}

impl Background {
    /// Starts `cmd` with piped output.
    pub fn start(mut cmd: Command) -> Self {
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
        let mut child = cmd.spawn().expect("spawn teleop");
        let err = child.stderr.take().expect("stderr");
        let mut out = child.stdout.take().expect("stdout");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stdout = std::thread::spawn(move || {
            let mut v = Vec::new();
            std::io::Read::read_to_end(&mut out, &mut v).ok();
            v
        });
        Self { child, lines: rx, seen: Vec::new(), stdout: Some(stdout) }
    }

    /// Waits up to `limit` for a stderr line containing `needle`; returns it.
    pub fn wait_for_line(&mut self, needle: &str, limit: Duration) -> String {
        self.wait_for_all(&[needle], limit)
    }

    /// Waits up to `limit` for a stderr line containing every one of `needles`.
    pub fn wait_for_all(&mut self, needles: &[&str], limit: Duration) -> String {
        let t0 = std::time::Instant::now();
        let hit = |l: &str| needles.iter().all(|n| l.contains(n));
        if let Some(l) = self.seen.iter().find(|l| hit(l)) {
            return l.clone();
        }
        let needle = needles.join(" … ");
        while t0.elapsed() < limit {
            match self.lines.recv_timeout(Duration::from_millis(50)) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if hit(&l) {
                        return l;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(_) => break,
            }
        }
        panic!("watchdog: no line with {needle:?} within {limit:?}; saw:\n{}", self.seen.join("\n"));
    }

    /// The pid printed by the launcher for `process` (`[launch] <process> pid N`).
    pub fn pid_of(&mut self, process: &str) -> i32 {
        let line = self.wait_for_line(&format!("[launch] {process} pid "), Duration::from_secs(20));
        line.rsplit(' ').next().and_then(|p| p.parse().ok()).expect("pid")
    }

    /// Waits for exit within `limit` (kills and panics after); returns the status and
    /// everything written to stderr.
    pub fn wait(mut self, limit: Duration) -> (std::process::ExitStatus, String, String) {
        let status = match self.child.wait_timeout(limit).expect("wait") {
            Some(s) => s,
            None => {
                self.child.kill().ok();
                self.child.wait().ok();
                panic!(
                    "watchdog: teleop still running after {limit:?}; killed. stderr:\n{}",
                    self.seen.join("\n")
                );
            }
        };
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(200)) {
            self.seen.push(l);
        }
        let stdout = self.stdout.take().and_then(|h| h.join().ok()).unwrap_or_default();
        (status, self.seen.join("\n"), String::from_utf8_lossy(&stdout).into_owned())
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.child.kill().ok();
            self.child.wait().ok();
        }
    }
}

/// MODEL §7 "Real time": asserts that the `master.csv` and `slave.csv` rows of
/// the run in `run` before tick `first` (its first irregular tick: held, or
/// acting on a late sample or state, either side) are the simulation's in
/// `sim` as written, byte for byte; returns how many rows that was on both.
pub fn identical_rows_before(sim: &Path, run: &Path, first: u64) -> usize {
    let rows = |dir: &Path, side: &str| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join(format!("{side}.csv"))).expect("csv");
        text.lines().map(String::from).collect()
    };
    let mut identical = usize::MAX;
    for side in ["master", "slave"] {
        let (a, b) = (rows(sim, side), rows(run, side));
        assert_eq!(a[0], b[0], "{side}.csv header");
        // Row i + 1 is tick i.
        let n = (first as usize).min(a.len() - 1).min(b.len() - 1);
        for i in 1..=n {
            assert_eq!(
                a[i],
                b[i],
                "{side}.csv tick {} differs from the simulation's (first irregular tick {first})",
                i - 1
            );
        }
        identical = identical.min(n);
    }
    identical
}

/// A unique instance name for one test.
pub fn instance(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// A `master.csv`/`slave.csv`: its numeric columns row by row and its `state`
/// column (the last).
pub fn csv_table(path: &Path) -> (Vec<Vec<f64>>, Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    assert!(header.ends_with(",state"), "{}: header {header:?}", path.display());
    let mut rows = Vec::new();
    let mut states = Vec::new();
    for l in lines {
        let (nums, state) = l.rsplit_once(',').unwrap_or_else(|| panic!("{}: row {l:?}", path.display()));
        rows.push(
            nums.split(',').map(|x| x.parse::<f64>().unwrap_or_else(|e| panic!("{x:?}: {e}"))).collect(),
        );
        states.push(state.to_string());
    }
    (rows, states)
}
