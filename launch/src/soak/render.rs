//! A soak report rendered: `soak.json`, the plots (SVG and PNG), `soak.html`
//! and the terminal's tables.

use std::path::Path;

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use teleop_common::vocab::Process;

use super::model::{Baseline, SoakReport};
use crate::plots::{LatencyHist, Plot, Reference, Series};

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// Writes `soak.json`, the plots (SVG and PNG) and `soak.html` into `out`.
pub fn write_outputs(out: &Path, report: &SoakReport) -> Result<()> {
    teleop_record::dir::write_atomic(
        &out.join(teleop_record::dir::SOAK),
        serde_json::to_string_pretty(report)? + "\n",
    )
    .context("writing soak.json")?;
    let cyclictest = match &report.baseline {
        Some(Baseline::Ran { cyclictest, .. }) => Some(cyclictest),
        _ => None,
    };
    let mut baseline_hist = Histogram::<u64>::new(3)?;
    if let Some(c) = cyclictest {
        for &(us, n) in &c.histogram_us {
            let _ = baseline_hist.record_n(us * 1000, n);
        }
    }
    let mut wake: Vec<LatencyHist<'_>> = report
        .sides
        .iter()
        .map(|(role, s)| LatencyHist {
            label: format!("{} wake latency", role.name()),
            hist: &s.wake_latency.hdr,
        })
        .collect();
    if cyclictest.is_some() {
        wake.push(LatencyHist {
            label: format!("cyclictest -t{} -d0 (all threads)", crate::baseline::THREADS),
            hist: &baseline_hist,
        });
    }
    let interval = report.interval_s;
    let x_label = if interval == 60.0 { "time (min)".to_string() } else { "time (s)".to_string() };
    let per = if interval == 60.0 { "minute".to_string() } else { format!("{interval:.0} s") };
    let TimeSeries { p99, misses, rss } = time_series(report);
    let references = cyclictest
        .map(|c| vec![Reference { label: format!("cyclictest p99 ({:.0} µs)", c.p99), y: c.p99 }])
        .unwrap_or_default();
    let title_rate = format!("{} Hz, {:.0} s", report.rate_hz, report.duration_s);
    let plots = [
        (
            "wake_latency",
            "Wake-up latency",
            Plot::Histogram {
                title: format!("Wake-up latency ({title_rate})"),
                x_label: "wake-up latency, wake-up − deadline (µs)".into(),
                series: wake,
            },
        ),
        (
            "delay_error",
            "Channel delay error (release − due)",
            Plot::Histogram {
                title: format!("Channel delay error, release − due ({title_rate})"),
                x_label: "delay error (µs)".into(),
                series: report
                    .directions
                    .iter()
                    .map(|(d, h)| LatencyHist { label: d.name().to_string(), hist: &h.delay_error.hdr })
                    .collect(),
            },
        ),
        (
            "p99",
            "p99 over time",
            Plot::Lines {
                title: format!("p99 per {per}"),
                x_label: x_label.clone(),
                y_label: "p99 (µs)".into(),
                log_y: true,
                series: p99,
                references,
            },
        ),
        (
            "misses",
            "Missed deadlines over time",
            Plot::Lines {
                title: format!("Missed deadlines per {per}"),
                x_label: x_label.clone(),
                y_label: "missed ticks".into(),
                log_y: false,
                series: misses,
                references: vec![],
            },
        ),
        (
            "rss",
            "Resident memory over time",
            Plot::Lines {
                title: "Resident set size (sampled every second)".into(),
                x_label,
                y_label: "RSS (MiB)".into(),
                log_y: false,
                series: rss,
                references: vec![],
            },
        ),
    ];
    for (stem, _, plot) in &plots {
        crate::plots::save(out, stem, plot)?;
    }
    let pictures: Vec<(&str, &str)> = plots.iter().map(|(stem, caption, _)| (*stem, *caption)).collect();
    std::fs::write(
        out.join(teleop_record::dir::SOAK_PAGE),
        crate::plots::html(&html_title(report), &tables(report), &pictures),
    )
    .context("writing soak.html")?;
    Ok(())
}

/// The per-interval and per-second series of the line plots.
struct TimeSeries {
    p99: Vec<Series>,
    misses: Vec<Series>,
    rss: Vec<Series>,
}

