//! The summary's safety (MODEL §7a): the outcome, the faults, each side's
//! events and mode spans, the channel's watch of its senders.

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::metrics::SafetyTally;
use teleop_common::safety::Mode;
use teleop_common::scenario::OnFault;
use teleop_common::vocab::{PerRole, Process};

use crate::logs::ChannelLog;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunOutcome {
    /// Every process ran to the end.
    Completed,
    /// A process failed, was killed or stopped before the end.
    Faulted,
    /// The launcher was told to stop (Ctrl-C, SIGTERM).
    Interrupted,
    /// A side's own state went non-finite (not an injected `nan` drill): the
    /// model diverged; that side stopped in its safe state at the first
    /// non-finite tick.
    Diverged,
}

/// One fault of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// When the launcher saw it (s since tick 0); null before the start.
    pub t_s: Option<f64>,
    /// The process it concerns; null for the run as a whole.
    pub process: Option<Process>,
    /// What happened, in words.
    pub cause: String,
}

impl Fault {
    /// A fault at `t_s` of `process` (`None`: of the run as a whole), for `cause`.
    pub fn new(t_s: Option<f64>, process: Option<Process>, cause: &FaultCause) -> Self {
        Self { t_s, process, cause: cause.to_string() }
    }
}

/// What a fault is, one kind each: what the supervisor sees of its children,
/// what the logs tell of a process's end, what a side catches of itself.
/// `Fault::cause` is its sentence ([`std::fmt::Display`]), as `summary.json`
/// and the printed line say it.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultCause {
    /// A process (or the bridge) ended before the run did: `how`, from its
    /// exit (`ended with exit status 1: …`, `exited before the run ended`).
    Ended {
        /// `master`, `slave`, `channel` or `bridge`.
        part: String,
        /// How.
        how: String,
    },
    /// A process's last log has no end entry: it was killed.
    LogWithoutEnd {
        /// Whose log.
        process: Process,
        /// The last tick in it and the run's ticks.
        at: Option<(u64, u64)>,
        /// Its last frame is torn.
        torn: bool,
    },
    /// A process's log says it stopped before the end of the run.
    StoppedEarly {
        /// Whose log.
        process: Process,
    },
    /// … and it was restarted (`count` of `max`).
    Restarted {
        /// What ended.
        ended: Box<FaultCause>,
        /// This restart's number.
        count: u32,
        /// `[safety] max_restarts`.
        max: u32,
    },
    /// … and it was not restarted, for this reason (the policy's).
    NotRestarted {
        /// What ended.
        ended: Box<FaultCause>,
        /// Why not.
        why: String,
    },
    /// … and its restart failed.
    RestartFailed {
        /// What ended.
        ended: Box<FaultCause>,
        /// The error.
        error: String,
    },
    /// Not every part reported READY in time.
    NotReady {
        /// The time allowed.
        timeout: std::time::Duration,
        /// Who was ready.
        ready: Vec<String>,
    },
    /// The START command could not be published.
    StartNotPublished,
    /// A slave host: the master host stopped the run before it started.
    StoppedBeforeStart,
    /// A slave host: the master host did not start the run in time.
    NoStartWithin {
        /// The time allowed.
        wait: std::time::Duration,
    },
    /// The run went past its time limit with parts still running.
    Overran {
        /// The limit.
        limit: std::time::Duration,
        /// What still ran.
        running: Vec<String>,
    },
    /// A side's own state went non-finite (no drill named it): it diverged.
    Diverged {
        /// Which side.
        side: Role,
        /// The quantity.
        what: &'static str,
        /// The tick, and its time (s).
        k: u64,
        /// `k / rate` (s).
        t_s: f64,
    },
    /// A side caught a non-finite value (a drill's, or one it received).
    CaughtNonFinite {
        /// Which side.
        side: Role,
        /// The quantity.
        what: &'static str,
    },
}

