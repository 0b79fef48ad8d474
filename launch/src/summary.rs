//! `summary.json`: the figures of one run, and the comparison table.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::cli::RunArgs;
use crate::logs::{DirectionStats, ProcessTiming};
use teleop_common::metrics::{RunMetrics, SURFACE_THRESHOLD};
use teleop_common::scenario::Scenario;
use teleop_common::theorem::Prediction;

/// Theorem 2's prediction beside what the run measured (MODEL §9).
#[derive(Debug, Clone, Serialize)]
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
    pub note: &'static str,
}

/// The contents of `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Controller kind on both sides.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Ticks run per side.
    pub ticks: u64,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// `T_m` (s).
    pub tm_s: f64,
    /// `T_s` (s).
    pub ts_s: f64,
    /// The delay profile master → slave (`constant` when it is `tm_s`).
    pub m2s_profile: String,
    /// The delay profile slave → master.
    pub s2m_profile: String,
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
    /// Theorem 2 (null for the baselines, to which it does not apply).
    pub theorem2: Option<Theorem2>,
    /// `teleop run` only: `realtime` or `virtual`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock: Option<String>,
    /// `teleop run` only: the instance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    /// `teleop run` only: loop timing of `master`, `slave`, `channel`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<BTreeMap<String, ProcessTiming>>,
    /// `teleop run` only: the channel per direction, `m2s` and `s2m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channel: Option<BTreeMap<String, DirectionStats>>,
}

impl Summary {
    /// Builds the summary of a finished run.
    pub fn new(
        scenario: &Scenario,
        controller: &str,
        m: &RunMetrics<2>,
        prediction: Option<&Prediction>,
    ) -> Self {
        let theorem2 = prediction.map(|p| {
            let reached = m.surface_reached();
            Theorem2 {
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
                note: "Theorem 2 bounds the convergence time of the continuous-time, free-motion system; \
                       settle_time_s is what this discrete, delayed, disturbed run measured. They are not the same quantity.",
            }
        });
        Self {
            controller: controller.into(),
            scenario: scenario.name.clone(),
            ticks: m.ticks(),
            rate_hz: scenario.timing.rate_hz,
            tm_s: scenario.network.tm_s,
            ts_s: scenario.network.ts_s,
            m2s_profile: scenario.network.m2s_profile().name,
            s2m_profile: scenario.network.s2m_profile().name,
            max_abs_err: m.max_abs_err(),
            iae: m.iae(),
            max_abs_tau: m.max_abs_tau(),
            final_q: m.final_q(),
            settle_time_s: m.settle_time_s(),
            theorem2,
            clock: None,
            instance: None,
            timing: None,
            channel: None,
        }
    }
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or_else(|| "never".into(), |v| format!("{v:.prec$}"))
}

/// The comparison table of several runs, one row each.
pub fn comparison_table(rows: &[Summary]) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{:<7} {:>29} {:>29} {:>27} {:>8} {:>9}\n",
        "", "max |e| (rad)", "IAE (rad s)", "max |tau| (N m)", "settle", "Thm 2"
    ));
    out.push_str(&format!(
        "{:<7} {:>7}{:>7}{:>7}{:>8} {:>7}{:>7}{:>7}{:>8} {:>7}{:>7}{:>7}{:>6} {:>8} {:>9}\n",
        "ctrl",
        "em1",
        "em2",
        "es1",
        "es2",
        "em1",
        "em2",
        "es1",
        "es2",
        "tm1",
        "tm2",
        "ts1",
        "ts2",
        "(s)",
        "T (s)"
    ));
    for s in rows {
        let e = &s.max_abs_err;
        let i = &s.iae;
        let t = &s.max_abs_tau;
        out.push_str(&format!(
            "{:<7} {:>7.4}{:>7.4}{:>7.4}{:>8.4} {:>7.4}{:>7.4}{:>7.4}{:>8.4} {:>7.1}{:>7.1}{:>7.1}{:>6.1} {:>8} {:>9}\n",
            s.controller,
            e[0], e[1], e[2], e[3],
            i[0], i[1], i[2], i[3],
            t[0], t[1], t[2], t[3],
            opt(s.settle_time_s, 3),
            s.theorem2.as_ref().map_or_else(|| "n/a".into(), |p| format!("{:.3}", p.predicted_total_s)),
        ));
    }
    out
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
        args: &RunArgs,
        master: ProcessTiming,
        slave: ProcessTiming,
        channel: ProcessTiming,
        directions: BTreeMap<String, DirectionStats>,
    ) -> Self {
        summary.clock = Some(args.clock.name().into());
        summary.instance = Some(args.instance.clone());
        summary.timing = Some(BTreeMap::from([
            ("master".to_string(), master),
            ("slave".to_string(), slave),
            ("channel".to_string(), channel),
        ]));
        summary.channel = Some(directions);
        Self { summary }
    }
}

