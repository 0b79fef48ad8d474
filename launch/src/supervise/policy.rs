//! The supervisor's policy as pure functions (MODEL §7a "Supervision"): what a
//! child's end is, whether a dead child may be restarted, how long a run may
//! take and how far ahead tick 0 is set. The supervisor's loop
//! ([`super::Supervisor`]) only applies them.

use std::time::Duration;

use teleop_common::scenario::OnFault;
use teleop_common::vocab::ClockMode;

use super::{Exit, Part};

/// How long the three get to report READY.
pub const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Margin between START and tick 0, so every process is asleep before it.
pub const EPOCH_MARGIN_NS: u64 = 100_000_000;
/// Across hosts: margin between START and tick 0 (the START crosses the
/// network to the slave host first).
pub const SPLIT_EPOCH_MARGIN_NS: u64 = 1_000_000_000;
/// How often the launcher checks its children and the status service.
pub const SUPERVISE_EVERY: Duration = Duration::from_millis(10);
/// How long a stopped process may take before it is killed.
pub const STOP_GRACE: Duration = Duration::from_millis(800);
/// Across hosts the end waits this much longer, for the other host and the
/// logs' fetch (s).
pub const ACROSS_HOSTS_EXTRA_S: f64 = 90.0;

/// When a dead child may be restarted: the scenario's `[safety]` and the run's
/// clock and length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartPolicy {
    /// `[safety] on_fault`.
    pub on_fault: OnFault,
    /// `[safety] max_restarts`, per part.
    pub max_restarts: u32,
    /// The run's clock (a virtual clock cannot hold a run for a restart).
    pub clock: ClockMode,
    /// The run's length (s): after it, nothing is restarted.
    pub duration_s: f64,
}

impl RestartPolicy {
    /// Why a part that died at `t_s` (from tick 0), having been restarted
    /// `restarts` times, may not be restarted now; `None` if it may.
    pub fn refusal(&self, t_s: Option<f64>, restarts: u32) -> Option<String> {
        if self.on_fault == OnFault::Stop {
            return Some("on_fault = stop".into());
        }
        if self.clock == ClockMode::Virtual {
            return Some("not restarted: the virtual clock cannot hold a run".into());
        }
        if t_s.is_some_and(|t| t >= self.duration_s) {
            return Some("not restarted: the run was over".into());
        }
        if restarts >= self.max_restarts {
            return Some(format!("not restarted: max_restarts = {} used up", self.max_restarts));
        }
        None
    }
}

/// What the children said of themselves (their READY, DONE and STOPPED).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Reports {
    /// Who reported READY.
    pub ready: Vec<Part>,
    /// Who reported DONE (ran to the end).
    pub done: Vec<Part>,
    /// Who reported STOPPED (ended early, on a signal).
    pub stopped: Vec<Part>,
}

impl Reports {
    /// Forgets what a part said, for its restart.
    pub fn forget_end(&mut self, part: Part) {
        self.stopped.retain(|p| *p != part);
        self.done.retain(|p| *p != part);
    }
}

/// A child's early end: the part, what it did, and whether a signal killed it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EarlyEnd {
    /// Who.
    pub part: Part,
    /// What it did (`ended with exit status 1: …`, `exited before the run ended`).
    pub what: String,
    /// A signal killed it (no Ctrl-C to wait for).
    pub signalled: bool,
}

/// The first child (in the order the parts were started) that failed, or
/// exited before its DONE. A child that reported STOPPED counts once it has
/// exited (its log is then complete, and a restart reads it whole).
pub fn early_end(exits: &[(Part, Option<Exit>)], reports: &Reports) -> Option<EarlyEnd> {
    exits.iter().find_map(|(part, exit)| {
        let e = exit.as_ref()?;
        let (what, signalled) = if !e.success {
            (e.described.clone(), e.signalled)
        } else if reports.stopped.contains(part) {
            ("stopped before the end of the run (it was sent a signal)".into(), false)
        } else if !reports.done.contains(part) {
            ("exited before the run ended".into(), false)
        } else {
            return None;
        };
        Some(EarlyEnd { part: *part, what, signalled })
    })
}

/// How long a run may take before the launcher names what still runs:
/// real time its length, the longest delay and 10 s (and the hosts' extra
/// across two hosts); virtual time a minute and 20× its length.
pub fn run_limit(clock: ClockMode, duration_s: f64, max_delay_s: f64, across_hosts: bool) -> Duration {
    let across = if across_hosts { ACROSS_HOSTS_EXTRA_S } else { 0.0 };
    match clock {
        ClockMode::Realtime => Duration::from_secs_f64(duration_s + max_delay_s + 10.0 + across),
        ClockMode::Virtual => Duration::from_secs_f64(60.0 + duration_s * 20.0),
    }
}

