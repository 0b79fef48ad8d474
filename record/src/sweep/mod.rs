//! A sweep's record: its spec ([`spec`]: the points a spec file names), each
//! point's result ([`PointResult`], `points/<index>.json`), and the sweep's
//! tables ([`output`]: `sweep.csv`, `sweep.json`, the ranking). The figures
//! and `sweep.html` are drawn by `teleop_viz::sweep`.

pub mod behaviour;
pub mod output;
pub mod spec;

use serde::{Deserialize, Serialize};

use crate::summary::Summary;
use spec::Point;

/// How a sweep point ended (MODEL §10: [`behaviour::classify`]), from the
/// best to the worst.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointOutcome {
    /// Every |e| settled before the end.
    Settled,
    /// Bounded and decaying: it would settle later.
    Converging,
    /// Bounded, not decaying.
    Oscillating,
    /// The error's envelope grows.
    Unstable,
    /// At the torque limit too much of the run.
    Saturated,
    /// Non-finite, or beyond the arm's range.
    Diverged,
    /// A fault (or an interruption) ended it.
    Faulted,
}

impl PointOutcome {
    /// Every class, best first.
    pub const ALL: [Self; 7] = [
        Self::Settled,
        Self::Converging,
        Self::Oscillating,
        Self::Unstable,
        Self::Saturated,
        Self::Diverged,
        Self::Faulted,
    ];

    /// Its name (the CSV's and the page's).
    pub fn name(self) -> &'static str {
        match self {
            Self::Settled => "settled",
            Self::Converging => "converging",
            Self::Oscillating => "oscillating",
            Self::Unstable => "unstable",
            Self::Saturated => "saturated",
            Self::Diverged => "diverged",
            Self::Faulted => "faulted",
        }
    }

    /// Settled or converging: inside the stable region.
    pub fn is_stable(self) -> bool {
        matches!(self, Self::Settled | Self::Converging)
    }
}

impl std::fmt::Display for PointOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One point's result: its parameters and the figures of its summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Its index (its row).
    pub index: usize,
    /// The controller (`nftsm`, or `dff/nftsm` for a mixed base).
    pub controller: String,
    /// Each axis's value, as TOML writes it.
    pub values: Vec<String>,
    /// How the point ended.
    pub outcome: PointOutcome,
    /// Settle time (s).
    pub settle_time_s: Option<f64>,
    /// `converging`: the error envelope's fitted decay rate (1/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decay_rate_per_s: Option<f64>,
    /// `converging`: when it would settle (s), from the fitted envelope.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub predicted_settle_s: Option<f64>,
    /// `∫|e| dt` `[em1, em2, es1, es2]` (rad s).
    pub iae: Vec<f64>,
    /// `max |e|` (rad).
    pub max_abs_err: Vec<f64>,
    /// `max |tau|` (N m).
    pub max_abs_tau: Vec<f64>,
    /// Theorem 2's `T` for the pair (s), where it applies.
    pub theorem2_s: Option<f64>,
    /// Link losses of both sides.
    pub link_losses: usize,
    /// The longer of the two sides' time in the safe state (s).
    pub time_in_safe_state_s: f64,
    /// The sweep it belongs to ([`spec::Spec::identity`]); empty in points written
    /// before sweeps had one.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub sweep: String,
}

impl PointResult {
    /// The settle time of a `settled` point (`None` for any other outcome:
    /// an unstable run whose `|e|` dipped under the threshold at its very end
    /// has a settle time in its summary, but did not settle, MODEL §10).
    pub fn settled_at(&self) -> Option<f64> {
        self.settle_time_s.filter(|_| self.outcome == PointOutcome::Settled)
    }

    /// The result of point `p` from its summary (classified by
    /// [`behaviour::classify`] over the point's scenario's duration).
    pub fn new(p: &Point, s: &Summary) -> Self {
        let b = behaviour::classify(s, p.scenario.duration_s, teleop_common::metrics::SETTLE_THRESHOLD_RAD);
        Self {
            index: p.index,
            controller: s.controller_label(),
            values: p.values.iter().map(|v| v.to_string()).collect(),
            outcome: b.outcome,
            settle_time_s: s.settle_time_s,
            decay_rate_per_s: b.decay_rate_per_s,
            predicted_settle_s: b.predicted_settle_s,
            iae: s.iae.clone(),
            max_abs_err: s.max_abs_err.clone(),
            max_abs_tau: s.max_abs_tau.clone(),
            theorem2_s: s.theorem2.as_ref().map(|t| t.predicted_total_s),
            link_losses: s.safety.link_losses(),
            time_in_safe_state_s: s
                .safety
                .master
                .time_in_safe_state_s
                .max(s.safety.slave.time_in_safe_state_s),
            sweep: String::new(),
        }
    }

    /// `sum(iae)` (rad s).
    pub fn iae_total(&self) -> f64 {
        self.iae.iter().sum()
    }

    /// `max(max_abs_err)` (rad).
    pub fn max_err(&self) -> f64 {
        self.max_abs_err.iter().copied().fold(f64::NAN, f64::max)
    }

    /// `max(max_abs_tau)` (N m).
    pub fn max_tau(&self) -> f64 {
        self.max_abs_tau.iter().copied().fold(f64::NAN, f64::max)
    }
}
