//! `summary.json`: the figures of one run (the model; its text tables are in
//! [`table`]).

pub mod table;

pub use crate::hosts::HostsSummary;
pub use table::{comparison_table, runtime_table, safety_lines, stall_lines, timeliness_lines};

use serde::{Deserialize, Serialize};

use crate::logs::ChannelLog;
use crate::timing::{DirectionStats, ProcessTiming};
use teleop_common::metrics::{RunMetrics, SURFACE_THRESHOLD, SafetyTally};
use teleop_common::network::{ConfiguredLink, SegmentSource};
use teleop_common::safety::Mode;
use teleop_common::scenario::{OnFault, Scenario};
use teleop_common::stats::Quantiles;
use teleop_common::theorem::Prediction;
use teleop_common::vocab::{ClockMode, Direction, PerDirection, PerProcess, PerRole, Process};

/// The version of `summary.json`'s layout; bump on any change a reader must
/// know of.
pub const SUMMARY_SCHEMA_VERSION: u32 = 3;

/// What Theorem 2 promises, written beside it in every summary.
pub const THEOREM2_NOTE: &str = "Theorem 2 bounds the convergence time of the continuous-time, free-motion system; \
                       settle_time_s is what this discrete, delayed, disturbed run measured. They are not the same quantity.";

/// Theorem 2's prediction beside what the run measured (MODEL §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Theorem2 {
    /// `U0` at `t = 0`.
    pub u0: f64,
    /// `alpha` of eq. 30.
    pub alpha: f64,
    /// `beta` of eq. 30.
    pub beta: f64,
    /// `delta = (1 + rho)/2`.
    pub delta: f64,
    /// `T1`, the reaching time (s).
    pub reaching_time_s: f64,
    /// `T2` at the initial errors, `[m1, m2, s1, s2]`, closed form (s).
    pub sliding_time_initial_s: Vec<f64>,
    /// The same by quadrature (s).
    pub sliding_time_initial_quadrature_s: Vec<f64>,
    /// `T = T1 + max T2(e0)` (s): the prediction before the run.
    pub predicted_total_s: f64,
    /// The `|s|` below which a joint counts as on its surface.
    pub surface_threshold: f64,
    /// When each joint's `|s|` first fell below the threshold (s), or null.
    pub surface_reached_s: Vec<Option<f64>>,
    /// `T2` at the error measured then (s), or null: the paper's `T2(e(T1))`.
    pub sliding_time_measured_s: Vec<Option<f64>>,
    /// What the theorem does and does not promise.
    pub note: String,
}

/// What the samples sent under one segment got.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AchievedLink {
    /// Samples sent under it that reached the link (the channel took them in).
    pub samples_in: u64,
    /// Copies released to the receiver (a duplicate counts twice).
    pub samples_out: u64,
    /// Of `samples_in`, dropped by the profile's loss.
    pub lost_by_profile: u64,
    /// Of `samples_in`, dropped by a `[[faults]]` drill.
    pub dropped_by_drill: u64,
    /// `lost_by_profile / samples_in`; null when nothing came.
    pub loss_rate: Option<f64>,
    /// Each released copy's delay, release minus the sender's tick time (ms):
    /// in `sim` and the virtual clock whole ticks, in real time the wall clock.
    pub delay_ms: Option<Quantiles>,
}

/// One stretch of a direction under one profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSegment {
    /// The profile's name.
    pub profile: String,
    /// Its one-line description.
    pub description: String,
    /// `scenario` (from tick 0), `schedule` (`[[channel.schedule]]`) or
    /// `live_swap` (`teleop profile set`).
    pub source: SegmentSource,
    /// The first sequence number (= the sender's tick) under it.
    pub from_seq: u64,
    /// That tick's time (s).
    pub from_t_s: f64,
    /// What the profile promised (null: a live swap in a log older than
    /// format 7, whose figures were not recorded).
    pub configured: Option<ConfiguredLink>,
    /// What the samples got.
    pub achieved: AchievedLink,
}

