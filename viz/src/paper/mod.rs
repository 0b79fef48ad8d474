//! The paper, figure by figure (issue 25): figures 2 to 22 drawn as the paper
//! draws them — its quantities, its legends, its axes where Teleop's data fit
//! them — each with the CSV of exactly what it draws, and the reproduction
//! table that sets every figure beside the paper's (`paper.json`, the table of
//! `report.html` and of `docs/PAPER.md`).
//!
//! The data are the runs' own CSVs, every tick ([`Columns`]): a figure shows
//! the run, not a decimation of it.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::control::{RULES, Role};
use teleop_common::vocab::PerRole;
use teleop_record::rows::Columns;

use crate::chart::{Axis, Chart, Curve, Stroke, save_chart};

/// The joints of the paper's arms.
const JOINTS: usize = 2;

/// The window of the moving mean drawn over a chattering torque (s): centred,
/// so that it does not lag the signal it summarises.
pub const MEAN_WINDOW_S: f64 = 0.05;

mod spec;
mod verdict;

pub use spec::{PAPER_FIGURES, PaperSpec};
pub use verdict::{
    CONVERGED_SHARE, Claim, Fit, PaperRow, claim_cells, claims, fit, markdown, rows, table_cells,
    table_markdown,
};

/// One run's two CSVs.
pub type RunColumns = PerRole<Columns>;

/// One of the paper's figures, drawn from Teleop's runs.
#[derive(Debug, Clone)]
pub struct PaperFigure {
    /// The paper's figure.
    pub spec: PaperSpec,
    /// File stem (`figNN_<name>`).
    pub stem: String,
    /// The full caption: the paper's, with what Teleop draws and how.
    pub caption: String,
    /// The chart, its axis the paper's, widened by its step where the data
    /// need it.
    pub chart: Chart,
}

impl PaperFigure {
    /// The lowest and highest value drawn (every curve).
    pub fn data_range(&self) -> Option<(f64, f64)> {
        let values = self.chart.curves.iter().flat_map(|c| c.y.iter()).copied().filter(|v| v.is_finite());
        values.fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
    }

    /// The CSV of what the figure draws: `t_s`, then one column per curve
    /// in drawing order, named as the legend (a mean `<name> mean`).
    pub fn csv(&self) -> String {
        let mut s = String::from("t_s");
        for c in &self.chart.curves {
            s.push(',');
            s.push_str(&c.label);
        }
        s.push('\n');
        for (i, t) in self.chart.t.iter().enumerate() {
            let _ = write!(s, "{t}");
            for c in &self.chart.curves {
                let _ = write!(s, ",{}", c.y[i]);
            }
            s.push('\n');
        }
        s
    }
}

/// The controllers of the paper's comparisons, by Teleop's name: the label
/// the paper gives them.
fn paper_label(controller: &str) -> &'static str {
    match controller {
        "pd" => "P+d",
        "pdd" => "PD+d",
        "dff" => "DFF",
        "ntsm" => "NTSM",
        "ftsm" => "NFTSM'",
        _ => "NFTSM",
    }
}

fn column(run: &RunColumns, role: Role, name: &str) -> Vec<f64> {
    run[role].get(name).map(<[f64]>::to_vec).unwrap_or_default()
}

/// A side's position error in the paper's convention (MODEL §8 "Figures"):
/// master minus slave, so the master's `e_m` negated.
fn papers_error(run: &RunColumns, role: Role, joint: usize) -> Vec<f64> {
    let e = column(run, role, &format!("e{}", joint + 1));
    match role {
        Role::Master => e.into_iter().map(|v| -v).collect(),
        Role::Slave => e,
    }
}

