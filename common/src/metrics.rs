//! The figures of `summary.json`, accumulated tick by tick in constant memory so
//! the simulator and the runtime's log converter compute them the same way.
//!
//! Per-joint arrays are ordered master joints then slave joints:
//! `[em1, …, emN, es1, …, esN]`.

use crate::control::Role;
use crate::safety::{EventKind, LossCause, Mode, SafetyEvent};

use crate::tick::TickRecord;

/// The error below which a run counts as settled (rad), for `settle_time_s`.
pub const SETTLE_THRESHOLD_RAD: f64 = 0.02;

/// The `|s|` below which a joint counts as having reached its surface, for the
/// measured sliding time of Theorem 2 (MODEL §9).
pub const SURFACE_THRESHOLD: f64 = 0.01;

/// The first window of a [`PeakEnvelope`] (s).
pub const ENVELOPE_WINDOW_S: f64 = 0.25;

/// The most windows a [`PeakEnvelope`] keeps: past it, neighbours merge and
/// the window doubles.
pub const ENVELOPE_MAX_WINDOWS: usize = 64;

/// The peak `|e|` (every joint, both sides) of each window of a run: how the
/// error's envelope grows or decays, which the sweep's outcomes read (MODEL
/// §10). The windows start [`ENVELOPE_WINDOW_S`] long; when a run would need
/// more than [`ENVELOPE_MAX_WINDOWS`], neighbours merge (by their maximum) and
/// the window doubles, so the envelope is bounded whatever the run's length,
/// and it never allocates after it is made. A non-finite error is an infinite
/// peak.
#[derive(Debug, Clone, PartialEq)]
pub struct PeakEnvelope {
    window_ticks: u64,
    dt_s: f64,
    peaks: Vec<f64>,
}

impl PeakEnvelope {
    /// An empty envelope for ticks of `dt_s`.
    pub fn new(dt_s: f64) -> Self {
        Self {
            window_ticks: ((ENVELOPE_WINDOW_S / dt_s).round() as u64).max(1),
            dt_s,
            peaks: Vec::with_capacity(ENVELOPE_MAX_WINDOWS),
        }
    }

    /// Adds `|e|` = `v` at tick `k`.
    pub fn observe(&mut self, k: u64, v: f64) {
        let v = if v.is_nan() { f64::INFINITY } else { v.abs() };
        let mut i = (k / self.window_ticks) as usize;
        while i >= ENVELOPE_MAX_WINDOWS {
            self.merge();
            i = (k / self.window_ticks) as usize;
        }
        while self.peaks.len() <= i {
            self.peaks.push(0.0);
        }
        self.peaks[i] = self.peaks[i].max(v);
    }

    /// Neighbours merged, the window doubled (in place: no allocation).
    fn merge(&mut self) {
        let n = self.peaks.len().div_ceil(2);
        for i in 0..n {
            let b = self.peaks.get(2 * i + 1).copied().unwrap_or(0.0);
            self.peaks[i] = self.peaks[2 * i].max(b);
        }
        self.peaks.truncate(n);
        self.window_ticks *= 2;
    }

    /// The window's length (s).
    pub fn window_s(&self) -> f64 {
        self.window_ticks as f64 * self.dt_s
    }

    /// Each window's peak `|e|` (rad), from `t = 0`.
    pub fn peaks(&self) -> &[f64] {
        &self.peaks
    }
}

/// Where a joint first came within [`SURFACE_THRESHOLD`] of its surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceReached {
    /// Time (s).
    pub t_s: f64,
    /// The error `e` at that tick (rad).
    pub e: f64,
}

/// Running metrics of a two-sided run with `N` joints a side.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics<const N: usize> {
    dt_s: f64,
    /// Records observed per side.
    counts: [u64; 2],
    /// The last tick index observed (either side).
    last_k: Option<u64>,
    max_abs_err: [[f64; N]; 2],
    iae: [[f64; N]; 2],
    max_abs_tau: [[f64; N]; 2],
    /// The last tick at which some `|e| >= SETTLE_THRESHOLD_RAD`.
    last_unsettled: Option<u64>,
    surface_reached: [[Option<SurfaceReached>; N]; 2],
    final_q: [[f64; N]; 2],
    envelope: PeakEnvelope,
    max_abs_q: f64,
}

impl<const N: usize> RunMetrics<N> {
    /// Empty metrics for a run with tick length `dt_s`.
    pub fn new(dt_s: f64) -> Self {
        Self {
            dt_s,
            counts: [0; 2],
            last_k: None,
            max_abs_err: [[0.0; N]; 2],
            iae: [[0.0; N]; 2],
            max_abs_tau: [[0.0; N]; 2],
            last_unsettled: None,
            surface_reached: [[None; N]; 2],
            final_q: [[f64::NAN; N]; 2],
            envelope: PeakEnvelope::new(dt_s),
            max_abs_q: 0.0,
        }
    }

    /// Adds one tick of both sides. `iae` is the left Riemann sum `sum |e_k| dt`.
    pub fn observe(&mut self, master: &TickRecord<N>, slave: &TickRecord<N>) {
        self.observe_side(Role::Master, master);
        self.observe_side(Role::Slave, slave);
    }

