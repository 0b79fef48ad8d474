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
    Metric { key: "settle_time_s", label: "settle time (s), settled points", of: |r| r.settled_at() },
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
    h.push("decay_rate_per_s".into());
    h.push("predicted_settle_s".into());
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
    row.push(num(r.decay_rate_per_s));
    row.push(num(r.predicted_settle_s));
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

/// One controller's figures in the ranking, over all its points.
#[derive(Debug, Clone)]
pub struct Rank {
    /// The controller.
    pub controller: String,
    /// Points run.
    pub points: usize,
    /// Of those, how many of each [`PointOutcome::ALL`], in that order.
    pub outcomes: [usize; 7],
    /// The share of its points inside the stable region (settled or
    /// converging): the region's area, the grid's cells being equal.
    pub stable_share: f64,
    /// Median settle time over every point, a point that is not `settled`
    /// ([`PointResult::settled_at`]) counting as never (`None`: half or more never settled).
    pub median_settle_s: Option<f64>,
    /// Median IAE over every point (a non-finite one counting as infinite).
    pub median_iae: Option<f64>,
    /// Median max |e| over every point (likewise).
    pub median_max_err: Option<f64>,
}

/// The median of `v`, infinite values included (`None` when it is one).
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let m = if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 };
    m.is_finite().then_some(m)
}

fn or_infinite(x: f64) -> f64 {
    if x.is_finite() { x } else { f64::INFINITY }
}

/// The controllers, in order of first appearance made unique and sorted.
fn controllers(results: &[PointResult]) -> Vec<String> {
    let mut names: Vec<String> = results.iter().map(|r| r.controller.clone()).collect();
    names.sort();
    names.dedup();
    names
}

/// The ranking, over every point of each controller (never the survivors
/// only): the largest stable region first, then the lower median settle time
/// (a point that never settled counting as never), then the lower median IAE.
pub fn ranking(results: &[PointResult]) -> Vec<Rank> {
    let mut ranks: Vec<Rank> = controllers(results)
        .into_iter()
        .map(|c| {
            let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == c).collect();
            let outcomes = PointOutcome::ALL.map(|o| mine.iter().filter(|r| r.outcome == o).count());
            let stable = mine.iter().filter(|r| r.outcome.is_stable()).count();
            Rank {
                points: mine.len(),
                outcomes,
                stable_share: stable as f64 / mine.len().max(1) as f64,
                median_settle_s: median(
                    mine.iter().map(|r| r.settled_at().unwrap_or(f64::INFINITY)).collect(),
                ),
                median_iae: median(mine.iter().map(|r| or_infinite(r.iae_total())).collect()),
                median_max_err: median(mine.iter().map(|r| or_infinite(r.max_err())).collect()),
                controller: c,
            }
        })
        .collect();
    let key = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
    ranks.sort_by(|a, b| {
        b.stable_share
            .total_cmp(&a.stable_share)
            .then(key(a.median_settle_s).total_cmp(&key(b.median_settle_s)))
            .then(key(a.median_iae).total_cmp(&key(b.median_iae)))
    });
    ranks
}

