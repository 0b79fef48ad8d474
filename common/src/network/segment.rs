//! A stretch of one direction under one profile: where the profile came from
//! and what it promises (`summary.json` `network`).

use bincode::{Decode, Encode};
use serde::{Deserialize, Serialize};

use super::profile::{BaseDelay, Ordering, Profile};

/// Where a segment's profile came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Encode, Decode)]
#[serde(rename_all = "snake_case")]
pub enum SegmentSource {
    /// The scenario's network as run (with `--tm`, `--ts` or `--profile`
    /// applied): in force from tick 0.
    Scenario,
    /// An entry of the scenario's `[[channel.schedule]]`.
    Schedule,
    /// A `teleop profile set` while the run went on.
    LiveSwap,
}

impl SegmentSource {
    /// The name `summary.json` and the tables use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Scenario => "scenario",
            Self::Schedule => "schedule",
            Self::LiveSwap => "live_swap",
        }
    }
}

/// What a profile promises: the figures a segment's achieved delay and loss
/// are compared with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfiguredLink {
    /// The smallest base delay (ms): a constant's delay, a sinusoid's mean
    /// minus its amplitude, a schedule's or a trace's least.
    pub base_delay_min_ms: f64,
    /// The largest base delay (ms).
    pub base_delay_max_ms: f64,
    /// The jitter's standard deviation (ms); 0 without jitter.
    pub jitter_std_dev_ms: f64,
    /// The stationary loss rate (a trace: the share of its time that lost rows hold).
    pub loss_rate: f64,
    /// The mean loss burst (samples), where it has a closed form.
    pub mean_loss_burst: Option<f64>,
    /// Probability that a sample is delivered twice.
    pub duplicate_rate: f64,
    /// `fifo` or `free`.
    pub ordering: String,
    /// A replayed trace (its rows replace delay, jitter and loss).
    pub trace: bool,
}

impl ConfiguredLink {
    /// The figures of `p`.
    pub fn of(p: &Profile) -> Self {
        let (lo, hi, loss) = match &p.trace {
            Some(trace) => {
                let d = trace.rows().iter().map(|r| r.delay_s);
                (d.clone().fold(f64::INFINITY, f64::min), d.fold(0.0, f64::max), trace.lost_share())
            }
            None => {
                let (lo, hi) = match &p.delay {
                    BaseDelay::Constant(d) => (*d, *d),
                    BaseDelay::Sinusoid { mean_s, amplitude_s, .. } => {
                        (mean_s - amplitude_s.abs(), mean_s + amplitude_s.abs())
                    }
                    BaseDelay::Schedule(points) => (
                        points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
                        points.iter().map(|p| p.1).fold(0.0, f64::max),
                    ),
                };
                (lo, hi, p.loss.expected_rate())
            }
        };
        Self {
            base_delay_min_ms: lo * 1e3,
            base_delay_max_ms: hi * 1e3,
            jitter_std_dev_ms: if p.trace.is_some() {
                0.0
            } else {
                p.jitter.map_or(0.0, |j| j.std_dev_s() * 1e3)
            },
            loss_rate: loss,
            mean_loss_burst: if p.trace.is_some() { None } else { p.loss.expected_burst() },
            duplicate_rate: p.duplicate,
            ordering: match p.ordering {
                Ordering::Fifo => "fifo".into(),
                Ordering::Free => "free".into(),
            },
            trace: p.trace.is_some(),
        }
    }

    /// The base delay in words: `600 ms` or `5–95 ms`, with `± 3 ms` of jitter.
    pub fn delay_words(&self) -> String {
        let base = if self.base_delay_min_ms == self.base_delay_max_ms {
            format!("{} ms", self.base_delay_min_ms)
        } else {
            format!("{}–{} ms", self.base_delay_min_ms, self.base_delay_max_ms)
        };
        if self.jitter_std_dev_ms > 0.0 { format!("{base} sd {} ms", self.jitter_std_dev_ms) } else { base }
    }
}

/// One line of `channel.swaps.jsonl`: a live swap the channel's control thread
/// was asked for, accepted or refused (written outside the loop).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwapRecord {
    /// The swap's id: when it was accepted or refused (ns, CLOCK_MONOTONIC);
    /// the channel's `Segment` log entry names it.
    pub id: u64,
    /// What was asked for (a library name or a file).
    pub request: String,
    /// `m2s`, `s2m` or both.
    pub directions: Vec<String>,
    /// The loaded profile's name (accepted swaps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    /// Its description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// What it promises.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub configured: Option<ConfiguredLink>,
    /// Why it was refused (refused swaps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The file the channel's control thread appends its [`SwapRecord`]s to, in
/// the run's output directory.
pub const SWAPS_FILE: &str = "channel.swaps.jsonl";
