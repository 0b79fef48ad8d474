//! `summary.json`: the figures of one run (the model; its text tables are in
//! [`table`]).

pub mod network;
pub mod safety;
pub mod table;

pub use crate::hosts::HostsSummary;
pub use network::{AchievedLink, DirectionNetwork, NetworkSegment, NetworkSummary, RefusedSwap};
pub use safety::{
    EventKind, EventRecord, Fault, FaultCause, ModeSpan, RunOutcome, SafetySummary, SideSafety,
    UNRESUMED_EXIT, channel_watch, side_faults,
};
pub use table::{
    comparison_cells, comparison_table, runtime_table, safety_lines, stall_lines, timeliness_lines,
};

use serde::{Deserialize, Serialize};

use crate::timing::{DirectionStats, ProcessTiming};
use teleop_common::metrics::{RunMetrics, SURFACE_THRESHOLD, SafetyTally};
use teleop_common::scenario::{PlantLaunch, PlantSpec, Scenario};
use teleop_common::theorem::Prediction;
use teleop_common::vocab::{ClockMode, PerDirection, PerProcess, PerRole};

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

/// The peak `|e|` of each window of a run (every joint, both sides), and how
/// far any joint turned: what a sweep classifies a run by (MODEL §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorEnvelope {
    /// Each window's length (s).
    pub window_s: f64,
    /// Each window's peak `|e|` (rad), from `t = 0`; null where the error went
    /// non-finite.
    pub peak_abs_err_rad: Vec<Option<f64>>,
    /// The largest `|q|` of any joint (rad); null if one went non-finite.
    pub max_abs_q_rad: Option<f64>,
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
    /// Tick 0's wall-clock instant (ns since 1970 UTC; a simulation's: when
    /// it started). An MCAP's log times start here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_unix_ns: Option<u64>,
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
    /// The plant each side drove (`"built-in"`, `"external"` (started by the
    /// user) or `"mirror"` (the Rust mirror, started by Teleop), issue 27),
    /// written when some side's is outside (a run of the built-in plants
    /// leaves it out, as before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PerRole<String>>,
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
    /// The error's envelope over the run, which a sweep's outcome reads (MODEL
    /// §10). Absent in summaries written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub envelope: Option<ErrorEnvelope>,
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
            started_unix_ns: None,
            outcome: RunOutcome::Completed,
            faults: Vec::new(),
            valid_until_s: scenario.duration_s,
            controller: PerRole {
                master: scenario.master.controller.kind.name().into(),
                slave: scenario.slave.controller.kind.name().into(),
            },
            plant: {
                let name = |p: &PlantSpec| match p {
                    PlantSpec::BuiltIn => "built-in",
                    PlantSpec::External { launch: Some(PlantLaunch::Mirror), .. } => "mirror",
                    PlantSpec::External { launch: None, .. } => "external",
                };
                let (m, sl) = (&scenario.master.plant, &scenario.slave.plant);
                (*m != PlantSpec::BuiltIn || *sl != PlantSpec::BuiltIn)
                    .then(|| PerRole { master: name(m).into(), slave: name(sl).into() })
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
            envelope: Some(ErrorEnvelope {
                window_s: m.envelope().window_s(),
                peak_abs_err_rad: m.envelope().peaks().iter().map(|p| p.is_finite().then_some(*p)).collect(),
                max_abs_q_rad: Some(m.max_abs_q()).filter(|q| q.is_finite()),
            }),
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

#[cfg(test)]
impl Summary {
    /// The summary of the paper's scenario before any tick: no metrics, no
    /// segments. Tests set the fields they are about.
    pub(crate) fn empty_paper_run() -> Self {
        let sc = Scenario::paper();
        let m = RunMetrics::<2>::new(sc.timing.dt_s());
        let network = NetworkSummary {
            m2s: DirectionNetwork { segments: Vec::new() },
            s2m: DirectionNetwork { segments: Vec::new() },
            refused_swaps: Vec::new(),
        };
        Summary::new(&sc, &m, &PerRole::default(), None, PerRole::default(), network)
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
        let mut s = Summary::empty_paper_run();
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
        let mut summary = Summary::empty_paper_run();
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
