//! Figures of a simulation or a run (issue 12): the paper's set for any
//! scenario — the human force, each side's tracking errors and torques, the
//! sliding surfaces, the fuzzy weights, the adaptive upper bound — plus the
//! positions with the delayed reference each controller saw, the environment's
//! torque when there is contact, and for runs the achieved delay and each
//! side's safety state. With several controllers, comparison figures overlay
//! them on one axis per quantity.
//!
//! The data come from the tick records through [`Traces`], which keeps, per
//! quantity, the smallest and the largest value of each of at most
//! [`BUCKETS`] time buckets: a figure of a 24-hour run costs what one of six
//! seconds does, and no spike is lost to decimation.

use std::path::Path;

use anyhow::Result;
use teleop_common::control::Role;
use teleop_common::safety::Mode;
use teleop_common::tick::TickRecord;

use crate::plots::{Plot, Series, save};

/// Time buckets per series: each gives its minimum and its maximum, so a
/// figure has at most twice as many points.
pub const BUCKETS: u64 = 1000;

/// The quantities of one side a figure can show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Joint angle `q_j` (rad).
    Q(usize),
    /// The remote position the controller saw, `q_j + e_j` (rad): the delayed reference.
    Reference(usize),
    /// Tracking error `e_j = remote_delayed - local` (rad).
    E(usize),
    /// Control torque `tau_j` (N m).
    Tau(usize),
    /// Sliding variable `s_j`.
    S(usize),
    /// The adaptive upper bound `w_hat` (N m).
    WHat,
    /// Fuzzy weight `theta` of rule `r`, joint `j`.
    Theta(usize, usize),
    /// The outside world's torque on joint `j` (N m): the operator's on the
    /// master, the environment's on the slave.
    FExt(usize),
    /// Age of the remote sample used (ms): the achieved delay.
    Age,
    /// The side's mode: 0 tracking, 1 resuming, 2 link lost, 3 faulted.
    Mode,
}

const JOINTS: usize = 2;
const RULES: usize = teleop_common::control::RULES;

impl Quantity {
    fn index(self) -> usize {
        match self {
            Self::Q(j) => j,
            Self::Reference(j) => JOINTS + j,
            Self::E(j) => 2 * JOINTS + j,
            Self::Tau(j) => 3 * JOINTS + j,
            Self::S(j) => 4 * JOINTS + j,
            Self::FExt(j) => 5 * JOINTS + j,
            Self::WHat => 6 * JOINTS,
            Self::Age => 6 * JOINTS + 1,
            Self::Mode => 6 * JOINTS + 2,
            Self::Theta(r, j) => 6 * JOINTS + 3 + r * JOINTS + j,
        }
    }

    const COUNT: usize = 6 * JOINTS + 3 + RULES * JOINTS;

    fn of(self, r: &TickRecord<JOINTS>) -> f64 {
        match self {
            Self::Q(j) => r.q[j],
            Self::Reference(j) => r.q[j] + r.e[j],
            Self::E(j) => r.e[j],
            Self::Tau(j) => r.tau[j],
            Self::S(j) => r.s[j],
            Self::FExt(j) => r.f_ext[j],
            Self::WHat => r.w_hat,
            Self::Age => r.remote_age_ms,
            Self::Mode => match r.mode {
                Mode::Tracking => 0.0,
                Mode::Resuming => 1.0,
                Mode::LinkLost => 2.0,
                Mode::Faulted => 3.0,
            },
            Self::Theta(rule, j) => r.theta[(rule, j)],
        }
    }

    fn all() -> impl Iterator<Item = Self> {
        (0..JOINTS)
            .flat_map(|j| {
                [Self::Q(j), Self::Reference(j), Self::E(j), Self::Tau(j), Self::S(j), Self::FExt(j)]
            })
            .chain([Self::WHat, Self::Age, Self::Mode])
            .chain((0..RULES).flat_map(|r| (0..JOINTS).map(move |j| Self::Theta(r, j))))
    }
}

/// One quantity's envelope: per time bucket its lowest and highest finite
/// value, in time order.
#[derive(Debug, Clone, Default)]
struct Envelope {
    points: Vec<(f64, f64)>,
    lo: Option<(f64, f64)>,
    hi: Option<(f64, f64)>,
}

