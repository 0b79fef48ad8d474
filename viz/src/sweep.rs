//! A sweep drawn (issue 26): each controller's stability boundary on one
//! axis, its outcome map (categorical), then the heat maps (or lines) of every
//! metric on one scale per metric across controllers, with colour bars and
//! axes named with their units; and `sweep.html`, stability first.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::style::RGBColor;
use teleop_record::sweep::output::{
    METRICS, axis_label, boundaries, boundary_over, boundary_rows, ranking, ranking_rows,
};
use teleop_record::sweep::spec::Spec;
use teleop_record::sweep::{PointOutcome, PointResult};

use crate::plots::{HeatScale, Plot, Section, Series, page, save};

/// The outcomes' colours (Okabe–Ito: green to black as it gets worse).
pub fn outcome_colour(o: PointOutcome) -> RGBColor {
    match o {
        PointOutcome::Settled => RGBColor(0, 158, 115),
        PointOutcome::Converging => RGBColor(86, 180, 233),
        PointOutcome::Oscillating => RGBColor(230, 159, 0),
        PointOutcome::Unstable => RGBColor(213, 94, 0),
        PointOutcome::Saturated => RGBColor(204, 121, 167),
        PointOutcome::Diverged => RGBColor(0, 0, 0),
        PointOutcome::Faulted => RGBColor(120, 120, 120),
    }
}

/// The value of axis `a` at a point as a number (its index where it is none).
fn axis_number(value: &str, values: &[String]) -> f64 {
    value.parse::<f64>().unwrap_or_else(|_| values.iter().position(|v| v == value).unwrap_or(0) as f64)
}

fn controllers(results: &[PointResult]) -> Vec<String> {
    let mut c: Vec<String> = results.iter().map(|r| r.controller.clone()).collect();
    c.sort();
    c.dedup();
    c
}