    /// Adds one tick of one side. The runtime logs may lack ticks a side held
    /// after a missed deadline; each side counts its own.
    pub fn observe_side(&mut self, role: Role, r: &TickRecord<N>) {
        // Rows of the per-side arrays: master first, as in `summary.json`.
        let side = match role {
            Role::Master => 0,
            Role::Slave => 1,
        };
        let mut unsettled = false;
        let mut peak = 0.0_f64;
        for j in 0..N {
            let e = r.e[j].abs();
            peak = if e.is_nan() { f64::INFINITY } else { peak.max(e) };
            let q = r.q[j].abs();
            self.max_abs_q = if q.is_nan() { f64::INFINITY } else { self.max_abs_q.max(q) };
            self.max_abs_err[side][j] = self.max_abs_err[side][j].max(e);
            self.iae[side][j] += e * self.dt_s;
            self.max_abs_tau[side][j] = self.max_abs_tau[side][j].max(r.tau[j].abs());
            unsettled |= e >= SETTLE_THRESHOLD_RAD || !e.is_finite();
            if self.surface_reached[side][j].is_none() && r.s[j].abs() < SURFACE_THRESHOLD {
                self.surface_reached[side][j] = Some(SurfaceReached { t_s: r.t_s, e: r.e[j] });
            }
        }
        self.envelope.observe(r.k, peak);
        if unsettled {
            self.last_unsettled = Some(self.last_unsettled.map_or(r.k, |k| k.max(r.k)));
        }
        self.last_k = Some(self.last_k.map_or(r.k, |k| k.max(r.k)));
        self.counts[side] += 1;
    }

    /// Records the arms' positions at the end of the run (after the last tick's
    /// integration, `t = ticks dt`).
    pub fn finish(&mut self, master_q: [f64; N], slave_q: [f64; N]) {
        self.final_q = [master_q, slave_q];
    }

    /// Ticks observed (the larger of the two sides' counts).
    pub fn ticks(&self) -> u64 {
        self.counts[0].max(self.counts[1])
    }

    fn flat(a: &[[f64; N]; 2]) -> Vec<f64> {
        a.iter().flatten().copied().collect()
    }

    /// `max |e|` over the run, `[em…, es…]` (rad).
    pub fn max_abs_err(&self) -> Vec<f64> {
        Self::flat(&self.max_abs_err)
    }

    /// `∫ |e| dt`, `[em…, es…]` (rad s).
    pub fn iae(&self) -> Vec<f64> {
        Self::flat(&self.iae)
    }

    /// `max |tau|`, `[taum…, taus…]` (N m).
    pub fn max_abs_tau(&self) -> Vec<f64> {
        Self::flat(&self.max_abs_tau)
    }

    /// Final `q`, `[qm…, qs…]` (rad).
    pub fn final_q(&self) -> Vec<f64> {
        Self::flat(&self.final_q)
    }

    /// The time after which every `|e|` stays below [`SETTLE_THRESHOLD_RAD`]: 0 if it
    /// always was, `None` if it still is not at the last tick.
    pub fn settle_time_s(&self) -> Option<f64> {
        match (self.last_unsettled, self.last_k) {
            (None, _) => Some(0.0),
            (Some(k), Some(last)) if k >= last => None,
            (Some(k), _) => Some((k + 1) as f64 * self.dt_s),
        }
    }

    /// The peak `|e|` per window of the run ([`PeakEnvelope`]).
    pub fn envelope(&self) -> &PeakEnvelope {
        &self.envelope
    }

    /// The largest `|q|` of any joint of either arm (rad); infinite if one went
    /// non-finite.
    pub fn max_abs_q(&self) -> f64 {
        self.max_abs_q
    }

    /// Where each joint first reached its surface, `[m…, s…]`.
    pub fn surface_reached(&self) -> Vec<Option<SurfaceReached>> {
        self.surface_reached.iter().flatten().copied().collect()
    }
}

/// What the safety layer of one side did over a whole run (MODEL §7a): every
/// tick counts, also those after a fault (unlike the tracking figures).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SafetyTally {
    /// Ticks the side ran.
    pub ticks: u64,
    /// Every safety event, in order.
    pub events: Vec<SafetyEvent>,
    /// Each change of mode `(first tick, mode)`, from tick 0's.
    pub modes: Vec<(u64, Mode)>,
    /// Ticks in the safe state (link lost or faulted).
    pub safe_ticks: u64,
    /// Ticks at which some joint's applied torque was at the limit (clamped).
    pub torque_limited_ticks: u64,
    /// The largest detection latency of a timeout (ns): from the freshest
    /// sample's due time to the declaration.
    pub max_detection_latency_ns: Option<u64>,
    /// Ticks run on an outside plant's older state, its own not come (real
    /// time, issue 27).
    pub plant_late_ticks: u64,
    /// The most ticks such a state was behind.
    pub max_plant_behind_ticks: u64,
}

impl SafetyTally {
    /// Adds one tick of the side.
    pub fn observe<const N: usize>(&mut self, r: &TickRecord<N>, torque_limit_nm: f64) {
        self.ticks += 1;
        if self.modes.last().is_none_or(|(_, m)| *m != r.mode) {
            self.modes.push((r.k, r.mode));
        }
        self.safe_ticks += u64::from(r.mode.is_safe());
        if r.tau.iter().any(|t| t.abs() >= torque_limit_nm) {
            self.torque_limited_ticks += 1;
        }
        if !r.held && r.plant_behind_ticks > 0 {
            self.plant_late_ticks += 1;
            self.max_plant_behind_ticks = self.max_plant_behind_ticks.max(r.plant_behind_ticks);
        }
        for e in r.events.iter() {
            if let EventKind::LinkLost { cause: LossCause::Timeout, latency_ns } = e.kind {
                self.max_detection_latency_ns =
                    Some(self.max_detection_latency_ns.map_or(latency_ns, |m| m.max(latency_ns)));
            }
            self.events.push(*e);
        }
    }

    /// The first tick of a fault, if any.
    pub fn first_fault_tick(&self) -> Option<u64> {
        self.events.iter().find(|e| e.kind == EventKind::Faulted).map(|e| e.k)
    }
}
