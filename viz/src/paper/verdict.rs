//! The reproduction table (each figure beside the paper's) and the claims of
//! the paper's text with Teleop's measured verdicts: `paper.json`, `paper.md`,
//! `report.html` and docs/PAPER.md.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use teleop_common::control::{RULES, Role};
use teleop_common::vocab::PerRole;
use teleop_record::rows::Columns;
use teleop_record::summary::Summary;

use super::{JOINTS, PaperFigure, RunColumns, column, paper_label};
use crate::chart::Axis;

/// How a figure's data sit on the paper's axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fit {
    /// The paper's axis is the one its plotting (ticks every step, the data's
    /// extremes rounded out to a tick) gives Teleop's data: they agree.
    Agrees,
    /// Teleop's data lie inside the paper's axis but fall short of its last
    /// tick interval at one end.
    Inside,
    /// Teleop's data leave the paper's axis.
    Outside,
}

/// One row of the reproduction table (`paper.json`, `report.html`,
/// `docs/PAPER.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperRow {
    /// Figure number.
    pub figure: u8,
    /// What is plotted.
    pub quantity: String,
    /// The paper's legend.
    pub paper_legend: Vec<String>,
    /// The paper's y axis `[first tick, last tick]`.
    pub paper_axis: [f64; 2],
    /// Teleop's legend.
    pub teleop_legend: Vec<String>,
    /// The axis Teleop draws `[first tick, last tick]`: the paper's, widened
    /// by its step where the data need it.
    pub drawn_axis: [f64; 2],
    /// Teleop's data range `[lowest, highest]`, to 3 decimals.
    pub teleop_range: [f64; 2],
    /// How they compare.
    pub fit: Fit,
    /// For a figure that does not agree: why (docs/PAPER.md derives it).
    pub reason: String,
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// How `range` sits on `axis` ([`Fit`]).
pub fn fit(axis: Axis, (lo, hi): (f64, f64)) -> Fit {
    let tol = axis.step * 1e-6;
    if lo < axis.lo - tol || hi > axis.hi + tol {
        Fit::Outside
    } else if lo < axis.lo + axis.step && hi > axis.hi - axis.step {
        Fit::Agrees
    } else {
        Fit::Inside
    }
}

/// The reproduction table's rows.
pub fn rows(figures: &[PaperFigure]) -> Vec<PaperRow> {
    figures
        .iter()
        .map(|f| {
            let range = f.data_range().unwrap_or((f64::NAN, f64::NAN));
            let fit = fit(f.spec.axis, range);
            let reason = match fit {
                Fit::Agrees => String::new(),
                _ if f.spec.reason.is_empty() => "not explained".into(),
                _ => f.spec.reason.into(),
            };
            PaperRow {
                figure: f.spec.number,
                quantity: f.spec.quantity.into(),
                paper_legend: f.spec.legend.iter().map(|s| (*s).to_string()).collect(),
                paper_axis: [f.spec.axis.lo, f.spec.axis.hi],
                teleop_legend: f
                    .chart
                    .curves
                    .iter()
                    .filter(|c| c.in_legend)
                    .map(|c| c.label.clone())
                    .collect(),
                drawn_axis: [round3(f.chart.y.lo), round3(f.chart.y.hi)],
                teleop_range: [round3(range.0), round3(range.1)],
                fit,
                reason,
            }
        })
        .collect()
}

/// The table's cells, one row a figure, the first the header.
pub fn table_cells(rows: &[PaperRow]) -> Vec<Vec<String>> {
    let list = |v: &[String]| if v.is_empty() { "(none)".to_string() } else { v.join(" ") };
    let mut out = vec![
        [
            "Fig.",
            "quantity",
            "paper's legend",
            "paper's axis",
            "Teleop's legend",
            "Teleop's data",
            "agree",
            "reason",
        ]
        .map(str::to_string)
        .to_vec(),
    ];
    for r in rows {
        out.push(vec![
            r.figure.to_string(),
            r.quantity.clone(),
            list(&r.paper_legend),
            format!("[{}, {}]", r.paper_axis[0], r.paper_axis[1]),
            list(&r.teleop_legend),
            format!("[{}, {}]", r.teleop_range[0], r.teleop_range[1]),
            match r.fit {
                Fit::Agrees => "yes".into(),
                Fit::Inside => "inside".into(),
                Fit::Outside => "no".into(),
            },
            r.reason.clone(),
        ]);
    }
    out
}