impl std::fmt::Display for FaultCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Ended { part, how } => write!(f, "the {part} process {how}"),
            Self::LogWithoutEnd { process, at, torn } => write!(
                f,
                "the {process} process's log ends without its end entry{}{} (the process was killed)",
                at.map_or_else(String::new, |(k, ticks)| format!(" at tick {k} of {ticks}")),
                if *torn { ", inside a torn frame" } else { "" }
            ),
            Self::StoppedEarly { process } => {
                write!(f, "the {process} process stopped before the end of the run")
            }
            Self::Restarted { ended, count, max } => write!(f, "{ended}; restarted ({count} of {max})"),
            Self::NotRestarted { ended, why } => write!(f, "{ended} ({why})"),
            Self::RestartFailed { ended, error } => write!(f, "{ended} (restart failed: {error})"),
            Self::NotReady { timeout, ready } => {
                write!(f, "not every process was ready within {timeout:?} (ready: {ready:?})")
            }
            Self::StartNotPublished => f.write_str("cannot publish the start command"),
            Self::StoppedBeforeStart => f.write_str("the master host stopped the run before it started"),
            Self::NoStartWithin { wait } => {
                write!(f, "the master host did not start the run within {wait:?}")
            }
            Self::Overran { limit, running } => write!(
                f,
                "the run did not end within {limit:?}: {} still running (stopped with SIGSTOP, or hung)",
                running.join(", ")
            ),
            Self::Diverged { side, what, k, t_s } => write!(
                f,
                "the {} side diverged: its {what} went non-finite at tick {k} (t = {t_s} s); it stopped there in its safe state",
                side.name()
            ),
            Self::CaughtNonFinite { side, what } => {
                write!(
                    f,
                    "the {} side caught a non-finite {what} and entered its safe state for good",
                    side.name()
                )
            }
        }
    }
}

/// One safety event as `summary.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// When (s, the tick's time).
    pub t_s: f64,
    /// What kind of event (serialised as `link_lost`, `resumed`, …).
    pub kind: EventKind,
    /// What happened, in words.
    pub detail: String,
    /// Real time, a timeout's `link_lost` only: from the freshest sample's due
    /// time to the declaring tick having run (its nominal latency plus that
    /// tick's wake-up latency and compute time), ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_latency_ms: Option<f64>,
}

/// The kinds of event `summary.json` records: a side's (MODEL §7a) and the
/// channel's watch of its senders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The link was declared lost.
    LinkLost,
    /// Back to tracking.
    Resumed,
    /// A non-finite quantity was caught.
    NonFinite,
    /// A joint's torque reached the limit.
    TorqueLimited,
    /// The side entered `faulted` for good.
    Faulted,
    /// The process (a side, or the channel) was restarted.
    Restarted,
    /// The channel: a sender sent nothing for `link_timeout_ms`.
    SenderSilent,
    /// The channel: the sender is back.
    SenderBack,
    /// A side's outside plant had not given the tick's state (real time).
    PlantLate,
    /// A side's outside plant was silent for `link_timeout_ms`: safe state.
    PlantLost,
}

impl EventKind {
    /// Its name in `summary.json`, MCAP and the printed table.
    pub fn name(self) -> &'static str {
        match self {
            Self::LinkLost => "link_lost",
            Self::Resumed => "resumed",
            Self::NonFinite => "non_finite",
            Self::TorqueLimited => "torque_limited",
            Self::Faulted => "faulted",
            Self::Restarted => "restarted",
            Self::SenderSilent => "sender_silent",
            Self::SenderBack => "sender_back",
            Self::PlantLate => "plant_late",
            Self::PlantLost => "plant_lost",
        }
    }

    /// The kind of a side's safety event.
    pub fn of(e: &teleop_common::safety::EventKind) -> Self {
        use teleop_common::safety::EventKind as K;
        match e {
            K::LinkLost { .. } => Self::LinkLost,
            K::Resumed { .. } => Self::Resumed,
            K::NonFinite { .. } => Self::NonFinite,
            K::TorqueLimited { .. } => Self::TorqueLimited,
            K::Faulted => Self::Faulted,
            K::Restarted { .. } => Self::Restarted,
            K::PlantLate { .. } => Self::PlantLate,
            K::PlantLost { .. } => Self::PlantLost,
        }
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One change of a side's mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSpan {
    /// From (s).
    pub from_s: f64,
    /// `tracking`, `resuming`, `link_lost` or `faulted`.
    pub mode: Mode,
}

