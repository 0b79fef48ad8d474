//! The one outcome model: how a run ended, from the supervisor's events
//! ([`Outcome`], built by the launcher as it watches its children) or from
//! the logs alone ([`outcome_from_logs`], for `teleop report` and the slave
//! host's half of a run across two hosts), and what a finished run says of
//! itself, ending in one exit code ([`Verdict::exit_code`]).

use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::scenario::Scenario;
use teleop_common::vocab::Process;

use crate::dir::RunDir;
use crate::logs::{read_channel_log, read_side_log};
use crate::summary::{Fault, FaultCause, RunOutcome, Summary, UNRESUMED_EXIT};

/// How supervision ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Every process reached its end (some perhaps after a restart).
    RanToEnd,
    /// SIGINT/SIGTERM to the launcher.
    Interrupted,
    /// A fault ended the run (`on_fault = "stop"`, restarts used up, or the run
    /// could not go on).
    Stopped,
}

/// How supervision ended and the faults on the way, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// How it ended.
    pub ending: Ending,
    /// What went wrong (a process that died or ended early, restarted or not).
    pub faults: Vec<Fault>,
}

impl Outcome {
    /// Every process ran to the end without a fault.
    pub const COMPLETED: Self = Self { ending: Ending::RanToEnd, faults: Vec::new() };

    /// A fault of the run as a whole, not of one process, that stopped it.
    pub fn run_fault(cause: &FaultCause) -> Self {
        Self { ending: Ending::Stopped, faults: vec![Fault::new(None, None, cause)] }
    }

    /// What `summary.json` says of it: interrupted, faulted (any fault, even one
    /// a restart recovered from), or completed.
    pub fn kind(&self) -> RunOutcome {
        match self.ending {
            Ending::Interrupted => RunOutcome::Interrupted,
            Ending::Stopped => RunOutcome::Faulted,
            Ending::RanToEnd if !self.faults.is_empty() => RunOutcome::Faulted,
            Ending::RanToEnd => RunOutcome::Completed,
        }
    }

    /// The master host's outcome with the slave host's (`theirs`, read from
    /// its logs: a process there that died or stopped early), each of its
    /// faults said to be on the slave host; the faults in time order.
    pub fn with_remote(&self, theirs: Self) -> Self {
        let mut merged = self.clone();
        for mut f in theirs.faults {
            f.cause = format!("on the slave host: {}", f.cause);
            merged.faults.push(f);
        }
        if theirs.ending == Ending::Stopped && merged.ending == Ending::RanToEnd {
            merged.ending = Ending::Stopped;
        }
        sort_faults(&mut merged.faults);
        merged
    }
}

/// Faults in time order, those without a time last.
pub fn sort_faults(faults: &mut [Fault]) {
    faults.sort_by(|a, b| a.t_s.unwrap_or(f64::INFINITY).total_cmp(&b.t_s.unwrap_or(f64::INFINITY)));
}

/// What a finished run says of itself, for the exit code: how supervision
/// ended, its outcome, its faults, and how many link losses its sides
/// recovered from.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// How supervision ended.
    pub ending: Ending,
    /// The outcome `summary.json` records.
    pub kind: RunOutcome,
    /// Its faults.
    pub faults: Vec<Fault>,
    /// Link losses (each side's `link_lost` events).
    pub link_losses: usize,
    /// The sides that did not end tracking, in words (`SafetySummary::unresumed`).
    pub unresumed: Vec<String>,
}

impl Verdict {
    /// The verdict of a supervision outcome alone (no logs read).
    pub fn of(outcome: &Outcome) -> Self {
        Self {
            ending: outcome.ending,
            kind: outcome.kind(),
            faults: outcome.faults.clone(),
            link_losses: 0,
            unresumed: Vec::new(),
        }
    }

    /// The verdict of a run's summary, supervision having ended as `ending`.
    pub fn of_summary(s: &Summary, ending: Ending) -> Self {
        Self {
            ending,
            kind: s.outcome,
            faults: s.faults.clone(),
            link_losses: s.safety.link_losses(),
            unresumed: s.safety.unresumed(),
        }
    }