/// One direction of the network: every profile segment actually in force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectionNetwork {
    /// In order; the first from sequence 0.
    pub segments: Vec<NetworkSegment>,
}

impl DirectionNetwork {
    /// The profiles in order, `wifi-lossy → lan`.
    pub fn profiles_line(&self) -> String {
        self.segments.iter().map(|s| s.profile.as_str()).collect::<Vec<_>>().join(" → ")
    }
}

/// A live swap the channel refused (`teleop run` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefusedSwap {
    /// When it was asked for (s since tick 0).
    pub t_s: f64,
    /// What was asked for (a library name or a file).
    pub request: String,
    /// Why it was refused.
    pub error: String,
}

/// `summary.json` `network`: per direction, what ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSummary {
    /// Master → slave.
    pub m2s: DirectionNetwork,
    /// Slave → master.
    pub s2m: DirectionNetwork,
    /// Live swaps refused (`teleop run` only; omitted when none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused_swaps: Vec<RefusedSwap>,
}

impl NetworkSummary {
    /// The network of a simulation: the segments its links went through.
    pub fn of_simulation<A, LM, RM, LS, RS, const N: usize>(
        sim: &teleop_common::sim::Simulation<A, LM, RM, LS, RS, N>,
        rate_hz: f64,
    ) -> Self
    where
        A: teleop_common::plant::Arm<N>,
        LM: teleop_common::forces::ExternalTorque<N>,
        RM: teleop_common::safety::SafeState<N>,
        LS: teleop_common::forces::ExternalTorque<N>,
        RS: teleop_common::safety::SafeState<N>,
    {
        let direction = |d: Direction| DirectionNetwork {
            segments: sim
                .link(d)
                .segments()
                .map(|g| {
                    let from_seq = g.from_seq.unwrap_or(0);
                    NetworkSegment {
                        profile: g.profile.clone(),
                        description: g.description.clone(),
                        source: g.source,
                        from_seq,
                        from_t_s: from_seq as f64 / rate_hz,
                        configured: Some(g.configured.clone()),
                        achieved: AchievedLink {
                            samples_in: g.sent,
                            samples_out: g.released,
                            lost_by_profile: g.lost,
                            dropped_by_drill: g.blacked_out,
                            loss_rate: (g.sent > 0).then(|| g.lost as f64 / g.sent as f64),
                            delay_ms: g.achieved_delay.quantiles_ms(),
                        },
                    }
                })
                .collect(),
        };
        Self {
            m2s: direction(Direction::MasterToSlave),
            s2m: direction(Direction::SlaveToMaster),
            refused_swaps: Vec::new(),
        }
    }

    /// One line per segment: `m2s  0.000 s  wifi-lossy (scenario)  delay 5 ms sd 2 ms → p50 5.0 ms  loss 3.85% → 5.94%`.
    pub fn lines(&self) -> String {
        let mut out = String::new();
        for (name, d) in [("m2s", &self.m2s), ("s2m", &self.s2m)] {
            for g in &d.segments {
                let a = &g.achieved;
                // Figures of a few samples are said to be so (a segment of 3
                // delays measured out of 2000 sent is no p50 of the profile).
                let measured = a.delay_ms.as_ref().map_or(0, |q| q.count);
                let few = if a.samples_in > 0 && measured * 10 < a.samples_in {
                    format!("  (delay of {measured} of {} samples)", a.samples_in)
                } else {
                    String::new()
                };
                out.push_str(&format!(
                    "{name:<4} from {:>8.3} s  {:<14} {:<9}  delay {} → p50 {} max {}  loss {} → {}{few}\n",
                    g.from_t_s,
                    g.profile,
                    g.source.name(),
                    g.configured.as_ref().map_or_else(|| "?".into(), ConfiguredLink::delay_words),
                    a.delay_ms.as_ref().map_or_else(|| "-".into(), |q| format!("{:.1} ms", q.p50)),
                    a.delay_ms.as_ref().map_or_else(|| "-".into(), |q| format!("{:.1} ms", q.max)),
                    g.configured
                        .as_ref()
                        .map_or_else(|| "?".into(), |c| format!("{:.2}%", 100.0 * c.loss_rate)),
                    a.loss_rate.map_or_else(|| "-".into(), |r| format!("{:.2}%", 100.0 * r)),
                ));
            }
        }
        for r in &self.refused_swaps {
            out.push_str(&format!("swap at {:.3} s refused: {} ({})\n", r.t_s, r.request, r.error));
        }
        out
    }
}

