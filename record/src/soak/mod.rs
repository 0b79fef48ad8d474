//! `soak.json`: the typed report a soak writes and `teleop report` reads back,
//! and the soak's analysis of its logs ([`analysis`]), cyclictest's results
//! beside it ([`cyclictest`]), the host it ran on ([`host`]), each process's
//! resources ([`resources`]) and the report's text tables ([`tables`]).

pub mod analysis;
pub mod cyclictest;
pub mod host;
pub mod resources;
pub mod tables;

use anyhow::{Result, anyhow};
use base64::Engine;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use serde::{Deserialize, Serialize};
use teleop_common::telemetry::{LogHeader, RunEnd};
use teleop_common::vocab::{PerDirection, PerRole};

use crate::timing::{LoopEnd, Quantiles, histogram_quantiles};
use cyclictest::CyclictestResult;
use resources::Resources;

/// The version of `soak.json`'s layout; bump on any change a reader must know of.
pub const SOAK_SCHEMA_VERSION: u32 = 1;

/// One latency histogram: its quantiles and the histogram itself.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "HistJson")]
pub struct Hist {
    /// p50/p99/p99.9/max (µs).
    pub quantiles: Option<Quantiles>,
    /// hdrhistogram V2 + deflate, base64 (values in ns).
    pub hdr_v2_deflate_base64: String,
    /// The histogram, for the plots.
    #[serde(skip)]
    pub hdr: Histogram<u64>,
}

/// A [`Hist`] as `soak.json` holds it; the histogram is decoded from its base64.
#[derive(Deserialize)]
struct HistJson {
    quantiles: Option<Quantiles>,
    hdr_v2_deflate_base64: String,
}

impl TryFrom<HistJson> for Hist {
    type Error = String;
    fn try_from(j: HistJson) -> Result<Self, String> {
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&j.hdr_v2_deflate_base64)
            .map_err(|e| format!("hdr_v2_deflate_base64: {e}"))?;
        let hdr = hdrhistogram::serialization::Deserializer::new()
            .deserialize(&mut bytes.as_slice())
            .map_err(|e| format!("hdr_v2_deflate_base64: {e:?}"))?;
        Ok(Self { quantiles: j.quantiles, hdr_v2_deflate_base64: j.hdr_v2_deflate_base64, hdr })
    }
}

pub fn hist(values_ns: impl Iterator<Item = i64>) -> Result<Hist> {
    let mut h = Histogram::<u64>::new(3)?;
    for v in values_ns {
        let _ = h.record(v.max(0) as u64);
    }
    hist_of(h)
}

pub fn hist_of(h: Histogram<u64>) -> Result<Hist> {
    let mut bytes = Vec::new();
    V2DeflateSerializer::new()
        .serialize(&h, &mut bytes)
        .map_err(|e| anyhow!("serialising a histogram: {e:?}"))?;
    Ok(Hist {
        quantiles: histogram_quantiles(&h),
        hdr_v2_deflate_base64: base64::engine::general_purpose::STANDARD.encode(bytes),
        hdr: h,
    })
}

/// Latency over one interval of the run (µs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Interval {
    /// Start of the interval since the run's epoch (s).
    pub t_s: f64,
    /// Samples in it.
    pub count: u64,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Largest (µs).
    pub max_us: f64,
    /// Deadlines missed in it (sides only; 0 for the channel).
    pub missed: u64,
}

/// p50 and p99 of the first and last tenth of a run (µs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Drift {
    /// First tenth.
    pub first_tenth: Option<Quantiles>,
    /// Last tenth.
    pub last_tenth: Option<Quantiles>,
}