/// Cells of the first two axes (one row for a one-axis sweep): `reduce` of
/// the values of the points in each (over any further axes).
fn grid(
    mine: &[&PointResult],
    xs: &[String],
    ys: Option<&[String]>,
    value: impl Fn(&PointResult) -> Option<f64>,
    reduce: impl Fn(&[f64]) -> f64,
) -> Vec<Vec<Option<f64>>> {
    let rows: Vec<Option<&String>> = ys.map_or_else(|| vec![None], |ys| ys.iter().map(Some).collect());
    rows.iter()
        .map(|y| {
            xs.iter()
                .map(|x| {
                    let v: Vec<f64> = mine
                        .iter()
                        .filter(|r| r.values[0] == *x && y.is_none_or(|y| r.values.get(1) == Some(y)))
                        .filter_map(|r| value(r))
                        .collect();
                    (!v.is_empty()).then(|| reduce(&v))
                })
                .collect()
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The boundary overlay, one series per controller on the same axes. Over a
/// second axis that is not a seed ([`boundary_over`]): lines of the largest
/// first-axis value up to which the controller is stable at each of its
/// values (controllers whose lines are equal are named in each other's
/// legend entries: the lines lie on top of each other). With no such axis
/// (one axis, or the others all seeds) the boundary is one number per
/// controller, and the figure is one row per controller (the ranking's
/// order, the first on top) along the first axis, each cell stable at every
/// point, at some (seeds) or at none: the boundary is where a row's first
/// run of stable cells ends.
fn boundary_figure(
    spec: &Spec,
    results: &[PointResult],
    values: &[Vec<String>],
) -> (String, String, Plot<'static>) {
    match boundary_over(spec) {
        Some(over) => boundary_lines(spec, results, values, over),
        None => boundary_cells(spec, results, values),
    }
}

/// The boundary over one axis (or one and seeds): a categorical row per
/// controller, the ranking's first on top.
fn boundary_cells(
    spec: &Spec,
    results: &[PointResult],
    values: &[Vec<String>],
) -> (String, String, Plot<'static>) {
    let x0 = axis_label(&spec.axes[0].path);
    let names: Vec<String> = ranking(results).into_iter().rev().map(|r| r.controller).collect();
    let cells = names
        .iter()
        .map(|c| {
            values[0]
                .iter()
                .map(|x| {
                    let at: Vec<&PointResult> =
                        results.iter().filter(|r| r.controller == *c && r.values[0] == *x).collect();
                    let stable = at.iter().filter(|r| r.outcome.is_stable()).count();
                    (!at.is_empty()).then_some(if stable == at.len() {
                        0.0
                    } else if stable > 0 {
                        1.0
                    } else {
                        2.0
                    })
                })
                .collect()
        })
        .collect();
    let categories = vec![
        ("stable at all".to_string(), outcome_colour(PointOutcome::Settled)),
        ("stable at some".to_string(), outcome_colour(PointOutcome::Oscillating)),
        ("stable at none".to_string(), outcome_colour(PointOutcome::Diverged)),
    ];
    let caption = format!(
        "Stability boundary: each controller's points at each {x0}{}, stable meaning settled or converging \
             (MODEL §10); a controller's boundary is the last {x0} of its row's first run of \"stable at all\" (the table gives \
             it), the rows in the ranking's order",
        if spec.axes.len() > 1 { ", over the other axes (seeds)" } else { "" }
    );
    (
        "boundary".into(),
        caption,
        Plot::Heatmap {
            title: "Stability boundary per controller".into(),
            x_label: x0,
            y_label: "controller".into(),
            x_ticks: values[0].clone(),
            y_ticks: names,
            cells,
            scale: HeatScale::Categories(categories),
        },
    )
}

/// The boundary over a second, non-seed axis: a line per controller.
fn boundary_lines(
    spec: &Spec,
    results: &[PointResult],
    values: &[Vec<String>],
    over: usize,
) -> (String, String, Plot<'static>) {
    let x0 = axis_label(&spec.axes[0].path);
    let b = boundaries(spec, results);
    let mut series: Vec<Series> = controllers(results)
        .into_iter()
        .map(|c| {
            let points = b
                .iter()
                .filter(|b| b.controller == c)
                .filter_map(|b| {
                    let y = axis_number(b.last_stable.as_ref()?, &values[0]);
                    Some((axis_number(b.at.as_ref()?, &values[over]), y))
                })
                .collect();
            Series { label: c, points }
        })
        .collect();
    let same: Vec<Vec<String>> = series
        .iter()
        .map(|s| {
            series
                .iter()
                .filter(|o| o.label != s.label && o.points == s.points)
                .map(|o| o.label.clone())
                .collect()
        })
        .collect();
    for (s, same) in series.iter_mut().zip(same) {
        if !same.is_empty() {
            s.label = format!("{} (= {})", s.label, same.join(", "));
        }
    }
    let x1 = axis_label(&spec.axes[over].path);
    let rest = if spec.axes.len() > 2 { " and every value of the other axes" } else { "" };
    let caption = format!(
        "Stability boundary: the largest {x0} up to which each controller is stable (settled or converging, MODEL \
         §10) at every point of that {x1}{rest}; a controller missing at some {x1} is not stable even at the first \
         {x0}"
    );
    (
        "boundary".into(),
        caption,
        Plot::Lines {
            title: "Stability boundary per controller".into(),
            x_label: x1,
            y_label: format!("stable up to {x0}"),
            log_y: false,
            series,
            references: Vec::new(),
        },
    )
}

/// Each controller's outcome map: the worst outcome of each cell's points.
fn outcome_maps(
    spec: &Spec,
    results: &[PointResult],
    values: &[Vec<String>],
) -> Vec<(String, String, Plot<'static>)> {
    let categories: Vec<(String, RGBColor)> =
        PointOutcome::ALL.iter().map(|o| (o.name().to_string(), outcome_colour(*o))).collect();
    controllers(results)
        .into_iter()
        .map(|c| {
            let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == c).collect();
            let rank =
                |r: &PointResult| PointOutcome::ALL.iter().position(|o| *o == r.outcome).map(|i| i as f64);
            let cells = grid(&mine, &values[0], values.get(1).map(Vec::as_slice), rank, |v| {
                v.iter().copied().fold(0.0, f64::max)
            });
            let caption = format!(
                "{c}: how each point ended{}",
                if spec.axes.len() > 2 { " (the worst over the further axes)" } else { "" }
            );
            (
                format!("outcome_{}", c.replace('/', "-")),
                caption.clone(),
                Plot::Heatmap {
                    title: caption,
                    x_label: axis_label(&spec.axes[0].path),
                    y_label: spec.axes.get(1).map_or_else(String::new, |a| axis_label(&a.path)),
                    x_ticks: values[0].clone(),
                    y_ticks: values.get(1).cloned().unwrap_or_else(|| vec![String::new()]),
                    cells,
                    scale: HeatScale::Categories(categories.clone()),
                },
            )
        })
        .collect()
}

/// The metrics' maps (lines for a one-axis sweep), one scale per metric
/// across controllers.
fn metric_figures(
    spec: &Spec,
    results: &[PointResult],
    values: &[Vec<String>],
) -> Vec<(String, String, Plot<'static>)> {
    let mut out = Vec::new();
    let names = controllers(results);
    let x_label = axis_label(&spec.axes[0].path);
    for m in &METRICS {
        if boundary_over(spec).is_none() {
            let series = names
                .iter()
                .map(|c| {
                    let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == *c).collect();
                    let cells = grid(&mine, &values[0], None, |r| (m.of)(r), mean);
                    let points = values[0]
                        .iter()
                        .zip(&cells[0])
                        .filter_map(|(x, v)| Some((axis_number(x, &values[0]), (*v)?)))
                        .collect();
                    Series { label: c.clone(), points }
                })
                .collect();
            let caption = format!(
                "{} over {x_label}{}",
                m.label,
                if spec.axes.len() > 1 { " (the mean over the seeds)" } else { "" }
            );
            out.push((
                format!("lines_{}", m.key),
                caption.clone(),
                Plot::Lines {
                    title: caption,
                    x_label: x_label.clone(),
                    y_label: m.label.into(),
                    log_y: false,
                    series,
                    references: Vec::new(),
                },
            ));
            continue;
        }
        let maps: Vec<(String, Vec<Vec<Option<f64>>>)> = names
            .iter()
            .map(|c| {
                let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == *c).collect();
                (c.clone(), grid(&mine, &values[0], Some(&values[1]), |r| (m.of)(r), mean))
            })
            .collect();
        let all =
            maps.iter().flat_map(|(_, g)| g.iter().flatten().flatten()).copied().filter(|v| v.is_finite());
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        for (c, cells) in maps {
            let caption = format!(
                "{c}: {} over {x_label} × {}{}",
                m.label,
                axis_label(&spec.axes[1].path),
                if spec.axes.len() > 2 { " (mean over the further axes)" } else { "" }
            );
            out.push((
                format!("heat_{}_{}", m.key, c.replace('/', "-")),
                caption.clone(),
                Plot::Heatmap {
                    title: caption,
                    x_label: x_label.clone(),
                    y_label: axis_label(&spec.axes[1].path),
                    x_ticks: values[0].clone(),
                    y_ticks: values[1].clone(),
                    cells,
                    scale: HeatScale::Continuous { lo, hi, label: m.label.into() },
                },
            ));
        }
    }
    out
}