/// The ranking's rows (the first the header), as printed and on the page.
pub fn ranking_rows(results: &[PointResult]) -> Vec<Vec<String>> {
    let f = |x: Option<f64>| x.map_or_else(|| "never".into(), |v| format!("{v:.4}"));
    let mut head: Vec<String> = ["rank", "controller", "points", "stable %"].map(String::from).to_vec();
    head.extend(PointOutcome::ALL.map(|o| o.name().to_string()));
    head.extend(
        ["median settle (s), unsettled = never", "median IAE (rad s)", "median max |e| (rad)"]
            .map(String::from),
    );
    let mut rows = vec![head];
    for (i, r) in ranking(results).iter().enumerate() {
        let mut row = vec![
            (i + 1).to_string(),
            r.controller.clone(),
            r.points.to_string(),
            format!("{:.1}", r.stable_share * 100.0),
        ];
        row.extend(r.outcomes.iter().map(usize::to_string));
        row.push(f(r.median_settle_s));
        row.push(f(r.median_iae));
        row.push(f(r.median_max_err));
        rows.push(row);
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

/// One controller's stability boundary along the sweep's first axis, at one
/// value of its second (the smallest over any further axes, seeds say).
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// The controller.
    pub controller: String,
    /// The second axis's value (`None` for a one-axis sweep).
    pub at: Option<String>,
    /// The largest first-axis value up to which every point is stable
    /// (settled or converging), over every further axis; `None`: not stable
    /// even at the first value.
    pub last_stable: Option<String>,
    /// Whether every value of the first axis is stable (the boundary lies
    /// beyond the sweep).
    pub beyond: bool,
}

/// Whether an axis only draws another sample of the same experiment (a
/// seed): a boundary is the smallest over it, never drawn along it.
pub fn is_replicate(path: &str) -> bool {
    path == "seed" || path.ends_with(".seed")
}

/// The axis a boundary is given over: the first after the boundary's own
/// (the first) that is not a replicate (`None`: one axis, or the others all
/// seeds).
pub fn boundary_over(spec: &Spec) -> Option<usize> {
    (1..spec.axes.len()).find(|&i| !is_replicate(&spec.axes[i].path))
}

/// Each controller's stability boundary along the first axis ([`Boundary`]),
/// at each value of [`boundary_over`]'s axis, the smallest over every other
/// axis (seeds and any further ones), in the axes' order.
pub fn boundaries(spec: &Spec, results: &[PointResult]) -> Vec<Boundary> {
    let Some(first) = spec.axes.first() else { return Vec::new() };
    let xs: Vec<String> = first.values.iter().map(|v| v.to_string()).collect();
    let over = boundary_over(spec);
    let ats: Vec<Option<String>> = over
        .map_or_else(|| vec![None], |i| spec.axes[i].values.iter().map(|v| Some(v.to_string())).collect());
    let mut out = Vec::new();
    for c in controllers(results) {
        for at in &ats {
            let stable_at = |x: &String| {
                results
                    .iter()
                    .filter(|r| r.controller == c && r.values[0] == *x)
                    .filter(|r| over.zip(at.as_ref()).is_none_or(|(i, a)| r.values.get(i) == Some(a)))
                    .all(|r| r.outcome.is_stable())
            };
            let prefix = xs.iter().take_while(|x| stable_at(x)).count();
            out.push(Boundary {
                controller: c.clone(),
                at: at.clone(),
                last_stable: prefix.checked_sub(1).map(|i| xs[i].clone()),
                beyond: prefix == xs.len(),
            });
        }
    }
    out
}

/// The boundaries' rows (the first the header).
pub fn boundary_rows(spec: &Spec, results: &[PointResult]) -> Vec<Vec<String>> {
    let label = |i: usize| spec.axes.get(i).map_or_else(String::new, |a| axis_label(&a.path));
    let over = boundary_over(spec);
    let others = if spec.axes.len() > 1 + usize::from(over.is_some()) {
        " (at every value of the other axes)"
    } else {
        ""
    };
    let mut head = vec!["controller".to_string()];
    head.extend(over.map(label));
    head.push(format!("stable up to {}{others}", label(0)));
    let mut rows = vec![head];
    for b in boundaries(spec, results) {
        let mut row = vec![b.controller];
        row.extend(over.map(|_| b.at.unwrap_or_default()));
        row.push(match (b.last_stable, b.beyond) {
            (None, _) => "not at the first value".into(),
            (Some(v), true) => format!("{v} (all: the boundary lies beyond)"),
            (Some(v), false) => v,
        });
        rows.push(row);
    }
    rows
}

/// An axis's key as a reader names it, with its unit: `profile.delay.ms` is
/// `delay (ms)`, `profile.jitter.jitter_ms` is `jitter (ms)`, `network.tm_s`
/// is `tm (s)`, `profile.seed` is `seed`.
pub fn axis_label(path: &str) -> String {
    let parts: Vec<&str> = path.split('.').collect();
    let last = parts.last().copied().unwrap_or(path);
    let units = [
        ("_ms", "ms"),
        ("_s", "s"),
        ("_hz", "Hz"),
        ("_nm", "N m"),
        ("_rad", "rad"),
        ("_kg", "kg"),
        ("_m", "m"),
    ];
    if last == "ms" && parts.len() > 1 {
        return format!("{} (ms)", parts[parts.len() - 2].replace('_', " "));
    }
    for (suffix, unit) in units {
        if let Some(name) = last.strip_suffix(suffix) {
            return format!("{} ({unit})", name.replace('_', " "));
        }
    }
    last.replace('_', " ")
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A point of `controller` at axis values `values` that ended `outcome`.
    fn point(
        index: usize,
        controller: &str,
        values: &[String],
        outcome: PointOutcome,
        settle: Option<f64>,
    ) -> PointResult {
        PointResult {
            index,
            controller: controller.into(),
            values: values.to_vec(),
            outcome,
            settle_time_s: settle,
            decay_rate_per_s: None,
            predicted_settle_s: None,
            iae: vec![1.0; 4],
            max_abs_err: vec![0.1; 4],
            max_abs_tau: vec![10.0; 4],
            theorem2_s: None,
            link_losses: 0,
            time_in_safe_state_s: 0.0,
            sweep: String::new(),
        }
    }

    /// A synthetic map over delay (ms) × jitter (ms) × seed whose stable
    /// region is known: controller `a` is stable below `step(jitter)` ms of
    /// delay (one seed of one cell excepted, which must lower the boundary
    /// there), `b` nowhere, `c` everywhere; an island of stability beyond the
    /// step must not extend it.
    fn synthetic() -> (Spec, Vec<PointResult>) {
        let spec =
            Spec::parse("controllers = [\"nftsm\"]\n[axes]\n\"network.tm_s\" = [0.1]\n", Path::new("."))
                .expect("spec");
        let mut spec = spec;
        let delays: Vec<f64> = (0..10).map(|i| f64::from(i) * 100.0).collect();
        let jitters = [0.0, 10.0, 20.0];
        let seeds = [1, 2];
        spec.axes = vec![
            super::super::spec::Axis {
                path: "profile.delay.ms".into(),
                values: delays.iter().map(|d| toml::Value::Float(*d)).collect(),
            },
            super::super::spec::Axis {
                path: "profile.jitter.jitter_ms".into(),
                values: jitters.iter().map(|j| toml::Value::Float(*j)).collect(),
            },
            super::super::spec::Axis {
                path: "profile.seed".into(),
                values: seeds.iter().map(|s| toml::Value::Integer(*s)).collect(),
            },
        ];
        let step = |j: f64| 700.0 - 10.0 * j; // stable below 700, 600, 500 ms
        let mut out = Vec::new();
        for c in ["a", "b", "c"] {
            for d in &delays {
                for j in jitters {
                    for s in seeds {
                        let values = vec![
                            toml::Value::Float(*d).to_string(),
                            toml::Value::Float(j).to_string(),
                            toml::Value::Integer(s).to_string(),
                        ];
                        let stable = match c {
                            "a" => (*d < step(j) && !(j == 10.0 && *d == 300.0 && s == 2)) || *d == 900.0,
                            "b" => false,
                            _ => true,
                        };
                        let outcome = if stable { PointOutcome::Settled } else { PointOutcome::Diverged };
                        out.push(point(out.len(), c, &values, outcome, stable.then_some(4.0)));
                    }
                }
            }
        }
        (spec, out)
    }

    #[test]
    fn the_boundary_of_a_known_step_is_found_exactly() {
        let (spec, results) = synthetic();
        assert_eq!(boundary_over(&spec), Some(1), "the jitter axis, not the seeds");
        let b = boundaries(&spec, &results);
        let of = |c: &str| -> Vec<(Option<String>, Option<String>, bool)> {
            b.iter()
                .filter(|b| b.controller == c)
                .map(|b| (b.at.clone(), b.last_stable.clone(), b.beyond))
                .collect()
        };
        let s = |x: &str| Some(x.to_string());
        assert_eq!(
            of("a"),
            vec![
                (s("0.0"), s("600.0"), false),
                (s("10.0"), s("200.0"), false),
                (s("20.0"), s("400.0"), false)
            ],
            "the last stable delay below each jitter's step; one unstable seed at 300 ms lowers 10 ms's; the \
             island at 900 ms does not count"
        );
        assert_eq!(
            of("b"),
            vec![(s("0.0"), None, false), (s("10.0"), None, false), (s("20.0"), None, false)]
        );
        assert!(of("c").iter().all(|(_, last, beyond)| *last == s("900.0") && *beyond));
        let rows = boundary_rows(&spec, &results);
        assert_eq!(
            rows[0],
            ["controller", "jitter (ms)", "stable up to delay (ms) (at every value of the other axes)"]
        );
        assert_eq!(rows.len(), 1 + 9);
        assert_eq!(rows[4], ["b", "0.0", "not at the first value"]);
        assert_eq!(rows[9], ["c", "20.0", "900.0 (all: the boundary lies beyond)"]);
    }

    #[test]
    fn the_ranking_counts_every_point_and_ranks_by_the_stable_area() {
        let (_, mut results) = synthetic();
        // `b` settles quickly where it settles at all: one point of 60. Over
        // its survivors only it would be the fastest; over every point it is
        // never (its median is a point that never settled).
        results.iter_mut().filter(|r| r.controller == "b").take(1).for_each(|r| {
            r.outcome = PointOutcome::Settled;
            r.settle_time_s = Some(0.5);
        });
        // An unstable run whose |e| dipped under the threshold at its end has
        // a settle time, but it is not a settled point.
        results.iter_mut().filter(|r| r.controller == "c").take(40).for_each(|r| {
            r.outcome = PointOutcome::Unstable;
            r.settle_time_s = Some(17.9);
        });
        let ranks = ranking(&results);
        let names: Vec<&str> = ranks.iter().map(|r| r.controller.as_str()).collect();
        assert_eq!(names, ["a", "c", "b"], "by the stable area: a 41 of 60, c 20 of 60, b 1 of 60");
        for r in &ranks {
            assert_eq!(r.points, 60, "{}: every point", r.controller);
            assert_eq!(r.outcomes.iter().sum::<usize>(), 60, "{}: every point has one outcome", r.controller);
        }
        let b = &ranks[2];
        assert_eq!(b.median_settle_s, None, "b: ranked over every point, not its one survivor");
        assert!((b.stable_share - 1.0 / 60.0).abs() < 1e-12);
        assert_eq!(ranks[1].median_settle_s, None, "c: 40 unstable points with settle times are not settled");
        let rows = ranking_rows(&results);
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[3][1], "b");
        assert_eq!(
            rows[3][rows[0].iter().position(|h| h.starts_with("median settle")).expect("col")],
            "never"
        );
    }
}
