//! The summary's text tables: the comparison of runs (one row a controller),
//! the runtime table of `teleop run`, and the timeliness, stall and safety
//! lines beside them.

use super::{RunOutcome, RunReport, Summary, Theorem2};
use crate::timeliness::StallReport;
use crate::timing::{ProcessTiming, Quantiles};

/// The table's Theorem 2 cell: the pair's `T`, or for a mixed pair each
/// side's (`n/a/12.3`, master/slave).
fn theorem2_cell(s: &Summary) -> String {
    let t = |p: &Option<Theorem2>| {
        p.as_ref().map_or_else(|| "n/a".into(), |p| format!("{:.3}", p.predicted_total_s))
    };
    match &s.theorem2 {
        Some(_) => t(&s.theorem2),
        None if s.theorem2_per_side.iter().any(|(_, p)| p.is_some()) => {
            format!("{}/{}", t(&s.theorem2_per_side.master), t(&s.theorem2_per_side.slave))
        }
        None => "n/a".into(),
    }
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or_else(|| "never".into(), |v| format!("{v:.prec$}"))
}

/// The comparison table of several runs, one row each.
pub fn comparison_table(rows: &[Summary]) -> String {
    // Every cell is right-aligned in its column with at least one space
    // before it, so that a wide value (13.9947, 1.2e4) never runs into its
    // neighbour.
    let cell = |x: f64, prec: usize, w: usize| -> String {
        let text = if x.is_finite() && x.abs() >= 10f64.powi((w as i32 - prec as i32 - 1).max(1)) {
            format!("{x:.prec$e}", prec = prec.min(2))
        } else {
            format!("{x:.prec$}")
        };
        format!(" {text:>w$}")
    };
    let (w4, w1) = (7, 6);
    let mut out = String::new();
    let group = |title: &str, w: usize| format!(" {title:>width$}", width = 4 * (w + 1) - 1);
    out.push_str(&format!(
        "{:<7}{}{}{} {:>8} {:>9}\n",
        "",
        group("max |e| (rad)", w4),
        group("IAE (rad s)", w4),
        group("max |tau| (N m)", w1),
        "settle",
        "Thm 2"
    ));
    let head = |names: [&str; 4], w: usize| names.iter().map(|n| format!(" {n:>w$}")).collect::<String>();
    out.push_str(&format!(
        "{:<7}{}{}{} {:>8} {:>9}\n",
        "ctrl",
        head(["em1", "em2", "es1", "es2"], w4),
        head(["em1", "em2", "es1", "es2"], w4),
        head(["tm1", "tm2", "ts1", "ts2"], w1),
        "(s)",
        "T (s)"
    ));
    for s in rows {
        let cells =
            |v: &[f64], prec: usize, w: usize| v.iter().map(|x| cell(*x, prec, w)).collect::<String>();
        out.push_str(&format!(
            "{:<7}{}{}{} {:>8} {:>9}\n",
            s.controller_label(),
            cells(&s.max_abs_err, 4, w4),
            cells(&s.iae, 4, w4),
            cells(&s.max_abs_tau, 1, w1),
            opt(s.settle_time_s, 3),
            theorem2_cell(s),
        ));
    }
    out
}

/// [`comparison_table`] as cells, for an HTML table: a header row, then one
/// row per run with the same numbers at the same precision.
pub fn comparison_cells(rows: &[Summary]) -> Vec<Vec<String>> {
    let mut head = vec!["controller".to_string()];
    for (what, unit) in [("max |e|", "rad"), ("IAE", "rad s")] {
        head.extend(["em1", "em2", "es1", "es2"].map(|n| format!("{what} {n} ({unit})")));
    }
    head.extend(["tm1", "tm2", "ts1", "ts2"].map(|n| format!("max |tau| {n} (N m)")));
    head.push("settle (s)".into());
    head.push("Thm 2 T (s)".into());
    let mut out = vec![head];
    for s in rows {
        let mut row = vec![s.controller_label()];
        row.extend(s.max_abs_err.iter().map(|v| format!("{v:.4}")));
        row.extend(s.iae.iter().map(|v| format!("{v:.4}")));
        row.extend(s.max_abs_tau.iter().map(|v| format!("{v:.1}")));
        row.push(opt(s.settle_time_s, 3));
        row.push(theorem2_cell(s));
        out.push(row);
    }
    out
}