impl Theorem2 {
    /// The prediction `p` beside the measured surface times `reached` (one per
    /// joint the prediction covers).
    pub fn new(p: &Prediction, reached: &[Option<teleop_common::metrics::SurfaceReached>]) -> Self {
        Self {
            u0: p.u0,
            alpha: p.reaching.alpha,
            beta: p.reaching.beta,
            delta: p.reaching.delta,
            reaching_time_s: p.reaching.t1_s,
            sliding_time_initial_s: p.sliding_time_initial_s.clone(),
            sliding_time_initial_quadrature_s: p.sliding_time_initial_quadrature_s.clone(),
            predicted_total_s: p.predicted_total_s,
            surface_threshold: SURFACE_THRESHOLD,
            surface_reached_s: reached.iter().map(|r| r.map(|r| r.t_s)).collect(),
            sliding_time_measured_s: reached.iter().map(|r| r.map(|r| p.law.sliding_time(r.e))).collect(),
            note: THEOREM2_NOTE.into(),
        }
    }
}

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
    /// The sides that did not end tracking, in words: `slave ended in link_lost
    /// (from 2.651 s, never resumed)`; empty when both ended tracking.
    pub fn unresumed(&self) -> Vec<String> {
        [("master", &self.master), ("slave", &self.slave)]
            .into_iter()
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

/// The contents of `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// [`SUMMARY_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The run these results are of (`teleop_common::run_id`), as every log
    /// and `process.json`/`sim.json` of its directory names it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
    /// How the run ended (a simulation always completes).
    pub outcome: RunOutcome,
    /// What went wrong, in order; empty for a completed run.
    pub faults: Vec<Fault>,
    /// The tracking figures below cover the run up to this time (s): the first
    /// fault, or the whole duration.
    pub valid_until_s: f64,
    /// The controller of each side (`{"master": "nftsm", "slave": "nftsm"}`;
    /// the two may differ). Schema 2; schema 1 had one string for both.
    pub controller: PerRole<String>,
    /// Scenario name.
    pub scenario: String,
    /// Ticks run per side (the larger count; all of them, also after a fault).
    pub ticks: u64,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Per direction, every profile segment actually in force, with its
    /// configured and achieved delay and loss. Schema 3; schemas 1 and 2 had
    /// `tm_s`, `ts_s`, `m2s_profile`, `s2m_profile` (the scenario's, not what
    /// ran).
    pub network: NetworkSummary,
    /// `max |e|`, `[em1, em2, es1, es2]` (rad).
    pub max_abs_err: Vec<f64>,
    /// `∫|e| dt`, same order (rad s).
    pub iae: Vec<f64>,
    /// `max |tau|`, `[taum1, taum2, taus1, taus2]` (N m).
    pub max_abs_tau: Vec<f64>,
    /// `q` at the end of the run, `[qm1, qm2, qs1, qs2]` (rad).
    pub final_q: Vec<f64>,
    /// Time after which every `|e|` stays below 0.02 rad (s); null if never.
    pub settle_time_s: Option<f64>,
    /// Theorem 2 for the pair, as the paper states it (null for the
    /// baselines, to which it does not apply, and for a mixed pair).
    pub theorem2: Option<Theorem2>,
    /// Theorem 2 for each side alone (MODEL §9, per side: that side's own
    /// `U`, gains and surface; its vectors are that side's joints); null for a
    /// side running a baseline.
    pub theorem2_per_side: PerRole<Option<Theorem2>>,
    /// The limits in force and what they did.
    pub safety: SafetySummary,
    /// What a reader should know about the run that is no fault: a wall the
    /// slave never touched. Omitted when empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// `teleop run` only: how the ticks were paced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock: Option<ClockMode>,
    /// `teleop run` only: the instance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    /// `teleop run` only: loop timing of `master`, `slave`, `channel`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<PerProcess<ProcessTiming>>,
    /// `teleop run` only: the channel per direction, `m2s` and `s2m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<PerDirection<DirectionStats>>,
    /// `teleop run` in real time: the runs of held ticks (MODEL §7 "Real time").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stalls: Option<crate::timeliness::StallReport>,
    /// A run across two hosts: the link, the clocks and each host's bridge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hosts: Option<HostsSummary>,
}