/// The series of a report, in minutes from ten minutes up, else in seconds.
fn time_series(report: &SoakReport) -> TimeSeries {
    let interval = report.interval_s;
    let x_of = |t_s: f64| if interval == 60.0 { t_s / 60.0 } else { t_s };
    let mut p99 = Vec::new();
    let mut misses = Vec::new();
    for (role, s) in report.sides.iter() {
        let name = role.name();
        p99.push(Series {
            label: format!("{name} wake latency"),
            points: s.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.p99_us)).collect(),
        });
        misses.push(Series {
            label: name.to_string(),
            points: s.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.missed as f64)).collect(),
        });
    }
    for (direction, d) in report.directions.iter() {
        let name = direction.name();
        p99.push(Series {
            label: format!("{name} delay error"),
            points: d.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.p99_us)).collect(),
        });
    }
    let mut rss = Vec::new();
    for (name, r) in report
        .sides
        .iter()
        .map(|(r, s)| (r.name(), &s.process.resources))
        .chain([(Process::Channel.name(), &report.channel.process.resources)])
    {
        rss.push(Series {
            label: name.to_string(),
            points: r.samples.iter().map(|s| (x_of(s.0), s.1 as f64 / 1024.0)).collect(),
        });
    }
    TimeSeries { p99, misses, rss }
}

fn html_title(r: &SoakReport) -> String {
    format!("Teleop soak: {} at {} Hz for {:.0} s", r.instance, r.rate_hz, r.duration_s)
}