fn q(x: &Option<Quantiles>, f: fn(&Quantiles) -> f64) -> String {
    x.as_ref().map_or_else(|| "-".into(), |v| format!("{:.1}", f(v)))
}

/// The short timing and channel table of `teleop run`.
pub fn runtime_table(r: &RunReport) -> String {
    let mut out = String::new();
    if let Some(t) = &r.summary.timing {
        out.push_str(&format!(
            "{:<8} {:>9} {:>6} {:>9} {:>9} {:>9} {:>9} {:>11} {:>11} {:>6} {:>6}\n",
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
            "allocs"
        ));
        let opt = |x: Option<u64>| x.map_or_else(|| "-".into(), |v| v.to_string());
        let cpu = |p: &ProcessTiming| p.cpu_percent.map_or_else(|| "-".into(), |c| format!("{c:.1}"));
        for (name, p) in [("master", &t.master), ("slave", &t.slave)] {
            out.push_str(&format!(
                "{:<8} {:>9} {:>6} {:>9} {:>9} {:>9} {:>9} {:>11} {:>11} {:>6} {:>6}\n",
                name,
                opt(p.ticks_run),
                opt(p.ticks_held),
                q(&p.wake_latency_us, |v| v.p50),
                q(&p.wake_latency_us, |v| v.p99),
                q(&p.wake_latency_us, |v| v.p999),
                q(&p.wake_latency_us, |v| v.max),
                q(&p.compute_us, |v| v.p50),
                q(&p.compute_us, |v| v.p99),
                cpu(p),
                opt(p.end.loop_allocations),
            ));
        }
        let c = &t.channel;
        out.push_str(&format!(
            "{:<8} released {}, late {}; release error p50 {} p99 {} p99.9 {} max {}; cpu {} %; allocs {}\n",
            "channel",
            opt(c.samples_released),
            opt(c.late_releases),
            q(&c.release_latency_us, |v| v.p50),
            q(&c.release_latency_us, |v| v.p99),
            q(&c.release_latency_us, |v| v.p999),
            q(&c.release_latency_us, |v| v.max),
            cpu(c),
            opt(c.end.loop_allocations),
        ));
        out.push_str("(µs; held: ticks skipped after missed deadlines; late: releases > 1 period past due; allocs: Teleop's own in the loop)\n");
        out.push_str(&timeliness_lines(&t.master, &t.slave));
    }
    if let Some(s) = &r.summary.stalls {
        out.push_str(&stall_lines(s));
    }
    if let Some(c) = &r.summary.channel {
        out.push_str(&format!(
            "{:<5} {:>7} {:>7} {:>8} {:>8} {:>6} {:>9} {:>8} {:>4} {:>5} {:>5} {:>9} {:>9}\n",
            "link",
            "in",
            "out",
            "seq gaps",
            "held",
            "lost",
            "prof. loss",
            "burst",
            "dup",
            "reord",
            "stale",
            "err p50",
            "err p99"
        ));
        for (direction, d) in c.iter() {
            out.push_str(&format!(
                "{:<5} {:>7} {:>7} {:>8} {:>8} {:>6} {:>9} {:>8} {:>4} {:>5} {:>5} {:>9} {:>9}\n",
                direction.name(),
                d.samples_in,
                d.samples_out,
                d.sequence_gaps,
                d.held_by_sender,
                d.lost_in_transport,
                format!("{} {:.2}%", d.lost_by_profile, 100.0 * d.loss_rate.unwrap_or(0.0)),
                d.mean_loss_burst.map_or_else(|| "-".into(), |b| format!("{b:.2}")),
                d.duplicated,
                d.reordered,
                d.stale_dropped_by_receiver,
                q(&d.delay_error_us, |v| v.p50),
                q(&d.delay_error_us, |v| v.p99),
            ));
        }
        out.push_str(
            "(seq gaps: sequence numbers that never reached the channel; held: of those, ticks the sender held; \
             lost: of those, lost in transport; prof. loss: dropped by the profile on purpose; err: release error, µs: release minus due less the release lead)\n",
        );
    }
    out.push_str(&r.summary.network.lines());
    out.push_str(&safety_lines(&r.summary));
    out
}