impl Envelope {
    fn add(&mut self, t: f64, v: f64) {
        if !v.is_finite() {
            return;
        }
        if self.lo.is_none_or(|(_, l)| v < l) {
            self.lo = Some((t, v));
        }
        if self.hi.is_none_or(|(_, h)| v > h) {
            self.hi = Some((t, v));
        }
    }

    fn close(&mut self) {
        match (self.lo.take(), self.hi.take()) {
            (Some(a), Some(b)) if a.0 == b.0 => self.points.push(a),
            (Some(a), Some(b)) => {
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                self.points.push(first);
                self.points.push(second);
            }
            _ => {}
        }
    }
}

/// One side's traces over a run.
#[derive(Debug, Clone)]
pub struct SideTraces {
    envelopes: Vec<Envelope>,
    bucket_ticks: u64,
    in_bucket: u64,
    /// The side's outside torque was ever non-zero (for the slave: contact).
    pub contact: bool,
}

impl SideTraces {
    fn new(ticks: u64) -> Self {
        Self {
            envelopes: vec![Envelope::default(); Quantity::COUNT],
            bucket_ticks: ticks.div_ceil(BUCKETS).max(1),
            in_bucket: 0,
            contact: false,
        }
    }

    /// Adds one tick's record.
    pub fn observe(&mut self, r: &TickRecord<JOINTS>) {
        for q in Quantity::all() {
            self.envelopes[q.index()].add(r.t_s, q.of(r));
        }
        self.contact |= r.f_ext.iter().any(|f| *f != 0.0);
        self.in_bucket += 1;
        if self.in_bucket == self.bucket_ticks {
            self.close();
        }
    }

    fn close(&mut self) {
        self.envelopes.iter_mut().for_each(Envelope::close);
        self.in_bucket = 0;
    }

    /// The points of `q` (after [`Traces::finish`]).
    pub fn points(&self, q: Quantity) -> &[(f64, f64)] {
        &self.envelopes[q.index()].points
    }

    fn has(&self, q: Quantity) -> bool {
        !self.points(q).is_empty()
    }
}

/// Both sides' traces over a run.
#[derive(Debug, Clone)]
pub struct Traces {
    /// The master's.
    pub master: SideTraces,
    /// The slave's.
    pub slave: SideTraces,
}

impl Traces {
    /// Traces for a run of `ticks` ticks.
    pub fn new(ticks: u64) -> Self {
        Self { master: SideTraces::new(ticks), slave: SideTraces::new(ticks) }
    }

    /// Closes the last buckets.
    pub fn finish(&mut self) {
        self.master.close();
        self.slave.close();
    }

    fn side(&self, role: Role) -> &SideTraces {
        match role {
            Role::Master => &self.master,
            Role::Slave => &self.slave,
        }
    }
}

/// One figure to draw: its file stem, its caption, and its plot.
#[derive(Debug)]
pub struct Figure {
    /// File stem (`<stem>.svg`, `<stem>.png`).
    pub stem: String,
    /// Caption (also the plot's title).
    pub caption: String,
    /// The plot.
    pub plot: Plot<'static>,
}

/// A line of a figure: which run (label), which side, which quantity.
struct Line<'a> {
    label: String,
    traces: &'a Traces,
    side: Role,
    quantity: Quantity,
}

fn figure(stem: &str, caption: &str, y_label: &str, lines: Vec<Line<'_>>) -> Option<Figure> {
    let series: Vec<Series> = lines
        .into_iter()
        .filter(|l| l.traces.side(l.side).has(l.quantity))
        .map(|l| Series { label: l.label, points: l.traces.side(l.side).points(l.quantity).to_vec() })
        .collect();
    (!series.is_empty()).then(|| Figure {
        stem: stem.into(),
        caption: caption.into(),
        plot: Plot::Lines {
            title: caption.into(),
            x_label: "time (s)".into(),
            y_label: y_label.into(),
            log_y: false,
            series,
            references: Vec::new(),
        },
    })
}