/// Tick 0's time for a START published at `now_ns`: real time a margin ahead
/// (longer across hosts, where START crosses the network first); virtual time 0.
pub fn epoch_ns(clock: ClockMode, now_ns: u64, across_hosts: bool) -> u64 {
    let margin = if across_hosts { SPLIT_EPOCH_MARGIN_NS } else { EPOCH_MARGIN_NS };
    match clock {
        ClockMode::Realtime => now_ns + margin,
        ClockMode::Virtual => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::vocab::Process;

    const HOLD: RestartPolicy = RestartPolicy {
        on_fault: OnFault::Hold,
        max_restarts: 2,
        clock: ClockMode::Realtime,
        duration_s: 6.0,
    };

    #[test]
    fn a_restart_is_refused_for_each_reason_in_order() {
        assert_eq!(HOLD.refusal(Some(1.0), 0), None);
        assert_eq!(HOLD.refusal(Some(1.0), 1), None);
        assert_eq!(HOLD.refusal(Some(1.0), 2).as_deref(), Some("not restarted: max_restarts = 2 used up"));
        assert_eq!(HOLD.refusal(Some(6.0), 0).as_deref(), Some("not restarted: the run was over"));
        assert_eq!(HOLD.refusal(None, 0), None, "before tick 0 the caller refuses, not the policy");
        let stop = RestartPolicy { on_fault: OnFault::Stop, ..HOLD };
        assert_eq!(stop.refusal(Some(1.0), 0).as_deref(), Some("on_fault = stop"));
        let virt = RestartPolicy { clock: ClockMode::Virtual, ..HOLD };
        assert_eq!(
            virt.refusal(Some(1.0), 0).as_deref(),
            Some("not restarted: the virtual clock cannot hold a run")
        );
        // on_fault = stop is named first, whatever else holds.
        let all =
            RestartPolicy { on_fault: OnFault::Stop, clock: ClockMode::Virtual, max_restarts: 0, ..HOLD };
        assert_eq!(all.refusal(Some(9.0), 5).as_deref(), Some("on_fault = stop"));
    }

    fn exit(success: bool, signalled: bool) -> Option<Exit> {
        Some(Exit {
            success,
            signalled,
            described: format!("ended with {}", if signalled { "signal SIGKILL" } else { "exit status 1" }),
        })
    }

    #[test]
    fn an_early_end_is_the_first_failed_or_unfinished_child() {
        let (m, s, c) =
            (Part::Process(Process::Master), Part::Process(Process::Slave), Part::Process(Process::Channel));
        let mut reports = Reports { done: vec![m], ..Reports::default() };
        // A clean exit after DONE is no early end; one still running neither.
        assert_eq!(early_end(&[(m, exit(true, false)), (s, None)], &reports), None);
        // A clean exit without DONE is.
        let e = early_end(&[(m, exit(true, false)), (s, exit(true, false))], &reports).expect("early");
        assert_eq!((e.part, e.what.as_str(), e.signalled), (s, "exited before the run ended", false));
        // A STOPPED child that exited says it was sent a signal.
        reports.stopped.push(s);
        let e = early_end(&[(s, exit(true, false))], &reports).expect("early");
        assert_eq!(e.what, "stopped before the end of the run (it was sent a signal)");
        // A failure wins over its reports, and a signal is said.
        let e = early_end(&[(c, exit(false, true)), (s, exit(true, false))], &reports).expect("early");
        assert_eq!((e.part, e.what.as_str(), e.signalled), (c, "ended with signal SIGKILL", true));
        reports.forget_end(s);
        assert!(reports.stopped.is_empty());
    }

    #[test]
    fn limits_and_epochs_follow_the_clock_and_the_hosts() {
        assert_eq!(run_limit(ClockMode::Realtime, 6.0, 0.6, false), Duration::from_secs_f64(16.6));
        assert_eq!(run_limit(ClockMode::Realtime, 6.0, 0.6, true), Duration::from_secs_f64(106.6));
        assert_eq!(run_limit(ClockMode::Virtual, 6.0, 0.6, false), Duration::from_secs(180));
        assert_eq!(epoch_ns(ClockMode::Realtime, 5, false), 5 + EPOCH_MARGIN_NS);
        assert_eq!(epoch_ns(ClockMode::Realtime, 5, true), 5 + SPLIT_EPOCH_MARGIN_NS);
        assert_eq!(epoch_ns(ClockMode::Virtual, 5, true), 0);
    }
}