/// One of a side's worst wake-ups, and who else was late at the same time. When
/// another Teleop process was held off as long, the stall was outside this
/// loop: a loop that is late to wake was not running, and a stopped vCPU or the
/// host stops every process queued on it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WorstWake {
    /// The deadline it woke for, since the run's epoch (s).
    pub t_s: f64,
    /// How late (µs).
    pub latency_us: f64,
    /// Periods it missed.
    pub missed: u64,
    /// The other side's latest wake-up whose deadline fell in the window
    /// `t ± latency` (µs).
    pub other_side_us: f64,
    /// The channel's largest delay error of samples due in that window (µs).
    pub channel_error_us: f64,
    /// The other side or the channel was at least half as late at the same
    /// moment: a stall shared by processes, not this loop's own.
    pub shared: bool,
}

/// One side over the soak.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SideSoak {
    /// Ticks run.
    pub ticks: u64,
    /// Deadlines missed.
    pub missed_ticks: u64,
    /// Missed deadlines per million ticks.
    pub missed_per_million: f64,
    /// Tick indices after which periods were missed (the first 1000).
    pub missed_at_tick: Vec<u64>,
    /// The same as times since the run's epoch (s).
    pub missed_at_s: Vec<f64>,
    /// Wake-up latency.
    pub wake_latency: Hist,
    /// Period between consecutive wake-ups.
    pub period: Hist,
    /// Wake-up to publish.
    pub compute: Hist,
    /// Wake latency drift.
    pub wake_latency_drift: Drift,
    /// Wake latency and misses per interval (`interval_s` of the report).
    pub per_interval: Vec<Interval>,
    /// The worst wake-ups and who else was late then.
    pub worst_wake_ups: Vec<WorstWake>,
    /// How it ended and what it used.
    #[serde(flatten)]
    pub process: ProcessSoak,
}

/// One direction through the channel over the soak.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DirectionSoak {
    /// Samples taken in.
    pub samples_in: u64,
    /// Samples released.
    pub samples_out: u64,
    /// Samples still held when both sides had ended (due after the end).
    #[serde(default)]
    pub undelivered_at_end: u64,
    /// Sequence numbers the sender never published (held ticks) or lost.
    pub sequence_gaps: u64,
    /// Gaps not explained by held ticks: lost.
    pub lost: u64,
    /// Extra copies.
    pub duplicated: u64,
    /// Release minus due time.
    pub delay_error: Hist,
    /// Delay error per interval.
    pub per_interval: Vec<Interval>,
}

/// The channel process over the soak.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChannelSoak {
    /// Samples released.
    pub released: u64,
    /// How it ended and what it used.
    #[serde(flatten)]
    pub process: ProcessSoak,
}

/// What every one of the three processes reports: how its loop ended (the same
/// [`LoopEnd`] a run's summary gives) and its resources.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProcessSoak {
    /// Allocations, dropped telemetry, settings in force, end.
    #[serde(flatten)]
    pub end: LoopEnd,
    /// Memory and CPU.
    pub resources: Resources,
}

impl ProcessSoak {
    pub(crate) fn new(header: Option<&LogHeader>, end: Option<&RunEnd>, resources: Resources) -> Self {
        Self { end: LoopEnd::new(header, end), resources }
    }
}

/// Teleop's wake-latency percentiles over cyclictest's.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Ratios {
    /// p50 ratio.
    pub p50: Option<f64>,
    /// p99 ratio.
    pub p99: Option<f64>,
    /// p99.9 ratio.
    pub p999: Option<f64>,
    /// max ratio.
    pub max: Option<f64>,
}

/// `--baseline`: cyclictest's run and the ratios, or why it was skipped.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
// Built once per soak: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
pub enum Baseline {
    /// cyclictest ran.
    Ran {
        /// Its percentiles.
        cyclictest: CyclictestResult,
        /// Per side, Teleop over cyclictest.
        ratios: PerRole<Ratios>,
    },
    /// It could not run.
    Skipped {
        /// Why, and how to install it.
        skipped: String,
    },
}