impl Summary {
    /// Builds the summary of a finished run.
    pub fn new(
        scenario: &Scenario,
        m: &RunMetrics<2>,
        safety: &PerRole<SafetyTally>,
        prediction: Option<&Prediction>,
        per_side: PerRole<Option<Prediction>>,
        network: NetworkSummary,
    ) -> Self {
        let all_reached = m.surface_reached();
        let theorem2 = prediction.map(|p| Theorem2::new(p, &all_reached));
        let half = all_reached.len() / 2;
        let theorem2_per_side = PerRole {
            master: per_side.master.as_ref().map(|p| Theorem2::new(p, &all_reached[..half])),
            slave: per_side.slave.as_ref().map(|p| Theorem2::new(p, &all_reached[half..])),
        };
        Self {
            schema_version: SUMMARY_SCHEMA_VERSION,
            outcome: RunOutcome::Completed,
            faults: Vec::new(),
            valid_until_s: scenario.duration_s,
            controller: PerRole {
                master: scenario.master.controller.kind.name().into(),
                slave: scenario.slave.controller.kind.name().into(),
            },
            scenario: scenario.name.clone(),
            ticks: safety.master.ticks.max(safety.slave.ticks).max(m.ticks()),
            rate_hz: scenario.timing.rate_hz,
            network,
            max_abs_err: m.max_abs_err(),
            iae: m.iae(),
            max_abs_tau: m.max_abs_tau(),
            final_q: m.final_q(),
            settle_time_s: m.settle_time_s(),
            theorem2,
            theorem2_per_side,
            safety: SafetySummary {
                max_torque_nm: scenario.safety.max_torque_nm,
                link_timeout_ms: scenario.safety.link_timeout_ms,
                resume_after_ms: scenario.safety.resume_after_ms,
                max_torque_rate_nm_per_s: scenario.safety.max_torque_rate_nm_per_s,
                on_fault: scenario.safety.on_fault,
                master: SideSafety::new(&safety.master, scenario.timing.rate_hz),
                slave: SideSafety::new(&safety.slave, scenario.timing.rate_hz),
                channel: None,
            },
            notes: Vec::new(),
            clock: None,
            instance: None,
            hosts: None,
            timing: None,
            channel: None,
            stalls: None,
            run_id: None,
        }
    }
}

/// Watches the slave's wall over a run: whether the joint ever touched it and
/// how far the joint went.
#[derive(Debug, Clone)]
pub struct WallWatch {
    /// `(joint index, position)` of the scenario's wall, if it has one.
    wall: Option<(usize, f64)>,
    touched: bool,
    max_q: f64,
}

impl WallWatch {
    /// A watch of `sc`'s wall (nothing to watch in free motion).
    pub fn new(sc: &Scenario) -> Self {
        let wall = match sc.environment {
            teleop_common::forces::Environment::Wall { joint, position_rad, .. } => {
                Some((joint, position_rad))
            }
            teleop_common::forces::Environment::Free => None,
        };
        Self { wall, touched: false, max_q: f64::NEG_INFINITY }
    }