/// The centred moving mean of `y` over `window` points (fewer at the ends).
pub fn moving_mean(y: &[f64], window: usize) -> Vec<f64> {
    let half = window / 2;
    let mut prefix = Vec::with_capacity(y.len() + 1);
    prefix.push(0.0);
    for v in y {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..y.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(y.len()));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// The paper's axis widened by its step until it holds `range`.
fn widened(paper: Axis, range: Option<(f64, f64)>) -> Axis {
    let Some((lo, hi)) = range else { return paper };
    Axis {
        lo: paper.lo.min((lo / paper.step + 1e-9).floor() * paper.step),
        hi: paper.hi.max((hi / paper.step - 1e-9).ceil() * paper.step),
        step: paper.step,
    }
}

/// Curves drawn identical (Fig. 2's pushes, Figs. 21-22's per-joint gains,
/// both `w_hat`) become one, labelled with every name (`F_h1 = F_h2`).
fn merge_identical(curves: Vec<Curve>) -> (Vec<Curve>, Option<String>) {
    if curves.len() > 1 && curves.iter().all(|c| c.y == curves[0].y) {
        let label = curves.iter().map(|c| c.label.as_str()).collect::<Vec<_>>().join(" = ");
        let mut one = curves[0].clone();
        one.label.clone_from(&label);
        (vec![one], Some(label))
    } else {
        (curves, None)
    }
}

fn curve(label: String, y: Vec<f64>, colour: usize, stroke: Stroke) -> Curve {
    Curve { label, y, colour, stroke, in_legend: true }
}

/// What a figure draws before it is placed on its axes: its file name's
/// tail, its curves, and a note for its caption.
struct Drawn {
    name: String,
    curves: Vec<Curve>,
    note: String,
}

/// The runs a figure is drawn from.
struct Runs<'a> {
    all: &'a [(String, &'a RunColumns)],
    nftsm: &'a RunColumns,
    /// The moving mean's window (ticks, odd).
    window: usize,
}

impl Runs<'_> {
    fn get(&self, k: &str) -> Option<&RunColumns> {
        self.all.iter().find(|(n, _)| n == k).map(|(_, r)| *r)
    }
}

/// Fig. 2: the operator's push on each master joint.
fn human_force(nftsm: &RunColumns) -> Drawn {
    let curves = (0..JOINTS)
        .map(|j| {
            let f = column(nftsm, Role::Master, &format!("f_ext{}", j + 1));
            curve(format!("F_h{}", j + 1), f, j, Stroke::Line)
        })
        .collect();
    Drawn { name: "human_force".into(), curves, note: String::new() }
}

/// Figs. 3-4, 6-7, 9-10, 12-15: the other law's errors and NFTSM's at one
/// side, in the paper's convention.
fn errors(other: &str, o: &RunColumns, nftsm: &RunColumns, role: Role) -> Drawn {
    let mut curves = Vec::new();
    for (k, run, base) in [(other, o, 0), ("nftsm", nftsm, 2)] {
        for j in 0..JOINTS {
            let label = format!("{}{}", paper_label(k), j + 1);
            curves.push(curve(label, papers_error(run, role, j), base + j, Stroke::Line));
        }
    }
    let note = match role {
        Role::Master => {
            "master minus slave as the paper plots it, q_m − q_s(t − T_s) (the controller's e_m negated, MODEL §8)"
        }
        Role::Slave => {
            "master minus slave as the paper plots it, q_m(t − T_m) − q_s (the controller's e_s, MODEL §8)"
        }
    };
    Drawn { name: format!("{}_errors_vs_{other}", role.name()), curves, note: note.into() }
}

/// Figs. 5, 8, 11: the baseline's torques at both sides.
fn baseline_torques(other: &str, o: &RunColumns) -> Drawn {
    Drawn {
        name: format!("torques_{other}"),
        curves: torque_curves(o, &[Role::Master, Role::Slave], None),
        note: format!(
            "{}'s torques, as the paper's legend (mtau1 mtau2 stau1 stau2) has them; the master's solid, \
             the slave's marked with circles",
            paper_label(other)
        ),
    }
}