/// Lines of quantity `q(j)` for both joints of one side of one run.
fn joints<'a>(label: &str, t: &'a Traces, side: Role, q: fn(usize) -> Quantity) -> Vec<Line<'a>> {
    (0..JOINTS)
        .map(|j| Line { label: format!("{label}{}", j + 1), traces: t, side, quantity: q(j) })
        .collect()
}

/// The figures of one run: the paper's set for each side and joint, the
/// positions with the delayed references, contact and, for `runtime` runs,
/// the achieved delay and the safety states.
pub fn run_figures(t: &Traces, runtime: bool) -> Vec<Figure> {
    let mut out = Vec::new();
    out.extend(figure(
        "human_force",
        "The human's force on the master, F_h",
        "torque (N m)",
        joints("F_h", t, Role::Master, Quantity::FExt),
    ));
    for role in [Role::Master, Role::Slave] {
        let side = role.name();
        out.extend(figure(
            &format!("{side}_errors"),
            &format!("The position tracking errors at {side} side"),
            "position error (rad)",
            joints("e", t, role, Quantity::E),
        ));
        out.extend(figure(
            &format!("{side}_torques"),
            &format!("The control torque of {side}"),
            "torque (N m)",
            joints("tau", t, role, Quantity::Tau),
        ));
        out.extend(figure(
            &format!("{side}_sliding_surface"),
            &format!("The values of the sliding mode surface at {side} side"),
            "s",
            joints("s", t, role, Quantity::S),
        ));
        out.extend(figure(
            &format!("{side}_fuzzy_weights"),
            &format!("The values of the fuzzy tuning parameters at {side} side"),
            "theta",
            (0..RULES)
                .flat_map(|r| {
                    (0..JOINTS).map(move |j| Line {
                        label: format!("rule {} joint {}", r + 1, j + 1),
                        traces: t,
                        side: role,
                        quantity: Quantity::Theta(r, j),
                    })
                })
                .collect(),
        ));
        out.extend(figure(
            &format!("{side}_upper_bound"),
            &format!("The upper bound at {side} side, w_hat"),
            "w_hat (N m)",
            vec![Line { label: "w_hat".into(), traces: t, side: role, quantity: Quantity::WHat }],
        ));
    }
    for j in 0..JOINTS {
        let l = |label: &str, side: Role, quantity: Quantity| Line {
            label: label.into(),
            traces: t,
            side,
            quantity,
        };
        out.extend(figure(
            &format!("positions_joint{}", j + 1),
            &format!("Joint {}: the arms and the delayed reference each controller saw", j + 1),
            "angle (rad)",
            vec![
                l("master q", Role::Master, Quantity::Q(j)),
                l("slave q", Role::Slave, Quantity::Q(j)),
                l("slave as the master saw it", Role::Master, Quantity::Reference(j)),
                l("master as the slave saw it", Role::Slave, Quantity::Reference(j)),
            ],
        ));
    }
    if t.slave.contact {
        out.extend(figure(
            "environment_torque",
            "The environment's torque on the slave, F_e (contact)",
            "torque (N m)",
            joints("F_e", t, Role::Slave, Quantity::FExt),
        ));
    }
    if runtime {
        out.extend(figure(
            "achieved_delay",
            "The age of the remote sample each tick used (the achieved delay)",
            "age (ms)",
            vec![
                Line { label: "master (s2m)".into(), traces: t, side: Role::Master, quantity: Quantity::Age },
                Line { label: "slave (m2s)".into(), traces: t, side: Role::Slave, quantity: Quantity::Age },
            ],
        ));
        out.extend(figure(
            "safety_states",
            "Each side's state: 0 tracking, 1 resuming, 2 link lost, 3 faulted",
            "state",
            vec![
                Line { label: "master".into(), traces: t, side: Role::Master, quantity: Quantity::Mode },
                Line { label: "slave".into(), traces: t, side: Role::Slave, quantity: Quantity::Mode },
            ],
        ));
    }
    out
}

