//! A soak report on the terminal: its tables, the baseline's, the verdict;
//! and its files written (`soak.json` through the record, the plots and
//! `soak.html` through the drawing).

use std::path::Path;

use anyhow::Result;
use teleop_record::soak::tables::{baseline_tables, tables};
use teleop_record::soak::{SoakReport, SoakVerdict};

/// Writes `soak.json`, the plots (SVG and PNG) and `soak.html` into `out`.
pub fn write_outputs(out: &Path, report: &SoakReport) -> Result<()> {
    teleop_record::soak::write(out, report)?;
    teleop_viz::soak::draw(out, report)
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
pub(crate) fn print_verdict(v: &SoakVerdict) {
    if v.pass {
        crate::console::out(&format!(
            "verdict PASS: held ticks within {:.1} per million ({}) and nothing lost",
            v.max_missed_per_million, v.limit_from
        ));
    } else {
        crate::console::out(&format!("verdict FAIL: {}", v.reasons.join("; ")));
    }
}
