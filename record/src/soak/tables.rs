//! A soak report's tables: those of `soak.html`, which the terminal prints too.

use teleop_common::vocab::Process;

use super::{Baseline, SoakReport};

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// The tables of `soak.html` (and the figures the terminal shows).
pub fn tables(r: &SoakReport) -> Vec<(String, Vec<Vec<String>>)> {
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
pub fn baseline_tables(r: &SoakReport) -> Vec<(String, Vec<Vec<String>>)> {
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
