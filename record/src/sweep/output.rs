//! A sweep's tables: `sweep.csv` (one row a point), `sweep.json`, the
//! metrics of a point and the ranking of the controllers (the figures and
//! `sweep.html`: `teleop_viz::sweep`).

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::spec::Spec;
use super::{PointOutcome, PointResult};

/// The version of `sweep.json`'s layout.
pub const SWEEP_SCHEMA_VERSION: u32 = 1;

/// A metric of a point, by name.
#[derive(Debug)]
pub struct Metric {
    /// Its column in `sweep.csv` and its file stem.
    pub key: &'static str,
    /// Axis label.
    pub label: &'static str,
    /// Its value at a point (`None`: not defined there, e.g. no settle time).
    pub of: fn(&PointResult) -> Option<f64>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The metrics the figures show.
pub const METRICS: [Metric; 4] = [
    Metric { key: "iae_total", label: "IAE, all joints (rad s)", of: |r| finite(r.iae_total()) },
    Metric { key: "max_err", label: "max |e| (rad)", of: |r| finite(r.max_err()) },
    Metric { key: "settle_time_s", label: "settle time (s)", of: |r| r.settle_time_s },
    Metric { key: "max_tau", label: "max |tau| (N m)", of: |r| finite(r.max_tau()) },
];

fn num(x: Option<f64>) -> String {
    x.map_or_else(String::new, |v| v.to_string())
}

/// `sweep.csv`'s header.
pub fn csv_header(spec: &Spec) -> Vec<String> {
    let mut h = vec!["index".to_string(), "controller".to_string()];
    h.extend(spec.axes.iter().map(|a| a.path.clone()));
    h.push("outcome".into());
    h.push("settle_time_s".into());
    for q in ["iae", "max_abs_err"] {
        for j in ["em1", "em2", "es1", "es2"] {
            h.push(format!("{q}_{j}"));
        }
    }
    h.push("iae_total".into());
    h.push("max_err".into());
    for j in ["taum1", "taum2", "taus1", "taus2"] {
        h.push(format!("max_abs_tau_{j}"));
    }
    h.extend(["max_tau", "theorem2_s", "link_losses", "time_in_safe_state_s"].map(String::from));
    h
}

/// One row of `sweep.csv`.
pub fn csv_row(r: &PointResult) -> Vec<String> {
    let mut row = vec![r.index.to_string(), r.controller.clone()];
    // A string value keeps no TOML quotes in the CSV.
    row.extend(r.values.iter().map(|v| v.trim_matches('"').to_string()));
    row.push(r.outcome.name().to_string());
    row.push(num(r.settle_time_s));
    row.extend(r.iae.iter().chain(&r.max_abs_err).map(|v| v.to_string()));
    row.push(r.iae_total().to_string());
    row.push(r.max_err().to_string());
    row.extend(r.max_abs_tau.iter().map(|v| v.to_string()));
    row.push(r.max_tau().to_string());
    row.push(num(r.theorem2_s));
    row.push(r.link_losses.to_string());
    row.push(r.time_in_safe_state_s.to_string());
    row
}

#[derive(Serialize)]
struct SweepJson<'a> {
    schema_version: u32,
    spec: &'a str,
    mode: super::spec::Mode,
    axes: Vec<AxisJson>,
    controllers: Vec<String>,
    shard: Option<String>,
    points: &'a [PointResult],
}

#[derive(Serialize)]
struct AxisJson {
    path: String,
    values: Vec<String>,
}

/// One controller's figures in the ranking.
#[derive(Debug, Clone)]
pub struct Rank {
    /// The controller.
    pub controller: String,
    /// Points run.
    pub points: usize,
    /// Of those, settled, unsettled, diverged, faulted.
    pub outcomes: [usize; 4],
    /// Median IAE over its points.
    pub median_iae: Option<f64>,
    /// Median max |e|.
    pub median_max_err: Option<f64>,
    /// Median settle time over its settled points.
    pub median_settle_s: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 })
}