/// The table as Markdown (docs/PAPER.md holds it between its markers).
pub fn table_markdown(rows: &[PaperRow]) -> String {
    markdown(&table_cells(rows))
}

/// One claim of the paper's text with Teleop's measured verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// The claim, as the paper makes it.
    pub claim: String,
    /// The figures it rests on.
    pub figures: String,
    /// What Teleop measured.
    pub measured: String,
    /// Whether the measurement bears it out.
    pub holds: bool,
}

fn settle(summaries: &[Summary], k: &str) -> Option<Option<f64>> {
    summaries.iter().find(|s| s.controller_label() == k).map(|s| s.settle_time_s)
}

fn settle_text(v: Option<f64>) -> String {
    v.map_or_else(|| "never (some |e| >= 0.02 rad at 6 s)".into(), |t| format!("{t:.3} s"))
}

/// `a` settles before `b` (a law that never settles is the slowest).
fn faster(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a < b,
        (Some(_), None) => true,
        _ => false,
    }
}

/// The largest change of `names`' columns over the run's last second, as a
/// share of the range all of them span over the whole run (the figure's
/// scale: 0 is flat at the end).
fn last_second_change(run: &Columns, names: &[String], dt_s: f64) -> f64 {
    let last = (1.0 / dt_s).round() as usize;
    let extent =
        |c: &[f64]| c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
    let columns: Vec<&[f64]> = names.iter().filter_map(|n| run.get(n)).filter(|c| c.len() > last).collect();
    let (lo, hi) = columns
        .iter()
        .map(|c| extent(c))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (a, b)| (l.min(a), h.max(b)));
    let moved = columns
        .iter()
        .map(|c| {
            let (a, b) = extent(&c[c.len() - last..]);
            b - a
        })
        .fold(0.0, f64::max);
    if hi > lo { moved / (hi - lo) } else { 0.0 }
}

/// The share of a quantity's range it may still move over the last second
/// and be called converged.
pub const CONVERGED_SHARE: f64 = 0.05;

/// The settle-time claims: NFTSM (settling at `n`) against the baselines,
/// and against the other sliding surfaces.
fn speed_claims(summaries: &[Summary], n: Option<f64>) -> Vec<Claim> {
    [
        (&["pd", "pdd", "dff"][..], "NFTSM synchronises faster than P+d, PD+d and DFF", "3-4, 6-7, 9-10"),
        (&["ntsm", "ftsm"][..], "NFTSM converges faster than NTSM (eq. 45) and NFTSM' (eq. 46)", "12-15"),
    ]
    .into_iter()
    .map(|(others, claim, figures)| {
        let mut measured =
            vec![format!("settle time (every |e| < 0.02 rad from then on): NFTSM {}", settle_text(n))];
        let mut holds = true;
        for o in others {
            if let Some(t) = settle(summaries, o) {
                measured.push(format!("{} {}", paper_label(o), settle_text(t)));
                holds &= faster(n, t);
            }
        }
        Claim { claim: claim.into(), figures: figures.into(), measured: measured.join("; "), holds }
    })
    .collect()
}

/// Bounded torques: finite, and never at the torque limit.
fn torque_claim(s: &Summary) -> Claim {
    let m = &s.max_abs_tau;
    let bounded = m.iter().all(|v| v.is_finite())
        && s.safety.master.torque_limited_ticks == 0
        && s.safety.slave.torque_limited_ticks == 0;
    Claim {
        claim: "NFTSM's control torques are bounded".into(),
        figures: "17-18".into(),
        measured: format!(
            "max |tau| master {:.1}, {:.1} N m; slave {:.1}, {:.1} N m; never at the {} N m limit",
            m[0], m[1], m[2], m[3], s.safety.max_torque_nm
        ),
        holds: bounded,
    }
}