/// The channel's figure: the achieved delay of every released sample (release
/// minus the sender's tick time, ms) over its send time, per direction, each
/// direction's `(send time s, delay ms)` points decimated like the traces.
pub fn channel_delay_figure(directions: [(&str, Vec<(f64, f64)>); 2], ticks: u64) -> Option<Figure> {
    let series: Vec<Series> = directions
        .into_iter()
        .filter(|(_, pts)| !pts.is_empty())
        .map(|(label, mut pts)| {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let per = (pts.len() as u64).div_ceil(BUCKETS).max(1).min(ticks.max(1)) as usize;
            let mut env = Envelope::default();
            for chunk in pts.chunks(per) {
                chunk.iter().for_each(|(t, v)| env.add(*t, *v));
                env.close();
            }
            Series { label: label.to_string(), points: env.points }
        })
        .collect();
    (!series.is_empty()).then(|| Figure {
        stem: "channel_delay".into(),
        caption: "The achieved delay of every sample through the channel, by its send time".into(),
        plot: Plot::Lines {
            title: "The achieved delay of every sample through the channel, by its send time".into(),
            x_label: "send time (s)".into(),
            y_label: "delay (ms)".into(),
            log_y: false,
            series,
            references: Vec::new(),
        },
    })
}

/// Comparison figures: every run's line of each quantity on one axis, one
/// figure per side, quantity and joint.
pub fn comparison_figures(runs: &[(String, &Traces)]) -> Vec<Figure> {
    let mut out = Vec::new();
    for role in [Role::Master, Role::Slave] {
        let side = role.name();
        for j in 0..JOINTS {
            for (what, name, unit, q) in [
                ("errors", "position tracking error", "position error (rad)", Quantity::E(j)),
                ("torques", "control torque", "torque (N m)", Quantity::Tau(j)),
            ] {
                let lines = runs
                    .iter()
                    .map(|(label, t)| Line { label: label.clone(), traces: t, side: role, quantity: q })
                    .collect();
                out.extend(figure(
                    &format!("compare_{side}_{what}_joint{}", j + 1),
                    &format!("The {name} at {side} side, joint {}", j + 1),
                    unit,
                    lines,
                ));
            }
        }
    }
    out
}

/// Draws every figure into `dir` as SVG and PNG; returns `(stem, caption)`
/// of each, in order.
pub fn write(dir: &Path, figures: &[Figure]) -> Result<Vec<(String, String)>> {
    for f in figures {
        save(dir, &f.stem, &f.plot)?;
    }
    Ok(figures.iter().map(|f| (f.stem.clone(), f.caption.clone())).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_envelope_keeps_each_buckets_extremes_in_time_order() {
        let mut e = Envelope::default();
        for (t, v) in [(0.0, 1.0), (1.0, 5.0), (2.0, -3.0), (3.0, f64::NAN)] {
            e.add(t, v);
        }
        e.close();
        e.add(4.0, 2.0);
        e.close();
        e.close();
        assert_eq!(e.points, vec![(1.0, 5.0), (2.0, -3.0), (4.0, 2.0)]);
    }

    #[test]
    fn traces_are_bounded_whatever_the_run_length() {
        let mut t = SideTraces::new(1_000_000);
        let mut r = TickRecord::<2> {
            k: 0,
            t_s: 0.0,
            q: Default::default(),
            qd: Default::default(),
            qdd: Default::default(),
            tau: Default::default(),
            e: Default::default(),
            ed: Default::default(),
            s: Default::default(),
            w_hat: 0.0,
            theta: Default::default(),
            mode: Mode::Tracking,
            events: Default::default(),
            f_ext: Default::default(),
            remote_age_ms: 0.0,
            held: false,
            plant_behind_ticks: 0,
        };
        for k in 0..1_000_000u64 {
            r.k = k;
            r.t_s = k as f64 * 1e-3;
            r.e[0] = (k as f64 * 1e-3).sin();
            r.e[1] = if k == 123_456 { 9.0 } else { 0.0 };
            t.observe(&r);
        }
        t.close();
        assert!(t.points(Quantity::E(0)).len() <= 2 * BUCKETS as usize);
        // A one-tick spike survives the decimation.
        assert!(t.points(Quantity::E(1)).iter().any(|p| p.1 == 9.0));
        assert!(!t.contact);
    }
}