/// One side's safety over the whole run (`safety.master`, `safety.slave`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideSafety {
    /// Every event, in order.
    pub events: Vec<EventRecord>,
    /// The side's modes over the run, each from when it began.
    pub timeline: Vec<ModeSpan>,
    /// Time in the safe state (link lost or faulted) (s).
    pub time_in_safe_state_s: f64,
    /// The longest time from the freshest sample's due time to the side
    /// declaring its link lost, over its timeouts (ms); null if none.
    pub max_detection_latency_ms: Option<f64>,
    /// Ticks at which some joint's torque was clamped to the limit.
    pub torque_limited_ticks: u64,
    /// Ticks that ran on an outside plant's older state because the tick's
    /// own had not come (real time, issue 27; absent: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub plant_late_ticks: u64,
    /// The oldest such state, past its tick (ms; absent: none late).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_plant_late_ms: Option<f64>,
    /// The mode the side was in at the run's end: `tracking` unless a link
    /// loss never resumed (`link_lost`, `resuming`) or the side faulted.
    #[serde(default)]
    pub ended_in: Mode,
}

impl SideSafety {
    /// The figures of a side's tally at `rate_hz`.
    pub fn new(t: &SafetyTally, rate_hz: f64) -> Self {
        Self {
            events: t
                .events
                .iter()
                .map(|e| EventRecord {
                    t_s: e.k as f64 / rate_hz,
                    kind: EventKind::of(&e.kind),
                    detail: e.kind.detail(),
                    wall_latency_ms: None,
                })
                .collect(),
            timeline: t
                .modes
                .iter()
                .map(|(k, mode)| ModeSpan { from_s: *k as f64 / rate_hz, mode: *mode })
                .collect(),
            time_in_safe_state_s: t.safe_ticks as f64 / rate_hz,
            max_detection_latency_ms: t.max_detection_latency_ns.map(|ns| ns as f64 / 1e6),
            torque_limited_ticks: t.torque_limited_ticks,
            plant_late_ticks: t.plant_late_ticks,
            max_plant_late_ms: (t.plant_late_ticks > 0)
                .then(|| t.max_plant_behind_ticks as f64 / rate_hz * 1e3),
            ended_in: t.modes.last().map_or(Mode::Tracking, |(_, m)| *m),
        }
    }

    /// When the side entered the mode it ended in (s), if it did not end tracking.
    pub fn unresumed_since_s(&self) -> Option<f64> {
        (self.ended_in != Mode::Tracking)
            .then(|| self.timeline.iter().rev().find(|s| s.mode == self.ended_in).map_or(0.0, |s| s.from_s))
    }

    /// The timeline in one line: `tracking 0.000 · link_lost 2.651 · …`.
    pub fn timeline_line(&self) -> String {
        self.timeline
            .iter()
            .map(|s| format!("{} {:.3}", s.mode.name(), s.from_s))
            .collect::<Vec<_>>()
            .join(" · ")
    }
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// The exit code of a run that ran to its end with a side still in its safe
/// state (`link_lost` or `resuming` at the end): not "completed" in the exit
/// code, whatever `outcome` says of the processes.
pub const UNRESUMED_EXIT: u8 = 4;

/// `summary.json`'s `safety`: the limits in force and what they did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetySummary {
    /// `[safety] max_torque_nm` (N m per joint).
    pub max_torque_nm: f64,
    /// `[safety] link_timeout_ms`.
    pub link_timeout_ms: f64,
    /// `[safety] resume_after_ms`.
    pub resume_after_ms: f64,
    /// `[safety] max_torque_rate_nm_per_s`.
    pub max_torque_rate_nm_per_s: f64,
    /// `[safety] on_fault`.
    pub on_fault: OnFault,
    /// The master's safety.
    pub master: SideSafety,
    /// The slave's safety.
    pub slave: SideSafety,
    /// `teleop run` only: the channel's watch of the senders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<Vec<EventRecord>>,
}

impl SafetySummary {
    /// The two sides' safety, keyed by role.
    pub fn sides(&self) -> PerRole<&SideSafety> {
        PerRole { master: &self.master, slave: &self.slave }
    }