    /// One tick of the slave.
    pub fn observe(&mut self, slave: &teleop_common::tick::TickRecord<2>) {
        if let Some((j, _)) = self.wall {
            self.touched |= slave.f_ext[j] != 0.0;
            if slave.q[j].is_finite() {
                self.max_q = self.max_q.max(slave.q[j]);
            }
        }
    }

    /// The note for a wall never touched.
    pub fn note(&self) -> Option<String> {
        let (j, at) = self.wall?;
        (!self.touched).then(|| {
            format!(
                "the wall at joint {}, {at} rad, was never touched: the joint reached at most {:.4} rad",
                j + 1,
                self.max_q
            )
        })
    }
}

impl Summary {
    /// The controllers in one word for tables: `nftsm`, or `dff/nftsm` (master/slave).
    pub fn controller_label(&self) -> String {
        if self.controller.master == self.controller.slave {
            self.controller.master.clone()
        } else {
            format!("{}/{}", self.controller.master, self.controller.slave)
        }
    }

    /// Records how a run ended. A run that did not complete has no settle time:
    /// its arms were not followed to the end.
    pub fn record_outcome(&mut self, outcome: RunOutcome, faults: Vec<Fault>, valid_until_s: f64) {
        self.outcome = outcome;
        self.faults = faults;
        self.valid_until_s = valid_until_s;
        if outcome != RunOutcome::Completed {
            self.settle_time_s = None;
        }
    }
}

/// The faults of the sides themselves: a side that caught a non-finite value
/// and entered `faulted` (MODEL §7a), and whether one of them is a divergence
/// (its own state went non-finite at a tick no `nan` drill of `faults` names).
pub fn side_faults(
    safety: &PerRole<SafetyTally>,
    faults: &teleop_common::scenario::FaultPlan,
    rate_hz: f64,
) -> (Vec<Fault>, bool) {
    let mut diverged = false;
    let list = safety
        .iter()
        .filter_map(|(role, t)| {
            let k = t.first_fault_tick()?;
            let quantity = t.events.iter().find_map(|e| match e.kind {
                teleop_common::safety::EventKind::NonFinite { quantity } => Some(quantity),
                _ => None,
            });
            let what = quantity.map_or("value", |q| q.name());
            let own = quantity == Some(teleop_common::safety::Quantity::State) && !faults.non_finite(role, k, rate_hz);
            diverged |= own;
            let t_s = k as f64 / rate_hz;
            Some(Fault {
                t_s: Some(t_s),
                process: Some(Process::from(role)),
                cause: if own {
                    format!(
                        "the {} side diverged: its {what} went non-finite at tick {k} (t = {t_s} s); it stopped there in its safe state",
                        role.name()
                    )
                } else {
                    format!("the {} side caught a non-finite {what} and entered its safe state for good", role.name())
                },
            })
        })
        .collect();
    (list, diverged)
}

/// A `teleop run` summary with its runtime sections filled in.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The whole summary.
    pub summary: Summary,
}