/// Each side's on-time line (MODEL §7 "Real time"), when known.
pub fn timeliness_lines(master: &ProcessTiming, slave: &ProcessTiming) -> String {
    let mut out = String::new();
    for (name, p) in [("master", master), ("slave", slave)] {
        let Some(t) = &p.timeliness else { continue };
        let l = &t.late_samples;
        out.push_str(&format!(
            "{name:<7} on time {:.4} ({} of {} ticks acted on the sample the virtual clock gives); late samples {}{}; early {}\n",
            t.on_time_fraction,
            t.on_time,
            t.ticks,
            l.count,
            if l.count > 0 {
                format!(" (mean {:.2}, max {} periods)", l.mean_periods, l.max_periods)
            } else {
                String::new()
            },
            t.early_ticks,
        ));
    }
    out
}

/// The stall episodes in a few lines: counts, a periodic pattern, the longest.
pub fn stall_lines(s: &StallReport) -> String {
    let mut out = format!(
        "stalls  {} episode(s) of held ticks, {} shared by both sides (held: master {}, slave {})\n",
        s.count, s.shared, s.held.master, s.held.slave
    );
    for p in &s.periodic {
        out.push_str(&if p.searched {
            format!(
                "stalls  PERIODIC: episodes recur every {:.1} ms, off the run's grids (at {:.1} ms of it; resultant {:.2}, p = {:.1e} over every period tried)\n",
                p.grid_ms, p.phase_ms, p.resultant, p.p_value
            )
        } else {
            format!(
                "stalls  PERIODIC: episodes gather at {:.1} ms of the run's {:.0} ms grid (resultant {:.2}, p = {:.1e})\n",
                p.phase_ms, p.grid_ms, p.resultant, p.p_value
            )
        });
    }
    let mut longest: Vec<&crate::timeliness::StallEpisode> = s.episodes.iter().collect();
    longest.sort_by(|a, b| b.length_ms.total_cmp(&a.length_ms));
    for e in longest.into_iter().take(5).filter(|e| e.length_ms > 0.0) {
        out.push_str(&format!(
            "stalls    at {:>9.3} s  {:>6.1} ms  {:<6}  phase {:>5.1} ms of 100 ms, {:>5.1} ms of 1 s\n",
            e.start_s, e.length_ms, e.sides, e.phase_100ms_ms, e.phase_1s_ms
        ));
    }
    out
}

/// Each side's state time line in one line, then the run's outcome.
pub fn safety_lines(s: &Summary) -> String {
    let mut out = String::new();
    for (name, side) in s.safety.sides().iter().map(|(r, side)| (r.name(), *side)) {
        out.push_str(&format!(
            "{name:<7} state  {}  (safe {:.3} s, detection max {})\n",
            side.timeline_line(),
            side.time_in_safe_state_s,
            side.max_detection_latency_ms.map_or_else(|| "-".into(), |ms| format!("{ms:.1} ms")),
        ));
        if let Some(ms) = side.max_plant_late_ms {
            out.push_str(&format!(
                "{name:<7} plant  {} tick(s) on an older state (its own late), the oldest {ms:.1} ms behind\n",
                side.plant_late_ticks
            ));
        }
    }
    if let Some(ch) = &s.safety.channel
        && !ch.is_empty()
    {
        let words: Vec<String> = ch.iter().map(|e| format!("{} {:.3}", e.kind, e.t_s)).collect();
        out.push_str(&format!("channel watch  {}\n", words.join(" · ")));
    }
    for n in &s.notes {
        out.push_str(&format!("note    {n}\n"));
    }
    let faults: Vec<String> = s.faults.iter().map(|f| f.cause.clone()).collect();
    out.push_str(&format!(
        "outcome {}{}\n",
        match s.outcome {
            RunOutcome::Completed => "completed",
            RunOutcome::Faulted => "faulted",
            RunOutcome::Interrupted => "interrupted",
            RunOutcome::Diverged => "diverged",
        },
        if faults.is_empty() { String::new() } else { format!(": {}", faults.join("; ")) }
    ));
    out
}