/// The sliding surfaces reach zero (first `|s| < 0.01`) before the errors
/// settle at `n` (Theorem 2: reaching, then sliding).
fn surface_claim(nftsm: &RunColumns, n: Option<f64>, dt_s: f64) -> Claim {
    let mut reached = Vec::new();
    let mut all = true;
    for role in [Role::Master, Role::Slave] {
        for j in 0..JOINTS {
            let s = column(nftsm, role, &format!("s{}", j + 1));
            let first = s.iter().position(|v| v.abs() < 0.01).map(|k| k as f64 * dt_s);
            all &= first.is_some_and(|t| n.is_none_or(|settle| t <= settle));
            let when = first.map_or_else(|| "never".into(), |t| format!("{t:.3} s"));
            reached.push(format!("s{}{}: {when}", &role.name()[..1], j + 1));
        }
    }
    Claim {
        claim: "The sliding surfaces reach zero in finite time, before the errors converge".into(),
        figures: "16".into(),
        measured: format!("first |s| < 0.01: {}; errors settle at {}", reached.join(", "), settle_text(n)),
        holds: all,
    }
}

/// The adaptive parameters converge: each moves by less than
/// [`CONVERGED_SHARE`] of its range over the last second.
fn convergence_claims(nftsm: &RunColumns, dt_s: f64) -> Vec<Claim> {
    let theta: Vec<String> =
        (1..=RULES).flat_map(|r| (1..=JOINTS).map(move |j| format!("theta_r{r}_j{j}"))).collect();
    let w = vec!["w_hat".to_string()];
    [
        ("The fuzzy tuning parameters converge to constants", "19-20", &theta),
        ("The adaptive upper bounds converge", "21-22", &w),
    ]
    .into_iter()
    .map(|(claim, figures, names)| {
        let change = PerRole::from_fn(|role| last_second_change(&nftsm[role], names, dt_s));
        Claim {
            claim: claim.into(),
            figures: figures.into(),
            measured: format!(
                "largest change over the last second, as a share of the range the figure spans: master {:.1} %, \
                 slave {:.1} % (converged: under {:.0} %)",
                change.master * 100.0,
                change.slave * 100.0,
                CONVERGED_SHARE * 100.0
            ),
            holds: change.master < CONVERGED_SHARE && change.slave < CONVERGED_SHARE,
        }
    })
    .collect()
}

/// The paper's claims (section IV and its conclusion), each with Teleop's
/// measured verdict from the six runs.
pub fn claims(summaries: &[Summary], runs: &[(String, &RunColumns)], dt_s: f64) -> Vec<Claim> {
    let Some(n) = settle(summaries, "nftsm") else { return Vec::new() };
    let mut out = speed_claims(summaries, n);
    out.extend(summaries.iter().find(|s| s.controller_label() == "nftsm").map(torque_claim));
    if let Some((_, nftsm)) = runs.iter().find(|(k, _)| k == "nftsm") {
        out.push(surface_claim(nftsm, n, dt_s));
        out.extend(convergence_claims(nftsm, dt_s));
    }
    out
}

/// The claims' table cells, the first row the header.
pub fn claim_cells(claims: &[Claim]) -> Vec<Vec<String>> {
    let mut out =
        vec![["the paper claims", "Figs.", "Teleop measured", "holds"].map(str::to_string).to_vec()];
    for c in claims {
        out.push(vec![
            c.claim.clone(),
            c.figures.clone(),
            c.measured.clone(),
            if c.holds { "yes" } else { "no" }.into(),
        ]);
    }
    out
}

/// Markdown of a table's cells (the first row the header).
pub fn markdown(cells: &[Vec<String>]) -> String {
    let mut s = String::new();
    for (i, row) in cells.iter().enumerate() {
        s.push('|');
        for c in row {
            let _ = write!(s, " {} |", c.replace('|', "\\|"));
        }
        s.push('\n');
        if i == 0 {
            s.push('|');
            s.push_str(&" --- |".repeat(row.len()));
            s.push('\n');
        }
    }
    s
}