fn q(x: &Option<crate::logs::Quantiles>, f: fn(&crate::logs::Quantiles) -> f64) -> String {
    x.as_ref().map_or_else(|| "-".into(), |v| format!("{:.1}", f(v)))
}

/// The short timing and channel table of `teleop run`.
pub fn runtime_table(r: &RunReport) -> String {
    let mut out = String::new();
    if let Some(t) = &r.summary.timing {
        out.push_str(&format!(
            "{:<8} {:>7} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>6}\n",
            "process",
            "ticks",
            "missed",
            "wake p50",
            "wake p99",
            "p99.9",
            "wake max",
            "cpu p50",
            "cpu p99",
            "allocs"
        ));
        for (name, p) in t {
            out.push_str(&format!(
                "{:<8} {:>7} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>6} {:>6}\n",
                name,
                p.ticks,
                p.missed_deadlines,
                q(&p.wake_latency_us, |v| v.p50),
                q(&p.wake_latency_us, |v| v.p99),
                q(&p.wake_latency_us, |v| v.p999),
                q(&p.wake_latency_us, |v| v.max),
                q(&p.compute_us, |v| v.p50),
                q(&p.compute_us, |v| v.p99),
                p.cpu_percent.map_or_else(|| "-".into(), |c| format!("{c:.1}")),
                p.loop_allocations.map_or_else(|| "-".into(), |a| a.to_string()),
            ));
        }
        out.push_str("(µs; channel wake = release minus due time)\n");
    }
    if let Some(c) = &r.summary.channel {
        out.push_str(&format!(
            "{:<5} {:<14} {:>7} {:>7} {:>5} {:>5} {:>13} {:>8} {:>4} {:>5} {:>5} {:>9} {:>9}\n",
            "link",
            "profile",
            "in",
            "out",
            "gaps",
            "lost",
            "loss% (cfg)",
            "burst",
            "dup",
            "reord",
            "stale",
            "err p50",
            "err p99"
        ));
        for (name, d) in c {
            out.push_str(&format!(
                "{:<5} {:<14} {:>7} {:>7} {:>5} {:>5} {:>13} {:>8} {:>4} {:>5} {:>5} {:>9} {:>9}\n",
                name,
                d.profile,
                d.samples_in,
                d.samples_out,
                d.sequence_gaps,
                d.lost,
                format!("{:.2} ({:.2})", 100.0 * d.loss_rate.unwrap_or(0.0), 100.0 * d.configured_loss_rate),
                d.mean_loss_burst.map_or_else(|| "-".into(), |b| format!("{b:.2}")),
                d.duplicated,
                d.reordered,
                d.stale_dropped_by_receiver,
                q(&d.delay_error_us, |v| v.p50),
                q(&d.delay_error_us, |v| v.p99),
            ));
            if d.segments.len() > 1 {
                for s in &d.segments {
                    out.push_str(&format!(
                        "      from seq {:<8} {:<14} out {:>7}  delay p50 {:>9} ms  err p99 {:>9} µs\n",
                        s.from_seq,
                        s.profile,
                        s.samples_out,
                        q(&s.achieved_delay_ms, |v| v.p50),
                        q(&s.delay_error_us, |v| v.p99),
                    ));
                }
            }
        }
        out.push_str("(gaps: sequence numbers the sender never published (held ticks); lost: gaps not explained by that; loss%: dropped by the profile; err: release minus due, µs)\n");
    }
    out
}