/// The tables of `soak.html` (and the figures the terminal shows).
fn tables(r: &SoakReport) -> Vec<(String, Vec<Vec<String>>)> {
    let mut loops = vec![
        [
            "process",
            "ticks",
            "missed",
            "per million",
            "wake p50 µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "RSS Δ KiB",
            "allocs",
            "settings",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for (role, s) in r.sides.iter() {
        let q = s.wake_latency.quantiles.as_ref();
        loops.push(vec![
            role.name().to_string(),
            s.ticks.to_string(),
            s.missed_ticks.to_string(),
            format!("{:.1}", s.missed_per_million),
            fmt_opt(q.map(|q| q.p50), 1),
            fmt_opt(q.map(|q| q.p99), 1),
            fmt_opt(q.map(|q| q.p999), 1),
            fmt_opt(q.map(|q| q.max), 1),
            s.process.resources.rss_growth_kib.map_or_else(|| "-".into(), |g| g.to_string()),
            s.process.end.loop_allocations.map_or_else(|| "-".into(), |a| a.to_string()),
            s.process.end.realtime.clone().unwrap_or_default(),
        ]);
    }
    let c = &r.channel;
    loops.push(vec![
        Process::Channel.name().into(),
        c.released.to_string(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        c.process.resources.rss_growth_kib.map_or_else(|| "-".into(), |g| g.to_string()),
        c.process.end.loop_allocations.map_or_else(|| "-".into(), |a| a.to_string()),
        c.process.end.realtime.clone().unwrap_or_default(),
    ]);
    let mut dirs = vec![
        ["direction", "in", "out", "lost", "duplicated", "error p50 µs", "p99 µs", "p99.9 µs", "max µs"]
            .map(String::from)
            .to_vec(),
    ];
    for (direction, d) in r.directions.iter() {
        let q = d.delay_error.quantiles.as_ref();
        dirs.push(vec![
            direction.name().to_string(),
            d.samples_in.to_string(),
            d.samples_out.to_string(),
            d.lost.to_string(),
            d.duplicated.to_string(),
            fmt_opt(q.map(|q| q.p50), 1),
            fmt_opt(q.map(|q| q.p99), 1),
            fmt_opt(q.map(|q| q.p999), 1),
            fmt_opt(q.map(|q| q.max), 1),
        ]);
    }
    let mut worst = vec![
        ["side", "deadline (s)", "late µs", "missed", "other side µs", "channel error µs", "shared"]
            .map(String::from)
            .to_vec(),
    ];
    for (role, s) in r.sides.iter() {
        for w in &s.worst_wake_ups {
            worst.push(vec![
                role.name().to_string(),
                format!("{:.3}", w.t_s),
                format!("{:.0}", w.latency_us),
                w.missed.to_string(),
                format!("{:.0}", w.other_side_us),
                format!("{:.0}", w.channel_error_us),
                if w.shared { "yes".into() } else { "no".into() },
            ]);
        }
    }
    let mut out = vec![
        ("Loops".to_string(), loops),
        ("Channel directions".to_string(), dirs),
        (
            "Worst wake-ups (shared: the other side or the channel was at least half as late at the same moment)"
                .to_string(),
            worst,
        ),
    ];
    out.extend(baseline_tables(r));
    out
}

/// The baseline's tables: cyclictest's percentiles beside the sides', and the
/// stall episodes beside cyclictest's late ones (none without `--baseline`).
fn baseline_tables(r: &SoakReport) -> Vec<(String, Vec<Vec<String>>)> {
    let mut out = Vec::new();
    match &r.baseline {
        Some(Baseline::Ran { cyclictest, ratios }) => {
            let mut rows = vec![
                ["", "p50", "p99", "p99.9", "max", "periods late per million"].map(String::from).to_vec(),
            ];
            rows.push(vec![
                "cyclictest (µs)".into(),
                format!("{:.0}", cyclictest.p50),
                format!("{:.0}", cyclictest.p99),
                format!("{:.0}", cyclictest.p999),
                format!("{:.0}", cyclictest.max),
                format!("{:.1}", cyclictest.late_by_a_period_per_million),
            ]);
            for (side, q) in ratios.iter() {
                let missed = Some(r.sides[side].missed_per_million);
                rows.push(vec![
                    format!("{} / cyclictest", side.name()),
                    fmt_opt(q.p50, 2),
                    fmt_opt(q.p99, 2),
                    fmt_opt(q.p999, 2),
                    fmt_opt(q.max, 2),
                    fmt_opt(missed.map(|m| m / cyclictest.late_by_a_period_per_million.max(1e-9)), 2),
                ]);
            }
            out.push((format!("Baseline: {}", cyclictest.command), rows));
            if let Some(e) = cyclictest.late_episodes {
                let mut rows = vec![["", "episodes", "together"].map(String::from).to_vec()];
                let s = &r.stalls;
                rows.push(vec![
                    "Teleop (held ticks; together: both sides)".into(),
                    s.count.to_string(),
                    s.shared.to_string(),
                ]);
                rows.push(vec![
                    "cyclictest (a period late; together: 2+ threads)".into(),
                    e.count.to_string(),
                    e.together.to_string(),
                ]);
                out.push(("Stall episodes beside cyclictest's".into(), rows));
            }
        }
        Some(Baseline::Skipped { skipped }) => {
            out.push(("Baseline skipped".into(), vec![vec![skipped.clone()]]))
        }
        None => {}
    }
    out
}

pub(crate) fn print_tables(r: &SoakReport) {
    if r.stopped_early {
        crate::console::out(&format!(
            "soak of {} s at {} Hz, STOPPED EARLY after {:.3} s (interrupted, or a side ended): the figures \
             cover what ran",
            r.duration_s, r.rate_hz, r.ran_s
        ));
    } else {
        crate::console::out(&format!("soak of {} s at {} Hz", r.duration_s, r.rate_hz));
    }
    for (caption, rows) in tables(r) {
        print_table(&caption, &rows);
    }
    if let Some(t) = &r.timeliness {
        for (name, t) in [("master", &t.master), ("slave", &t.slave)] {
            let l = &t.late_samples;
            crate::console::out(&format!(
                "{name:<7} on time {:.4} ({} of {} ticks acted on the sample the virtual clock gives); late samples {} (max {} periods); early {}",
                t.on_time_fraction, t.on_time, t.ticks, l.count, l.max_periods, t.early_ticks
            ));
        }
    }
    crate::console::out(teleop_record::summary::stall_lines(&r.stalls).trim_end());
    if let Some(h) = &r.host {
        crate::console::out(&format!(
            "host    {} ({} cores), kernel {}; load {:.2} before, {:.2} after; busy beside it: {}",
            h.cpu_model,
            h.cores,
            h.kernel,
            h.load_before[0],
            h.load_after[0],
            if h.busy_processes.is_empty() {
                "none".to_string()
            } else {
                h.busy_processes
                    .iter()
                    .take(5)
                    .map(|p| format!("{} {:.0}%", p.name, p.cpu_percent))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ));
    }
}

/// One table: its caption and its rows, columns aligned.
fn print_table(caption: &str, rows: &[Vec<String>]) {
    crate::console::out(caption);
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    // The settings column (last of the loops table) is left-aligned and unpadded.
    let widths: Vec<usize> = (0..columns)
        .map(|c| rows.iter().filter_map(|row| row.get(c)).map(|s| s.chars().count()).max().unwrap_or(0))
        .collect();
    for row in rows {
        let mut line = String::new();
        for (c, cell) in row.iter().enumerate() {
            if c == 0 || caption == "Loops" && c + 1 == columns {
                line.push_str(&format!("{cell:<w$}  ", w = if c == 0 { widths[c] } else { 0 }));
            } else {
                line.push_str(&format!("{cell:>w$}  ", w = widths[c]));
            }
        }
        crate::console::out(&format!("  {}", line.trim_end()));
    }
}

/// The baseline's tables alone, printed once cyclictest has run.
pub(crate) fn print_baseline(r: &SoakReport) {
    for (caption, rows) in baseline_tables(r) {
        print_table(&caption, &rows);
    }
}

/// The verdict line.
pub(crate) fn print_verdict(v: &super::model::SoakVerdict) {
    if v.pass {
        crate::console::out(&format!(
            "verdict PASS: held ticks within {:.1} per million ({}) and nothing lost",
            v.max_missed_per_million, v.limit_from
        ));
    } else {
        crate::console::out(&format!("verdict FAIL: {}", v.reasons.join("; ")));
    }
}