    /// The exit code of a run: 0 completed (perhaps after link losses that
    /// all resumed), 1 faulted, 3 diverged, 4 completed with a side in its
    /// safe state at the end (a link loss that never resumed), 130
    /// interrupted.
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            RunOutcome::Completed if !self.unresumed.is_empty() => UNRESUMED_EXIT,
            RunOutcome::Completed => 0,
            RunOutcome::Interrupted => 130,
            RunOutcome::Diverged => 3,
            RunOutcome::Faulted => 1,
        }
    }

    /// The line that says why the code is what it is (none for a clean
    /// completion), naming where the results are (`out`).
    pub fn message(&self, out: &Path) -> Option<String> {
        let causes = || self.faults.iter().map(|f| f.cause.clone()).collect::<Vec<_>>().join("; ");
        let summary = RunDir::new(out).summary();
        match self.kind {
            RunOutcome::Completed if !self.unresumed.is_empty() => Some(format!(
                "teleop: warning: the run ran to its end after {} link loss(es), but {}; see safety in {}",
                self.link_losses,
                self.unresumed.join(" and "),
                summary.display()
            )),
            RunOutcome::Completed if self.link_losses > 0 => Some(format!(
                "teleop: warning: the run completed after {} link loss(es), all resumed; see safety in {}",
                self.link_losses,
                summary.display()
            )),
            RunOutcome::Completed => None,
            RunOutcome::Interrupted => {
                Some(format!("teleop: interrupted; every sample recorded so far is in {}", out.display()))
            }
            RunOutcome::Diverged => {
                Some(format!("teleop: error: {}; results in {}", causes(), out.display()))
            }
            RunOutcome::Faulted => {
                let how = if self.ending == Ending::Stopped {
                    "the other processes were stopped"
                } else {
                    "the run went on to its end"
                };
                Some(format!("teleop: error: {}; {how}; results in {}", causes(), out.display()))
            }
        }
    }
}

/// What one log file tells of its process's end: its end entry's `stopped
/// early` (`None`: no end entry, the process was killed), the last tick in it
/// (a channel's: the sequence number of its last sample, and the highest),
/// and whether its last frame is torn.
struct LogEnd {
    end: Option<bool>,
    last_k: Option<u64>,
    max_k: Option<u64>,
    torn: bool,
}

fn log_end(process: Process, path: &Path) -> Result<LogEnd> {
    Ok(match process.role() {
        Some(_) => {
            let log = read_side_log(path)?;
            let last_k = log.tick_timings().last().map(|t| t.k);
            LogEnd { end: log.end.map(|(e, _)| e.stopped_early), last_k, max_k: last_k, torn: log.truncated }
        }
        None => {
            let log = read_channel_log(path)?;
            LogEnd {
                end: log.end.map(|e| e.stopped_early),
                last_k: log.samples.last().map(|s| s.seq),
                max_k: log.samples.iter().map(|s| s.seq).max(),
                torn: log.truncated,
            }
        }
    })
}

/// One line per log that ends early: `master.tlog ends at tick 2496 of 5000:
/// truncated` (no end entry; `torn` if its last frame was cut mid-write).
pub fn truncated_logs(dir: &Path, sc: &Scenario) -> Result<Vec<String>> {
    let ticks = sc.ticks();
    let mut lines = Vec::new();
    for process in Process::ALL {
        for n in 0.. {
            let name = crate::dir::log_name(process, n);
            let path = dir.join(&name);
            if !path.exists() {
                if n > 0 {
                    break;
                }
                lines.push(format!("{name}: missing"));
                continue;
            }
            let e = log_end(process, &path)?;
            if e.end.is_none() || e.torn {
                let unit = if process.role().is_some() { "tick" } else { "sample" };
                lines.push(format!(
                    "{name} ends at {unit} {} of {ticks}: truncated{}",
                    e.max_k.map_or_else(|| "none".into(), |k| k.to_string()),
                    if e.torn { " (its last frame is torn)" } else { " (no end entry)" }
                ));
            }
        }
    }
    Ok(lines)
}

/// How the run ended, as its logs tell it. Every log of a process but its last
/// is a process that died and was restarted; the last one completed if it
/// wrote its end entry after running to the end, else the process was killed
/// (no end entry) or stopped early, and the run stopped there.
pub fn outcome_from_logs(dir: &Path, sc: &Scenario) -> Result<Outcome> {
    outcome_from_logs_of(dir, sc, &Process::ALL, false)
}