/// The whole `soak.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SoakReport {
    /// [`SOAK_SCHEMA_VERSION`] (0 in files written before it existed).
    #[serde(default)]
    pub schema_version: u32,
    /// The soak's run id (its logs' and `process.json`'s).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub run_id: String,
    /// Requested duration (s).
    pub duration_s: f64,
    /// What the sides ran (s, the later side's last tick): `duration_s` unless
    /// the soak was stopped early (Ctrl-C) or a side died.
    #[serde(default)]
    pub ran_s: f64,
    /// True when it ran less than `duration_s` (interrupted, or a side ended
    /// early): every figure covers `ran_s` only.
    #[serde(default)]
    pub stopped_early: bool,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Instance.
    pub instance: String,
    /// Width of the `per_interval` series (s).
    pub interval_s: f64,
    /// Master and slave.
    pub sides: PerRole<SideSoak>,
    /// The channel's settings, end and resources.
    pub channel: ChannelSoak,
    /// Per direction.
    pub directions: PerDirection<DirectionSoak>,
    /// cyclictest beside it (`--baseline`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<Baseline>,
    /// Per side: did each tick act on the remote sample the virtual clock
    /// gives it (MODEL §7 "Real time"); none for logs before format 9.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeliness: Option<PerRole<crate::timeliness::Timeliness>>,
    /// The runs of held ticks, who held, their phases, a periodic pattern.
    #[serde(default)]
    pub stalls: crate::timeliness::StallReport,
    /// The machine it ran on and what else kept it busy (none when rebuilt
    /// from logs without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<host::HostInfo>,
    /// Pass or fail, and why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<SoakVerdict>,
}

/// A soak's verdict: it passes when every side's held ticks per million are
/// within the limit and nothing was lost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SoakVerdict {
    /// True when it passed.
    pub pass: bool,
    /// The limit on held ticks per million ticks, per side.
    pub max_missed_per_million: f64,
    /// Where the limit came from: `--max-missed-per-million`, `baseline`
    /// (cyclictest's late-by-a-period rate in the same sitting) or `default`.
    pub limit_from: String,
    /// Why it failed (empty when it passed).
    pub reasons: Vec<String>,
}

/// The held-tick limit when neither `--max-missed-per-million` nor a baseline
/// gives one (per million ticks).
pub const DEFAULT_MAX_MISSED_PER_MILLION: f64 = 2000.0;

impl SoakVerdict {
    /// Judges `report` against `limit` (given, or else the baseline's rate, or
    /// else [`DEFAULT_MAX_MISSED_PER_MILLION`]).
    pub fn of(report: &SoakReport, limit: Option<f64>) -> Self {
        let baseline = match &report.baseline {
            Some(Baseline::Ran { cyclictest, .. }) => Some(cyclictest.late_by_a_period_per_million),
            _ => None,
        };
        let (max, from) = match (limit, baseline) {
            (Some(l), _) => (l, "--max-missed-per-million"),
            (None, Some(b)) => (b, "baseline"),
            (None, None) => (DEFAULT_MAX_MISSED_PER_MILLION, "default"),
        };
        let mut reasons = Vec::new();
        for (role, s) in report.sides.iter() {
            if s.missed_per_million > max {
                reasons.push(format!(
                    "{} held {} ticks, {:.1} per million, over the limit of {max:.1} ({from})",
                    role.name(),
                    s.missed_ticks,
                    s.missed_per_million
                ));
            }
        }
        for (d, x) in report.directions.iter() {
            if x.lost > 0 {
                reasons.push(format!("{}: {} sample(s) lost", d.name(), x.lost));
            }
        }
        Self { pass: reasons.is_empty(), max_missed_per_million: max, limit_from: from.into(), reasons }
    }
}

/// Writes `dir/soak.json` atomically.
pub fn write(dir: &std::path::Path, report: &SoakReport) -> Result<()> {
    use anyhow::Context as _;
    crate::dir::write_atomic(&dir.join(crate::dir::SOAK), serde_json::to_string_pretty(report)? + "\n")
        .context("writing soak.json")
}