/// The figures of a sweep, stability first: the boundary overlay, each
/// controller's outcome map, then every metric's maps.
pub fn figures(spec: &Spec, results: &[PointResult]) -> Vec<(String, String, Plot<'static>)> {
    if spec.axes.is_empty() {
        return Vec::new();
    }
    let values: Vec<Vec<String>> =
        spec.axes.iter().map(|a| a.values.iter().map(|v| v.to_string()).collect()).collect();
    let mut out = vec![boundary_figure(spec, results, &values)];
    out.extend(outcome_maps(spec, results, &values));
    out.extend(metric_figures(spec, results, &values));
    out
}

/// The paper's ranking (section IV: NFTSM ahead of NTSM, NFTSM', P+d, PD+d
/// and DFF) set beside this sweep's: first the stable regions' areas, and
/// where they are equal the median settle times over every point (a point
/// that never settled counting as never), the ranking's own order.
fn against_the_paper(results: &[PointResult]) -> Vec<String> {
    let ranks = ranking(results);
    let Some(n) = ranks.iter().find(|r| r.controller == "nftsm") else {
        return vec!["NFTSM is not in this sweep: nothing to set beside the paper's claims.".into()];
    };
    let settle = |x: Option<f64>| x.map_or_else(|| "never".to_string(), |v| format!("{v:.2} s"));
    [("ntsm", "NTSM"), ("ftsm", "NFTSM' (FTSM)"), ("pd", "P+d"), ("pdd", "PD+d"), ("dff", "DFF")]
        .iter()
        .filter_map(|(k, name)| {
            let o = ranks.iter().find(|r| r.controller == *k)?;
            let (ns, os) = (n.stable_share * 100.0, o.stable_share * 100.0);
            let key = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
            let verdict = if ns > os {
                format!("agrees: NFTSM's stable region is larger ({ns:.1} % of its points against {os:.1} %)")
            } else if ns < os {
                format!("disagrees: NFTSM's stable region is smaller ({ns:.1} % of its points against {os:.1} %)")
            } else {
                let (a, b) = (settle(n.median_settle_s), settle(o.median_settle_s));
                match key(n.median_settle_s).total_cmp(&key(o.median_settle_s)) {
                    std::cmp::Ordering::Less => format!(
                        "agrees: the stable regions are equal ({ns:.1} %) and NFTSM settles sooner (median {a} \
                         against {b})"
                    ),
                    std::cmp::Ordering::Greater => format!(
                        "disagrees: the stable regions are equal ({ns:.1} %) and NFTSM settles later (median {a} \
                         against {b})"
                    ),
                    std::cmp::Ordering::Equal => format!(
                        "cannot tell them apart: equal stable regions ({ns:.1} %) and median settle times ({a})"
                    ),
                }
            };
            Some(format!("NFTSM ahead of {name}: {verdict}."))
        })
        .collect()
}