/// Fig. 16: NFTSM's sliding variables at both sides.
fn sliding_surface(nftsm: &RunColumns) -> Drawn {
    let mut curves = Vec::new();
    for (role, prefix, base, stroke) in
        [(Role::Master, "sm", 0, Stroke::Line), (Role::Slave, "ss", 2, Stroke::Marked)]
    {
        for j in 0..JOINTS {
            let s = column(nftsm, role, &format!("s{}", j + 1));
            curves.push(curve(format!("{prefix}{}", j + 1), s, base + j, stroke));
        }
    }
    Drawn {
        name: "sliding_surface".into(),
        curves,
        note: "the master's solid, the slave's marked with circles".into(),
    }
}

/// Figs. 17-18: NFTSM's torque at one side, every tick thin under its mean.
fn nftsm_torque(nftsm: &RunColumns, role: Role, window: usize) -> Drawn {
    Drawn {
        name: format!("{}_torque", role.name()),
        curves: torque_curves(nftsm, &[role], Some(window)),
        note: format!(
            "thin: every tick's torque, its chattering (the switching term (w_hat + xi) sign(s)); bold: its \
             centred {:.0} ms moving mean",
            MEAN_WINDOW_S * 1e3
        ),
    }
}

/// Figs. 19-20: NFTSM's fuzzy weights at one side.
fn fuzzy_weights(nftsm: &RunColumns, role: Role) -> Drawn {
    let curves = (0..RULES)
        .flat_map(|r| (0..JOINTS).map(move |j| (r, j)))
        .enumerate()
        .map(|(i, (r, j))| {
            let theta = column(nftsm, role, &format!("theta_r{}_j{}", r + 1, j + 1));
            curve(format!("theta r{} j{}", r + 1, j + 1), theta, i, Stroke::Line)
        })
        .collect();
    Drawn { name: format!("{}_fuzzy_weights", role.name()), curves, note: "rule r, joint j".into() }
}

/// Figs. 21-22: the switching gain of each joint, both eq. 23's one `w_hat`.
fn upper_bound(nftsm: &RunColumns, role: Role, legend: &[&str]) -> Drawn {
    let w = column(nftsm, role, "w_hat");
    let curves =
        legend.iter().enumerate().map(|(j, l)| curve((*l).to_string(), w.clone(), j, Stroke::Line)).collect();
    Drawn {
        name: format!("{}_upper_bound", role.name()),
        curves,
        note: "the switching gain of each joint, w_hat sign(s_j) in eq. 21: one w_hat (eq. 23, w_hat' = ||s||), \
               so the two are equal"
            .into(),
    }
}

/// What figure `spec` draws from `runs`; `None` when its runs are missing.
fn drawn(spec: &PaperSpec, runs: &Runs<'_>) -> Option<Drawn> {
    let side = |first: u8| if spec.number == first { Role::Master } else { Role::Slave };
    Some(match spec.number {
        2 => human_force(runs.nftsm),
        5 | 8 | 11 => {
            let (other, _) = comparison_of(spec.number);
            baseline_torques(other, runs.get(other)?)
        }
        3..=15 => {
            let (other, role) = comparison_of(spec.number);
            errors(other, runs.get(other)?, runs.nftsm, role)
        }
        16 => sliding_surface(runs.nftsm),
        17 | 18 => nftsm_torque(runs.nftsm, side(17), runs.window),
        19 | 20 => fuzzy_weights(runs.nftsm, side(19)),
        _ => upper_bound(runs.nftsm, side(21), spec.legend),
    })
}

