//! A sweep drawn: the heat maps (or lines) of every metric per controller,
//! each controller's settled region, and `sweep.html` with the ranking.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_record::sweep::output::{METRICS, Metric, ranking_rows};
use teleop_record::sweep::spec::Spec;
use teleop_record::sweep::{PointOutcome, PointResult};

use crate::plots::{Plot, Section, Series, page, save};

/// The value of axis `a` at a point as a number (its index where it is none).
fn axis_number(r: &PointResult, a: usize, values: &[String]) -> f64 {
    r.values[a]
        .parse::<f64>()
        .unwrap_or_else(|_| values.iter().position(|v| *v == r.values[a]).unwrap_or(0) as f64)
}

/// The mean of `metric` per cell of the first two axes, for one controller
/// (other axes, seeds say, are averaged over).
fn grid(
    results: &[&PointResult],
    xs: &[String],
    ys: &[String],
    of: fn(&PointResult) -> Option<f64>,
) -> Vec<Vec<Option<f64>>> {
    ys.iter()
        .map(|y| {
            xs.iter()
                .map(|x| {
                    let v: Vec<f64> = results
                        .iter()
                        .filter(|r| r.values[0] == *x && r.values[1] == *y)
                        .filter_map(|r| of(r))
                        .collect();
                    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                })
                .collect()
        })
        .collect()
}

fn settled(r: &PointResult) -> Option<f64> {
    Some(if r.outcome == PointOutcome::Settled { 1.0 } else { 0.0 })
}

/// The figures of a sweep: per metric, a heat map per controller over the
/// first two axes (lines over one axis), and each controller's settled region.
fn figures(spec: &Spec, results: &[PointResult]) -> Vec<(String, String, Plot<'static>)> {
    let mut out = Vec::new();
    let axis_values: Vec<Vec<String>> =
        spec.axes.iter().map(|a| a.values.iter().map(|v| v.to_string()).collect()).collect();
    let mut controllers: Vec<String> = results.iter().map(|r| r.controller.clone()).collect();
    controllers.sort();
    controllers.dedup();
    let settled_metric = Metric { key: "settled", label: "fraction of points settled", of: settled };
    let all: Vec<&Metric> = METRICS.iter().chain(std::iter::once(&settled_metric)).collect();
    match spec.axes.len() {
        0 => {}
        1 => {
            for m in &all {
                let series = controllers
                    .iter()
                    .map(|c| {
                        let mut pts: Vec<(f64, f64)> = axis_values[0]
                            .iter()
                            .filter_map(|x| {
                                let v: Vec<f64> = results
                                    .iter()
                                    .filter(|r| r.controller == *c && r.values[0] == *x)
                                    .filter_map(|r| (m.of)(r))
                                    .collect();
                                let r0 = results.iter().find(|r| r.values[0] == *x)?;
                                (!v.is_empty()).then(|| {
                                    (
                                        axis_number(r0, 0, &axis_values[0]),
                                        v.iter().sum::<f64>() / v.len() as f64,
                                    )
                                })
                            })
                            .collect();
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        Series { label: c.clone(), points: pts }
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect::<Vec<_>>();
                if series.is_empty() {
                    continue;
                }
                let caption = format!("{} over {}", m.label, spec.axes[0].path);
                out.push((
                    format!("lines_{}", m.key),
                    caption.clone(),
                    Plot::Lines {
                        title: caption,
                        x_label: spec.axes[0].path.clone(),
                        y_label: m.label.into(),
                        log_y: false,
                        series,
                        references: Vec::new(),
                    },
                ));
            }
        }
        _ => {
            for m in &all {
                for c in &controllers {
                    let mine: Vec<&PointResult> = results.iter().filter(|r| r.controller == *c).collect();
                    let cells = grid(&mine, &axis_values[0], &axis_values[1], m.of);
                    let caption = format!(
                        "{c}: {} over {} × {}{}",
                        m.label,
                        spec.axes[0].path,
                        spec.axes[1].path,
                        if spec.axes.len() > 2 { " (mean over the other axes)" } else { "" }
                    );
                    out.push((
                        format!("heat_{}_{}", m.key, c.replace('/', "-")),
                        caption.clone(),
                        Plot::Heatmap {
                            title: caption,
                            x_label: spec.axes[0].path.clone(),
                            y_label: spec.axes[1].path.clone(),
                            x_ticks: axis_values[0].clone(),
                            y_ticks: axis_values[1].clone(),
                            cells,
                        },
                    ));
                }
            }
        }
    }
    out
}

/// Draws a sweep's figures and writes `sweep.html` into `out`.
pub fn draw(out: &Path, spec: &Spec, results: &[PointResult], shard: Option<(usize, usize)>) -> Result<()> {
    let figs = figures(spec, results);
    for (stem, _, plot) in &figs {
        save(out, stem, plot)?;
    }
    let sections = vec![
        Section::Table(
            "Ranking: most points settled, then the lowest median IAE".into(),
            ranking_rows(results),
        ),
        Section::Pre("The spec".into(), spec.text.clone()),
        Section::Links(
            "Files".into(),
            vec![
                ("sweep.csv".into(), "sweep.csv: one row a point".into()),
                ("sweep.json".into(), "sweep.json: the spec, the axes and every point".into()),
            ],
        ),
        Section::Figures(figs.iter().map(|(s, c, _)| (s.clone(), c.clone())).collect()),
    ];
    let title = format!(
        "teleop sweep: {} points{}",
        results.len(),
        shard.map_or_else(String::new, |(i, n)| format!(" (shard {i}/{n})"))
    );
    let path = out.join(teleop_record::dir::SWEEP_PAGE);
    std::fs::write(&path, page(&title, &sections)).with_context(|| format!("writing {}", path.display()))
}