/// Draws a sweep's figures and writes `sweep.html` into `out`.
pub fn draw(out: &Path, spec: &Spec, results: &[PointResult], shard: Option<(usize, usize)>) -> Result<()> {
    let figs = figures(spec, results);
    for (stem, _, plot) in &figs {
        save(out, stem, plot)?;
    }
    let sections = vec![
        Section::Table(
            "Ranking over every point: the largest stable region (settled or converging), then the median \
             settle time (a point that never settled counting as never), then the median IAE"
                .into(),
            ranking_rows(results),
        ),
        Section::Text("Against the paper's claims".into(), against_the_paper(results)),
        Section::Table("Stability boundaries".into(), boundary_rows(spec, results)),
        Section::Figures(figs.iter().map(|(s, c, _)| (s.clone(), c.clone())).collect()),
        Section::Pre("The spec".into(), spec.text.clone()),
        Section::Links(
            "Files".into(),
            vec![
                ("sweep.csv".into(), "sweep.csv: one row a point".into()),
                ("sweep.json".into(), "sweep.json: the spec, the axes and every point".into()),
            ],
        ),
    ];
    let title = format!(
        "teleop sweep: {} points{}",
        results.len(),
        shard.map_or_else(String::new, |(i, n)| format!(" (shard {i}/{n})"))
    );
    let path = out.join(teleop_record::dir::SWEEP_PAGE);
    std::fs::write(&path, page(&title, &sections)).with_context(|| format!("writing {}", path.display()))
}