/// The paper's figures 2 to 22 from runs of its scenario, by Teleop's
/// controller name (`nftsm`, `pd`, `pdd`, `dff`, `ntsm`, `ftsm`). A figure
/// whose runs are missing is left out. `dt_s` is the runs' tick period.
pub fn paper_figures(runs: &[(String, &RunColumns)], dt_s: f64) -> Vec<PaperFigure> {
    let Some((_, nftsm)) = runs.iter().find(|(n, _)| n == "nftsm") else { return Vec::new() };
    let runs = Runs { all: runs, nftsm, window: ((MEAN_WINDOW_S / dt_s).round() as usize).max(1) | 1 };
    let t = column(nftsm, Role::Master, "t_s");
    PAPER_FIGURES
        .iter()
        .filter_map(|spec| {
            let Drawn { name, curves, note } = drawn(spec, &runs)?;
            let (curves, merged) = merge_identical(curves);
            let notes: Vec<String> = [note]
                .into_iter()
                .chain(merged.map(|m| format!("{m}: one curve")))
                .filter(|n| !n.is_empty())
                .collect();
            let title = format!("Fig. {}. {}", spec.number, spec.caption);
            let caption =
                if notes.is_empty() { title.clone() } else { format!("{title} ({})", notes.join("; ")) };
            let mut fig = PaperFigure {
                spec: *spec,
                stem: format!("fig{:02}_{name}", spec.number),
                caption,
                chart: Chart {
                    title,
                    x_label: "time (s)".into(),
                    y_label: spec.y_label.into(),
                    x: Axis { lo: 0.0, hi: run_end(&t, dt_s), step: 1.0 },
                    y: spec.axis,
                    t: t.clone(),
                    curves,
                },
            };
            fig.chart.y = widened(spec.axis, fig.data_range());
            Some(fig)
        })
        .collect()
}

/// The run's end (s): the last tick's time plus a period, to a whole second
/// when it is one (so that a 6 s run's axis ends with a tick at 6).
fn run_end(t: &[f64], dt_s: f64) -> f64 {
    let end = t.last().map_or(1.0, |l| l + dt_s);
    if (end - end.round()).abs() < 1e-6 { end.round() } else { end }
}

/// The other law and the side of comparison figure `n` (3 to 15).
fn comparison_of(n: u8) -> (&'static str, Role) {
    match n {
        3 => ("pd", Role::Master),
        4 | 5 => ("pd", Role::Slave),
        6 => ("pdd", Role::Master),
        7 | 8 => ("pdd", Role::Slave),
        9 => ("dff", Role::Master),
        10 | 11 => ("dff", Role::Slave),
        12 => ("ntsm", Role::Master),
        13 => ("ntsm", Role::Slave),
        14 => ("ftsm", Role::Master),
        _ => ("ftsm", Role::Slave),
    }
}

/// `mtau1 mtau2 stau1 stau2` of `run` for `roles`; with `mean`, each drawn
/// thin under its bold centred moving mean of that many ticks.
fn torque_curves(run: &RunColumns, roles: &[Role], mean: Option<usize>) -> Vec<Curve> {
    let mut curves = Vec::new();
    for (r, role) in roles.iter().enumerate() {
        let prefix = if *role == Role::Master { "mtau" } else { "stau" };
        let stroke = if *role == Role::Master { Stroke::Line } else { Stroke::Marked };
        for j in 0..JOINTS {
            let y = column(run, *role, &format!("tau{}", j + 1));
            let label = format!("{prefix}{}", j + 1);
            let colour = r * JOINTS + j;
            match mean {
                None => curves.push(curve(label, y, colour, stroke)),
                Some(w) => {
                    let m = moving_mean(&y, w);
                    curves.push(Curve {
                        label: label.clone(),
                        y,
                        colour,
                        stroke: Stroke::Thin,
                        in_legend: false,
                    });
                    curves.push(Curve {
                        label: format!("{label} mean"),
                        y: m,
                        colour,
                        stroke: Stroke::Bold,
                        in_legend: true,
                    });
                }
            }
        }
    }
    curves
}

/// Draws each figure into `dir`: `<stem>.svg`, `<stem>.png` and `<stem>.csv`.
pub fn write(dir: &Path, figures: &[PaperFigure]) -> Result<()> {
    for f in figures {
        save_chart(dir, &f.stem, &f.chart)?;
        let csv = dir.join(format!("{}.csv", f.stem));
        teleop_record::rows::write_replacing(&csv, f.csv())
            .with_context(|| format!("writing {}", csv.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
