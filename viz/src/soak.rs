//! A soak report drawn: its plots (SVG and PNG) and `soak.html`.

use std::path::Path;

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use teleop_common::vocab::Process;
use teleop_record::dir::SOAK_PAGE;
use teleop_record::soak::{Baseline, SoakReport};

use crate::plots::{LatencyHist, Plot, Reference, Series};

/// Draws a soak's plots (SVG and PNG) and writes `soak.html` into `out`.
pub fn draw(out: &Path, report: &SoakReport) -> Result<()> {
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
            label: format!("cyclictest -t{} -d0 (all threads)", teleop_record::soak::cyclictest::THREADS),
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
        out.join(SOAK_PAGE),
        crate::plots::html(&html_title(report), &teleop_record::soak::tables::tables(report), &pictures),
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