/// [`outcome_from_logs`] of the logs of `processes` only (a host of a run
/// across two hosts has its side's and its channel's). With `stop_asked` (the
/// run was interrupted, and the stop reached these processes), a last log
/// that stopped early is that stop, not a fault.
pub fn outcome_from_logs_of(
    dir: &Path,
    sc: &Scenario,
    processes: &[Process],
    stop_asked: bool,
) -> Result<Outcome> {
    let ticks = sc.ticks();
    let rate = sc.timing.rate_hz;
    let mut faults = Vec::new();
    let mut ending = Ending::RanToEnd;
    for process in processes.iter().copied() {
        let count = (1..).find(|n| !dir.join(crate::dir::log_name(process, *n)).exists()).unwrap_or(1) - 1;
        for n in 0..=count {
            let path = dir.join(crate::dir::log_name(process, n));
            let read = log_end(process, &path);
            let LogEnd { end, last_k, torn, .. } = match process.role() {
                Some(_) => read?,
                None => read.with_context(|| format!("{}: reading {}", dir.display(), path.display()))?,
            };
            let at = |k: Option<u64>| k.map(|k| (k + 1) as f64 / rate);
            let restarted = |ended: FaultCause| {
                if n < count {
                    FaultCause::Restarted {
                        ended: Box::new(ended),
                        count: n + 1,
                        max: sc.safety.max_restarts,
                    }
                } else {
                    ended
                }
            };
            let cause = match end {
                None => Some(FaultCause::LogWithoutEnd { process, at: last_k.map(|k| (k, ticks)), torn }),
                Some(true) if stop_asked && n == count => None,
                Some(true) => Some(FaultCause::StoppedEarly { process }),
                Some(false) => None,
            };
            let fault = cause.map(|c| Fault::new(at(last_k), Some(process), &restarted(c)));
            if let Some(f) = fault {
                faults.push(f);
                if n == count {
                    ending = Ending::Stopped;
                }
            }
        }
    }
    sort_faults(&mut faults);
    Ok(Outcome { ending, faults })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(t_s: Option<f64>, cause: &str) -> Fault {
        Fault { t_s, process: Some(Process::Slave), cause: cause.into() }
    }

    /// Each outcome has one exit code, and a line saying why unless it is a
    /// clean completion.
    #[test]
    fn every_outcome_has_one_exit_code() {
        let out = Path::new("runs/x");
        let mut v = Verdict::of(&Outcome::COMPLETED);
        assert_eq!((v.exit_code(), v.message(out)), (0, None));
        v.link_losses = 2;
        assert_eq!(v.exit_code(), 0);
        assert!(v.message(out).expect("a warning").contains("2 link loss(es), all resumed"));
        v.unresumed = vec!["the slave ended in link_lost".into()];
        assert_eq!(v.exit_code(), UNRESUMED_EXIT);
        let v = Verdict::of(&Outcome { ending: Ending::Interrupted, faults: vec![] });
        assert_eq!(v.exit_code(), 130);
        let stopped = Verdict::of(&Outcome::run_fault(&FaultCause::StartNotPublished));
        assert_eq!(stopped.exit_code(), 1);
        assert!(
            stopped
                .message(out)
                .expect("why")
                .contains("cannot publish the start command; the other processes were stopped")
        );
        let went_on = Verdict::of(&Outcome { ending: Ending::RanToEnd, faults: vec![fault(Some(1.0), "x")] });
        assert_eq!(went_on.kind, RunOutcome::Faulted);
        assert!(went_on.message(out).expect("why").contains("the run went on to its end"));
        let diverged = Verdict { kind: RunOutcome::Diverged, ..went_on };
        assert_eq!(diverged.exit_code(), 3);
    }

    /// The slave host's faults join the master host's in time order, said to
    /// be on the slave host, and its stop stops the run.
    #[test]
    fn the_slave_host_s_faults_join_in_time_order() {
        let ours = Outcome {
            ending: Ending::RanToEnd,
            faults: vec![fault(Some(2.0), "late"), fault(None, "timeless")],
        };
        let theirs = Outcome { ending: Ending::Stopped, faults: vec![fault(Some(1.0), "early")] };
        let merged = ours.with_remote(theirs);
        assert_eq!(merged.ending, Ending::Stopped);
        let causes: Vec<&str> = merged.faults.iter().map(|f| f.cause.as_str()).collect();
        assert_eq!(causes, ["on the slave host: early", "late", "timeless"]);
        let interrupted = Outcome { ending: Ending::Interrupted, faults: vec![] };
        assert_eq!(
            interrupted.with_remote(Outcome::run_fault(&FaultCause::StoppedBeforeStart)).ending,
            Ending::Interrupted
        );
    }
}