impl RunReport {
    /// Adds the runtime sections to a tracking summary.
    pub fn new(
        mut summary: Summary,
        clock: ClockMode,
        instance: &str,
        timing: PerProcess<ProcessTiming>,
        directions: PerDirection<DirectionStats>,
    ) -> Self {
        summary.clock = Some(clock);
        summary.instance = Some(instance.to_string());
        summary.timing = Some(timing);
        summary.channel = Some(directions);
        Self { summary }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timing::Quantiles;

    fn timing(ticks: u64, cpu: f64, allocs: u64) -> ProcessTiming {
        let q = |v: f64| Some(Quantiles { p50: v, p99: 2.0 * v, p999: 3.0 * v, max: 4.0 * v, count: ticks });
        ProcessTiming {
            ticks_run: Some(ticks),
            ticks_held: Some(3),
            samples_released: None,
            late_releases: None,
            wake_latency_us: q(10.0),
            release_latency_us: None,
            compute_us: q(1.0),
            end: crate::timing::LoopEnd {
                loop_allocations: Some(allocs),
                transport_allocations: Some(ticks),
                dropped_telemetry: Some(0),
                realtime: None,
                ended_in_order: true,
            },
            publish_failures: 0,
            cpu_percent: Some(cpu),
            log_truncated: false,
            timeliness: None,
        }
    }

    #[test]
    fn wide_values_of_the_comparison_table_never_run_into_each_other() {
        let sc = Scenario::paper();
        let m = RunMetrics::<2>::new(sc.timing.dt_s());
        let network = NetworkSummary {
            m2s: DirectionNetwork { segments: Vec::new() },
            s2m: DirectionNetwork { segments: Vec::new() },
            refused_swaps: Vec::new(),
        };
        let mut s = Summary::new(&sc, &m, &PerRole::default(), None, PerRole::default(), network);
        s.max_abs_err = vec![0.0751, 13.9947, 123.456, 0.5];
        s.iae = vec![1.0, 2.0, 99.9999, 1234.5];
        s.max_abs_tau = vec![10_000.0, 65.0, 1.0, 2.0];
        let table = comparison_table(&[s]);
        let row = table.lines().nth(2).expect("a row");
        let cells: Vec<&str> = row.split_whitespace().collect();
        // ctrl, 12 numbers, settle, Thm 2: every number its own word.
        assert_eq!(cells.len(), 15, "{row}");
        assert_eq!(&cells[1..3], ["0.0751", "13.9947"], "{row}");
        for c in &cells[1..13] {
            assert!(c.parse::<f64>().is_ok(), "{c:?} in {row}");
        }
        // The columns line up with the header's.
        assert_eq!(row.len(), table.lines().nth(1).expect("header").len(), "{table}");
    }

    #[test]
    fn every_value_of_the_run_table_sits_under_its_label() {
        let sc = Scenario::paper();
        let m = RunMetrics::<2>::new(sc.timing.dt_s());
        let network = NetworkSummary {
            m2s: DirectionNetwork { segments: Vec::new() },
            s2m: DirectionNetwork { segments: Vec::new() },
            refused_swaps: Vec::new(),
        };
        let mut summary = Summary::new(&sc, &m, &PerRole::default(), None, PerRole::default(), network);
        let mut channel = timing(0, 4.5, 7);
        (channel.ticks_run, channel.ticks_held, channel.samples_released, channel.late_releases) =
            (None, None, Some(11999), Some(26));
        summary.timing =
            Some(PerProcess { master: timing(6000, 2.5, 0), slave: timing(5999, 3.5, 0), channel });
        let table = runtime_table(&RunReport { summary });
        let lines: Vec<&str> = table.lines().collect();
        let header = lines[0];
        let labels = [
            "process",
            "ticks run",
            "held",
            "wake p50",
            "wake p99",
            "p99.9",
            "wake max",
            "compute p50",
            "compute p99",
            "cpu %",
            "allocs",
        ];
        let mut at = 0;
        for l in labels {
            at +=
                header[at..].find(l).unwrap_or_else(|| panic!("{l:?} missing or out of order in {header:?}"));
        }
        for (row, (name, ticks, cpu, allocs)) in
            lines[1..3].iter().zip([("master", "6000", "2.5", "0"), ("slave", "5999", "3.5", "0")])
        {
            assert_eq!(row.chars().count(), header.chars().count(), "{row:?} under {header:?}");
            let cells: Vec<&str> = row.split_whitespace().collect();
            assert_eq!(cells.len(), labels.len(), "{row:?}");
            assert_eq!((cells[0], cells[1], cells[2]), (name, ticks, "3"), "{row:?}");
            assert_eq!((cells[9], cells[10]), (cpu, allocs), "{row:?}");
            // compute p50 and p99 are the compute quantiles, not the wake ones.
            assert_eq!((cells[7], cells[8]), ("1.0", "2.0"), "{row:?}");
        }
        // The channel's counters are its own, named on its own line.
        assert!(lines[3].starts_with("channel  released 11999, late 26;"), "{}", lines[3]);
        assert!(lines[3].ends_with("allocs 7"), "{}", lines[3]);
    }
}