    /// The sides that did not end tracking, in words: `slave ended in link_lost
    /// (from 2.651 s, never resumed)`; empty when both ended tracking.
    pub fn unresumed(&self) -> Vec<String> {
        self.sides()
            .iter()
            .map(|(role, side)| (role.name(), *side))
            .filter_map(|(role, side)| {
                side.unresumed_since_s().map(|t| {
                    let how = match side.ended_in {
                        Mode::Resuming => "still resuming at the end",
                        Mode::Faulted => "faulted",
                        _ => "never resumed",
                    };
                    format!("{role} ended in {} (from {t:.3} s, {how})", side.ended_in.name())
                })
            })
            .collect()
    }

    /// True if a side ever lost its link.
    pub fn link_losses(&self) -> usize {
        [&self.master, &self.slave]
            .iter()
            .map(|s| s.events.iter().filter(|e| e.kind == EventKind::LinkLost).count())
            .sum()
    }
}

/// The faults of the sides themselves: a side that caught a non-finite value
/// and entered `faulted` (MODEL §7a), and whether one of them is a divergence
/// (its own state went non-finite at a tick no `nan` drill of `sc`'s faults
/// names, on a side driving its built-in arm: an outside plant's non-finite
/// state is the plant's fault, caught, not the model's divergence).
pub fn side_faults(
    safety: &PerRole<SafetyTally>,
    sc: &teleop_common::scenario::Scenario,
) -> (Vec<Fault>, bool) {
    let (faults, rate_hz) = (&sc.faults, sc.timing.rate_hz);
    let mut diverged = false;
    let list = safety
        .iter()
        .filter_map(|(role, t)| {
            let k = t.first_fault_tick()?;
            let quantity = t.events.iter().find_map(|e| match e.kind {
                teleop_common::safety::EventKind::NonFinite { quantity } => Some(quantity),
                _ => None,
            });
            let state = quantity == Some(teleop_common::safety::Quantity::State);
            let outside = sc.side_spec(role).plant != teleop_common::scenario::PlantSpec::BuiltIn;
            let what = match quantity {
                Some(_) if state && outside => "state (q, q', q'') from its outside plant",
                q => q.map_or("value", |q| q.name()),
            };
            let own = state && !outside && !faults.non_finite(role, k, rate_hz);
            diverged |= own;
            let t_s = k as f64 / rate_hz;
            let cause = if own {
                FaultCause::Diverged { side: role, what, k, t_s }
            } else {
                FaultCause::CaughtNonFinite { side: role, what }
            };
            Some(Fault::new(Some(t_s), Some(Process::from(role)), &cause))
        })
        .collect();
    (list, diverged)
}

/// The channel's watch of the senders as `summary.json` events (`t_s` from tick
/// 0, found from the released samples' tick stamps).
pub fn channel_watch(log: &ChannelLog, period_ns: u64) -> Vec<EventRecord> {
    let epoch_ns = log.samples.first().map_or(0, |s| s.tick_mono_ns.saturating_sub(s.seq * period_ns));
    let t = |at_ns: u64| at_ns.saturating_sub(epoch_ns) as f64 * 1e-9;
    let mut events: Vec<EventRecord> = log
        .watch
        .iter()
        .map(|(d, silent, seq, at_ns)| EventRecord {
            wall_latency_ms: None,
            t_s: t(*at_ns),
            kind: if *silent { EventKind::SenderSilent } else { EventKind::SenderBack },
            detail: if *silent {
                format!(
                    "the {} sender sent nothing for link_timeout_ms (last sequence {})",
                    d.name(),
                    if *seq == u64::MAX { "none".into() } else { seq.to_string() }
                )
            } else {
                format!("the {} sender is back (sequence {seq})", d.name())
            },
        })
        .collect();
    events.extend(log.restarts.iter().map(|(count, at_ns)| EventRecord {
        wall_latency_ms: None,
        t_s: t(*at_ns),
        kind: EventKind::Restarted,
        detail: format!("channel restarted (restart {count}) with empty queues"),
    }));
    events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    events
}