/// The ranking: most points settled first, then the lower median IAE.
pub fn ranking(results: &[PointResult]) -> Vec<Rank> {
    let mut names: Vec<String> = results.iter().map(|r| r.controller.clone()).collect();
    names.dedup();
    names.sort();
    names.dedup();
    let mut ranks: Vec<Rank> = names
        .into_iter()
        .map(|c| {
            let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == c).collect();
            let count = |o: PointOutcome| mine.iter().filter(|r| r.outcome == o).count();
            Rank {
                points: mine.len(),
                outcomes: [
                    count(PointOutcome::Settled),
                    count(PointOutcome::Unsettled),
                    count(PointOutcome::Diverged),
                    count(PointOutcome::Faulted),
                ],
                median_iae: median(mine.iter().filter_map(|r| finite(r.iae_total())).collect()),
                median_max_err: median(mine.iter().filter_map(|r| finite(r.max_err())).collect()),
                median_settle_s: median(mine.iter().filter_map(|r| r.settle_time_s).collect()),
                controller: c,
            }
        })
        .collect();
    ranks.sort_by(|a, b| {
        b.outcomes[0]
            .cmp(&a.outcomes[0])
            .then(a.median_iae.unwrap_or(f64::INFINITY).total_cmp(&b.median_iae.unwrap_or(f64::INFINITY)))
    });
    ranks
}

pub fn ranking_rows(results: &[PointResult]) -> Vec<Vec<String>> {
    let f = |x: Option<f64>| x.map_or_else(|| "-".into(), |v| format!("{v:.4}"));
    let mut rows = vec![
        [
            "rank",
            "controller",
            "points",
            "settled",
            "unsettled",
            "diverged",
            "faulted",
            "median IAE",
            "median max |e|",
            "median settle (s)",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for (i, r) in ranking(results).iter().enumerate() {
        rows.push(vec![
            (i + 1).to_string(),
            r.controller.clone(),
            r.points.to_string(),
            r.outcomes[0].to_string(),
            r.outcomes[1].to_string(),
            r.outcomes[2].to_string(),
            r.outcomes[3].to_string(),
            f(r.median_iae),
            f(r.median_max_err),
            f(r.median_settle_s),
        ]);
    }
    rows
}

/// The ranking as printed.
pub fn ranking_text(_spec: &Spec, results: &[PointResult]) -> String {
    let rows = ranking_rows(results);
    let widths: Vec<usize> =
        (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    rows.iter()
        .map(|r| r.iter().zip(&widths).map(|(c, w)| format!("{c:>w$}")).collect::<Vec<_>>().join("  "))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Writes `sweep.csv` and `sweep.json` into `out`.
pub fn write_tables(
    out: &Path,
    spec: &Spec,
    results: &[PointResult],
    shard: Option<(usize, usize)>,
) -> Result<()> {
    let path = out.join(crate::dir::SWEEP_CSV);
    let mut w = csv::Writer::from_path(&path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(csv_header(spec))?;
    for r in results {
        w.write_record(csv_row(r))?;
    }
    w.flush().with_context(|| format!("writing {}", path.display()))?;
    let json = SweepJson {
        schema_version: SWEEP_SCHEMA_VERSION,
        spec: &spec.text,
        mode: spec.mode,
        axes: spec
            .axes
            .iter()
            .map(|a| AxisJson {
                path: a.path.clone(),
                values: a.values.iter().map(|v| v.to_string()).collect(),
            })
            .collect(),
        controllers: spec
            .controllers
            .iter()
            .map(|c| c.map_or("scenario", |k| k.name()).to_string())
            .collect(),
        shard: shard.map(|(i, n)| format!("{i}/{n}")),
        points: results,
    };
    let path = out.join(crate::dir::SWEEP_JSON);
    std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
