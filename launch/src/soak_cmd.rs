//! `teleop soak`: the three processes for minutes or hours, the scenario's human
//! input repeating, with a live progress line and a `soak.json` of every loop's
//! timing (hdrhistogram, serialised), misses, losses, memory and CPU.
//!
//! The sides log timing only (a few dozen bytes a tick); the launcher follows the
//! logs while they grow for the live figures and samples each process's RSS and
//! CPU time from `/proc` once a second.

use std::cell::RefCell;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use base64::Engine;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::telemetry::{ChannelEntry, FrameReader, LogHeader, RunEnd, SideEntry, TickTiming};
use teleop_common::vocab::{ClockMode, Direction, PerDirection, PerProcess, PerRole, Process};

use crate::baseline::CyclictestResult;
use crate::cli::{RunArgs, SoakArgs, parse_duration_s};
use crate::logs::{Quantiles, SideLog, histogram_quantiles, read_side_log, scan_channel_log};
use crate::soak_plots::{LatencyHist, Plot, Reference, Series};

/// The version of `soak.json`'s layout; bump on any change a reader must know of.
pub const SOAK_SCHEMA_VERSION: u32 = 1;

/// How often the live figures and the /proc samples are taken.
const SAMPLE_EVERY: Duration = Duration::from_secs(1);

/// Follows a log as it grows, handing each new complete entry on (the one
/// log decoder, [`FrameReader`], keeps a frame that is not complete yet for the
/// next call).
#[derive(Debug)]
struct Tail {
    path: PathBuf,
    reader: Option<FrameReader<File>>,
    header_read: bool,
}

impl Tail {
    fn new(path: PathBuf) -> Self {
        Self { path, reader: None, header_read: false }
    }

    /// Decodes what was appended since the last call.
    fn update<T: bincode::Decode<()>>(&mut self, mut on_entry: impl FnMut(T)) {
        if self.reader.is_none() {
            // Not there yet, or shorter than its preamble: try again next time.
            self.reader = File::open(&self.path).ok().and_then(|f| FrameReader::new(f).ok());
        }
        let Some(r) = self.reader.as_mut() else { return };
        if !self.header_read {
            match r.header() {
                Ok(Some(_)) => self.header_read = true,
                _ => return,
            }
        }
        while let Ok(Some(e)) = r.next_entry::<T>() {
            on_entry(e);
        }
    }
}

/// The live figures of the progress line, from the three growing logs.
#[derive(Debug)]
struct Live {
    sides: PerRole<Tail>,
    channel: Tail,
    wake: PerRole<Histogram<u64>>,
    missed: PerRole<u64>,
    /// The last tick each side has logged.
    last_k: PerRole<u64>,
    /// Per direction: missing sequence numbers of gaps at ticks the sender has
    /// logged (so its held ticks are counted too), and gaps `(seq, missing)` the
    /// sender's log has not reached yet.
    gaps: PerDirection<u64>,
    pending: PerDirection<std::collections::VecDeque<(u64, u64)>>,
    delay_error: Histogram<u64>,
}

impl Live {
    fn new(out: &Path) -> Result<Self> {
        Ok(Self {
            sides: PerRole::from_fn(|r| Tail::new(out.join(format!("{}.tlog", r.name())))),
            channel: Tail::new(out.join("channel.tlog")),
            wake: PerRole { master: Histogram::new(3)?, slave: Histogram::new(3)? },
            missed: PerRole::default(),
            last_k: PerRole::default(),
            gaps: PerDirection::default(),
            pending: PerDirection::default(),
            delay_error: Histogram::new(3)?,
        })
    }

    fn update(&mut self) {
        for role in [Role::Master, Role::Slave] {
            let (wake, missed, last_k) =
                (&mut self.wake[role], &mut self.missed[role], &mut self.last_k[role]);
            self.sides[role].update(|e: SideEntry| {
                if let SideEntry::Timing(t) = e {
                    let _ = wake.record(t.wake_latency_ns.max(0) as u64);
                    *missed += t.missed_before;
                    *last_k = t.k;
                }
            });
        }
        let (pending, error) = (&mut self.pending, &mut self.delay_error);
        self.channel.update(|e: ChannelEntry| match e {
            ChannelEntry::Sample(s) => {
                let _ = error.record(s.release_ns.saturating_sub(s.due_ns));
            }
            ChannelEntry::Gap { direction, seq, missing } => {
                pending[direction].push_back((seq, missing));
            }
            _ => {}
        });
        // The logs are flushed at different moments: a gap counts once its
        // sender's log has reached it, so that held ticks never show as lost.
        for d in Direction::ALL {
            while let Some(&(seq, missing)) = self.pending[d].front() {
                if seq > self.last_k[d.sender()] {
                    break;
                }
                self.gaps[d] += missing;
                self.pending[d].pop_front();
            }
        }
    }

    /// Lost so far: sequence gaps a sender's held ticks do not explain.
    fn lost(&self) -> u64 {
        Direction::ALL.into_iter().map(|d| self.gaps[d].saturating_sub(self.missed[d.sender()])).sum()
    }

    fn message(&self) -> String {
        let mut msg = String::new();
        for role in [Role::Master, Role::Slave] {
            msg.push_str(&format!(
                "{} p99 {:.0} max {:.0} µs missed {} | ",
                role.name(),
                self.wake[role].value_at_quantile(0.99) as f64 / 1e3,
                self.wake[role].max() as f64 / 1e3,
                self.missed[role]
            ));
        }
        msg.push_str(&format!(
            "channel error p99 {:.0} µs | lost {}",
            self.delay_error.value_at_quantile(0.99) as f64 / 1e3,
            self.lost()
        ));
        msg
    }
}

/// RSS (KiB) and CPU time (s) of a process from /proc, if it is alive.
fn proc_sample(pid: u32) -> Option<(u64, f64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss =
        status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.split_whitespace().next()?.parse().ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start after ')'.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks_per_s = 100.0; // USER_HZ on Linux
    let cpu = (fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / ticks_per_s;
    Some((rss, cpu))
}

/// Memory and CPU of one process over the soak.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Resources {
    /// `[t_s, rss_kib, cpu_s]` once a second.
    pub samples: Vec<(f64, u64, f64)>,
    /// RSS at the first sample after warm-up (5 s) (KiB).
    pub rss_after_warmup_kib: Option<u64>,
    /// RSS at the last sample (KiB).
    pub rss_end_kib: Option<u64>,
    /// Growth from warm-up to the end (KiB).
    pub rss_growth_kib: Option<i64>,
    /// CPU time at the first and last sample (s).
    pub cpu_s: (f64, f64),
}

impl Resources {
    /// Fills the summary fields from the samples.
    fn summarise(mut self) -> Self {
        self.rss_after_warmup_kib =
            self.samples.iter().find(|s| s.0 >= 5.0).or(self.samples.first()).map(|s| s.1);
        self.rss_end_kib = self.samples.last().map(|s| s.1);
        self.rss_growth_kib =
            self.rss_after_warmup_kib.zip(self.rss_end_kib).map(|(a, b)| b as i64 - a as i64);
        self.cpu_s = (self.samples.first().map_or(0.0, |s| s.2), self.samples.last().map_or(0.0, |s| s.2));
        self
    }
}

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

fn hist(values_ns: impl Iterator<Item = i64>) -> Result<Hist> {
    let mut h = Histogram::<u64>::new(3)?;
    for v in values_ns {
        let _ = h.record(v.max(0) as u64);
    }
    hist_of(h)
}

fn hist_of(h: Histogram<u64>) -> Result<Hist> {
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

/// Cuts `(t_ns, value_ns, missed)` points, in time order, into intervals of a
/// fixed width with their quantiles, one point at a time.
#[derive(Debug)]
struct IntervalSeries {
    interval_s: f64,
    width_ns: u64,
    current: Option<u64>,
    h: Histogram<u64>,
    missed: u64,
    out: Vec<Interval>,
}

impl IntervalSeries {
    fn new(interval_s: f64) -> Result<Self> {
        Ok(Self {
            interval_s,
            width_ns: ((interval_s * 1e9) as u64).max(1),
            current: None,
            h: Histogram::new(3)?,
            missed: 0,
            out: Vec::new(),
        })
    }

    fn flush(&mut self) {
        if let (Some(index), Some(q)) = (self.current, histogram_quantiles(&self.h)) {
            self.out.push(Interval {
                t_s: index as f64 * self.interval_s,
                count: q.count,
                p50_us: q.p50,
                p99_us: q.p99,
                max_us: q.max,
                missed: self.missed,
            });
        }
        self.h.reset();
        self.missed = 0;
    }

    fn push(&mut self, t_ns: u64, value_ns: i64, missed: u64) {
        let index = t_ns / self.width_ns;
        if self.current.is_some_and(|c| c != index) {
            self.flush();
        }
        self.current = Some(index);
        let _ = self.h.record(value_ns.max(0) as u64);
        self.missed += missed;
    }

    fn finish(mut self) -> Vec<Interval> {
        self.flush();
        self.out
    }
}

/// The interval of the time series: a minute for runs of ten minutes or more,
/// else a tenth of the run (at least a second), so that short soaks still draw
/// a line.
pub fn interval_for(duration_s: f64) -> f64 {
    if duration_s >= 600.0 { 60.0 } else { (duration_s / 10.0).max(1.0).round() }
}

/// p50 and p99 of the first and last tenth of a run (µs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Drift {
    /// First tenth.
    pub first_tenth: Option<Quantiles>,
    /// Last tenth.
    pub last_tenth: Option<Quantiles>,
}

/// Worst wake-ups kept per side, each a distinct event.
const WORST: usize = 10;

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

/// The `WORST` largest wake latencies of `t`, at least 100 ms apart:
/// `(deadline_ns since the epoch, latency_ns, missed)`, largest first.
fn worst_wake_ups(t: &[TickTiming], period_ns: u64) -> Vec<(u64, i64, u64)> {
    let mut order: Vec<usize> = (0..t.len()).collect();
    order.sort_unstable_by_key(|&i| std::cmp::Reverse(t[i].wake_latency_ns));
    let mut kept: Vec<(u64, i64, u64)> = Vec::new();
    for i in order {
        if kept.len() == WORST {
            break;
        }
        let x = &t[i];
        let deadline = (x.k - x.missed_before) * period_ns;
        if kept.iter().all(|k| k.0.abs_diff(deadline) >= 100_000_000) {
            kept.push((deadline, x.wake_latency_ns, x.missed_before));
        }
    }
    kept
}

/// The largest wake latency of `t` whose deadline lies in `[from, to]` (ns).
fn max_latency_between(t: &[TickTiming], period_ns: u64, from: u64, to: u64) -> i64 {
    let start = t.partition_point(|x| (x.k - x.missed_before) * period_ns < from);
    t[start..]
        .iter()
        .take_while(|x| (x.k - x.missed_before) * period_ns <= to)
        .map(|x| x.wake_latency_ns)
        .max()
        .unwrap_or(0)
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

/// What every one of the three processes reports: its allocations, dropped
/// telemetry, settings, end and resources.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProcessSoak {
    /// Heap allocations by Teleop's own loop code after warm-up (telemetry
    /// included).
    pub loop_allocations: Option<u64>,
    /// Heap allocations inside iceoryx2's publish after warm-up (one per sample
    /// in 0.10), counted apart.
    pub transport_allocations: Option<u64>,
    /// Telemetry entries dropped because the writer fell behind.
    pub dropped_telemetry: Option<u64>,
    /// The real-time settings in force.
    pub realtime: Option<String>,
    /// The process ended in order.
    pub ended_in_order: bool,
    /// Memory and CPU.
    pub resources: Resources,
}

impl ProcessSoak {
    fn new(header: Option<&LogHeader>, end: Option<&RunEnd>, resources: Resources) -> Self {
        Self {
            loop_allocations: end.map(|e| e.loop_allocations - e.transport_allocations),
            transport_allocations: end.map(|e| e.transport_allocations),
            dropped_telemetry: end.map(|e| e.dropped_entries),
            realtime: header.map(|h| h.realtime.clone()),
            ended_in_order: end.is_some(),
            resources,
        }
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
    /// Requested duration (s).
    pub duration_s: f64,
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
}

fn quantiles_of(values: &[i64]) -> Option<Quantiles> {
    crate::logs::quantiles_us(values.iter().copied())
}

fn side_soak(
    log: &SideLog,
    t: &[TickTiming],
    period_ns: u64,
    interval_s: f64,
    resources: Resources,
) -> Result<SideSoak> {
    let wake: Vec<i64> = t.iter().map(|x| x.wake_latency_ns).collect();
    let period = t.windows(2).map(|w| {
        let dk = (w[1].k - w[0].k) as i64;
        dk * period_ns as i64 + w[1].wake_latency_ns - w[0].wake_latency_ns
    });
    let tenth = (wake.len() / 10).max(1);
    let missed_ticks: u64 = t.iter().map(|x| x.missed_before).sum();
    let ticks = t.len() as u64;
    Ok(SideSoak {
        ticks,
        missed_ticks,
        missed_per_million: missed_ticks as f64 * 1e6 / (ticks + missed_ticks).max(1) as f64,
        missed_at_tick: t.iter().filter(|x| x.missed_before > 0).map(|x| x.k).take(1000).collect(),
        missed_at_s: t
            .iter()
            .filter(|x| x.missed_before > 0)
            .map(|x| (x.k * period_ns) as f64 * 1e-9)
            .take(1000)
            .collect(),
        wake_latency: hist(wake.iter().copied())?,
        period: hist(period)?,
        compute: hist(t.iter().map(|x| x.compute_ns as i64))?,
        wake_latency_drift: Drift {
            first_tenth: quantiles_of(&wake[..tenth.min(wake.len())]),
            last_tenth: quantiles_of(&wake[wake.len().saturating_sub(tenth)..]),
        },
        per_interval: {
            let mut series = IntervalSeries::new(interval_s)?;
            for x in t {
                series.push(x.k * period_ns, x.wake_latency_ns, x.missed_before);
            }
            series.finish()
        },
        worst_wake_ups: Vec::new(),
        process: ProcessSoak::new(log.header.as_ref(), log.end.as_ref().map(|(e, _)| e), resources),
    })
}

/// Reads a soak directory's three logs into a report (no baseline).
pub fn analyse(
    out: &Path,
    duration_s: f64,
    rate_hz: f64,
    instance: &str,
    resources: &PerProcess<Resources>,
) -> Result<SoakReport> {
    let period_ns = (1e9 / rate_hz).round() as u64;
    let logs = PerRole {
        master: read_side_log(&out.join("master.tlog"))?,
        slave: read_side_log(&out.join("slave.tlog"))?,
    };
    // A soak stopped early is cut into intervals of what it ran.
    let ran_s = logs
        .iter()
        .filter_map(|(_, l)| l.tick_timings().last())
        .map(|t| (t.k + 1) as f64 / rate_hz)
        .fold(0.0, f64::max);
    let interval_s = interval_for(duration_s.min(ran_s.max(1.0)));
    let res = |p: Process| resources[p].clone().summarise();
    let timings: PerRole<Vec<TickTiming>> = PerRole::from_fn(|r| logs[r].tick_timings().collect());
    let side = |r: Role| side_soak(&logs[r], &timings[r], period_ns, interval_s, res(Process::from(r)));
    let mut sides = PerRole { master: side(Role::Master)?, slave: side(Role::Slave)? };
    drop(logs);
    // The worst wake-ups of each side, and the other side's lateness around them.
    let mut worst: PerRole<Vec<(WorstWake, u64, u64)>> = PerRole::default();
    for (role, t) in timings.iter() {
        let other = &timings[other_side(role)];
        worst[role] = worst_wake_ups(t, period_ns)
            .into_iter()
            .map(|(deadline, latency, missed)| {
                let (from, to) = (deadline.saturating_sub(latency as u64), deadline + latency as u64);
                let other_ns = max_latency_between(other, period_ns, from, to);
                let w = WorstWake {
                    t_s: deadline as f64 * 1e-9,
                    latency_us: latency as f64 / 1e3,
                    missed,
                    other_side_us: other_ns as f64 / 1e3,
                    channel_error_us: 0.0,
                    shared: 2 * other_ns >= latency,
                };
                (w, from, to)
            })
            .collect();
    }
    drop(timings);
    // The channel's log is the big one (a sample per tick per direction): it is
    // streamed into per-direction histograms and series, never held whole.
    struct Acc {
        epoch_ns: Option<u64>,
        out: u64,
        error: Histogram<u64>,
        series: IntervalSeries,
    }
    let acc = || -> Result<Acc> {
        Ok(Acc {
            epoch_ns: None,
            out: 0,
            error: Histogram::new(3)?,
            series: IntervalSeries::new(interval_s)?,
        })
    };
    let mut accs = PerDirection { m2s: acc()?, s2m: acc()? };
    let ch = scan_channel_log(&out.join("channel.tlog"), |s| {
        let a = &mut accs[s.direction];
        // A sample's `t_ns` is its sender's tick time on CLOCK_MONOTONIC,
        // `epoch + seq · period`: the run's epoch is one sample away.
        let epoch = *a.epoch_ns.get_or_insert(s.t_ns.saturating_sub(s.seq * period_ns));
        let error = s.release_ns as i64 - s.due_ns as i64;
        let _ = a.error.record(error.max(0) as u64);
        a.series.push(s.t_ns.saturating_sub(epoch), error, 0);
        a.out += 1;
        let due = s.due_ns.saturating_sub(epoch);
        for (w, from, to) in worst.master.iter_mut().chain(worst.slave.iter_mut()) {
            if (*from..=*to).contains(&due) {
                w.channel_error_us = w.channel_error_us.max(error as f64 / 1e3);
                w.shared |= 2.0 * error as f64 / 1e3 >= w.latency_us;
            }
        }
    })?;
    let direction = |dir: Direction, a: Acc| -> Result<DirectionSoak> {
        let gaps: u64 = ch.gaps.iter().filter(|(d, _)| *d == dir).map(|(_, n)| n).sum();
        let held = sides[dir.sender()].missed_ticks;
        let counts = ch.counts[dir].unwrap_or_default();
        Ok(DirectionSoak {
            samples_in: counts.received,
            samples_out: a.out,
            sequence_gaps: gaps,
            lost: gaps.saturating_sub(held),
            duplicated: counts.duplicated,
            delay_error: hist_of(a.error)?,
            per_interval: a.series.finish(),
        })
    };
    let PerDirection { m2s, s2m } = accs;
    let directions = PerDirection {
        m2s: direction(Direction::MasterToSlave, m2s)?,
        s2m: direction(Direction::SlaveToMaster, s2m)?,
    };
    let released = directions.m2s.samples_out + directions.s2m.samples_out;
    for role in [Role::Master, Role::Slave] {
        sides[role].worst_wake_ups =
            std::mem::take(&mut worst[role]).into_iter().map(|(w, _, _)| w).collect();
    }
    Ok(SoakReport {
        schema_version: SOAK_SCHEMA_VERSION,
        duration_s,
        rate_hz,
        instance: instance.to_string(),
        interval_s,
        sides,
        channel: ChannelSoak {
            released,
            process: ProcessSoak::new(ch.header.as_ref(), ch.end.as_ref(), res(Process::Channel)),
        },
        directions,
        baseline: None,
    })
}

/// The ratios of the sides' wake latency to cyclictest's.
fn baseline_of(report: &SoakReport, c: CyclictestResult) -> Baseline {
    let ratios = PerRole::from_fn(|role| {
        let q = report.sides[role].wake_latency.quantiles.as_ref();
        let r = |v: Option<f64>, base: f64| v.map(|v| v / base.max(1.0));
        Ratios {
            p50: r(q.map(|q| q.p50), c.p50),
            p99: r(q.map(|q| q.p99), c.p99),
            p999: r(q.map(|q| q.p999), c.p999),
            max: r(q.map(|q| q.max), c.max),
        }
    });
    Baseline::Ran { cyclictest: c, ratios }
}

/// The other side.
fn other_side(role: Role) -> Role {
    match role {
        Role::Master => Role::Slave,
        Role::Slave => Role::Master,
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// Writes `soak.json`, the plots (SVG and PNG) and `soak.html` into `out`.
pub fn write_outputs(out: &Path, report: &SoakReport) -> Result<()> {
    std::fs::write(out.join("soak.json"), serde_json::to_string_pretty(report)? + "\n")
        .context("writing soak.json")?;
    let cyclictest = match &report.baseline {
        Some(Baseline::Ran { cyclictest, .. }) => Some(cyclictest),
        _ => None,
    };
    let mut baseline_hist = Histogram::<u64>::new(3)?;
    if let Some(c) = cyclictest {
        for &(us, n) in &c.histogram_us {
            let _ = baseline_hist.record_n(us * 1000, n);
        }
    }
    let mut wake: Vec<LatencyHist<'_>> = report
        .sides
        .iter()
        .map(|(role, s)| LatencyHist {
            label: format!("{} wake latency", role.name()),
            hist: &s.wake_latency.hdr,
        })
        .collect();
    if cyclictest.is_some() {
        wake.push(LatencyHist {
            label: format!("cyclictest -t{} -d0 (all threads)", crate::baseline::THREADS),
            hist: &baseline_hist,
        });
    }
    let interval = report.interval_s;
    let x_label = if interval == 60.0 { "time (min)".to_string() } else { "time (s)".to_string() };
    let x_of = |t_s: f64| if interval == 60.0 { t_s / 60.0 } else { t_s };
    let per = if interval == 60.0 { "minute".to_string() } else { format!("{interval:.0} s") };
    let mut p99 = Vec::new();
    let mut misses = Vec::new();
    for (role, s) in report.sides.iter() {
        let name = role.name();
        p99.push(Series {
            label: format!("{name} wake latency"),
            points: s.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.p99_us)).collect(),
        });
        misses.push(Series {
            label: name.to_string(),
            points: s.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.missed as f64)).collect(),
        });
    }
    for (direction, d) in report.directions.iter() {
        let name = direction.name();
        p99.push(Series {
            label: format!("{name} delay error"),
            points: d.per_interval.iter().map(|i| (x_of(i.t_s + interval / 2.0), i.p99_us)).collect(),
        });
    }
    let mut rss = Vec::new();
    for (name, r) in report
        .sides
        .iter()
        .map(|(r, s)| (r.name(), &s.process.resources))
        .chain([(Process::Channel.name(), &report.channel.process.resources)])
    {
        rss.push(Series {
            label: name.to_string(),
            points: r.samples.iter().map(|s| (x_of(s.0), s.1 as f64 / 1024.0)).collect(),
        });
    }
    let references = cyclictest
        .map(|c| vec![Reference { label: format!("cyclictest p99 ({:.0} µs)", c.p99), y: c.p99 }])
        .unwrap_or_default();
    let title_rate = format!("{} Hz, {:.0} s", report.rate_hz, report.duration_s);
    let plots = [
        (
            "wake_latency",
            "Wake-up latency",
            Plot::Histogram {
                title: format!("Wake-up latency ({title_rate})"),
                x_label: "wake-up latency, wake-up − deadline (µs)".into(),
                series: wake,
            },
        ),
        (
            "delay_error",
            "Channel delay error (release − due)",
            Plot::Histogram {
                title: format!("Channel delay error, release − due ({title_rate})"),
                x_label: "delay error (µs)".into(),
                series: report
                    .directions
                    .iter()
                    .map(|(d, h)| LatencyHist { label: d.name().to_string(), hist: &h.delay_error.hdr })
                    .collect(),
            },
        ),
        (
            "p99",
            "p99 over time",
            Plot::Lines {
                title: format!("p99 per {per}"),
                x_label: x_label.clone(),
                y_label: "p99 (µs)".into(),
                log_y: true,
                series: p99,
                references,
            },
        ),
        (
            "misses",
            "Missed deadlines over time",
            Plot::Lines {
                title: format!("Missed deadlines per {per}"),
                x_label: x_label.clone(),
                y_label: "missed ticks".into(),
                log_y: false,
                series: misses,
                references: vec![],
            },
        ),
        (
            "rss",
            "Resident memory over time",
            Plot::Lines {
                title: "Resident set size (sampled every second)".into(),
                x_label,
                y_label: "RSS (MiB)".into(),
                log_y: false,
                series: rss,
                references: vec![],
            },
        ),
    ];
    for (stem, _, plot) in &plots {
        crate::soak_plots::save(out, stem, plot)?;
    }
    let pictures: Vec<(&str, &str)> = plots.iter().map(|(stem, caption, _)| (*stem, *caption)).collect();
    std::fs::write(
        out.join("soak.html"),
        crate::soak_plots::html(&html_title(report), &tables(report), &pictures),
    )
    .context("writing soak.html")?;
    Ok(())
}

fn html_title(r: &SoakReport) -> String {
    format!("Teleop soak: {} at {} Hz for {:.0} s", r.instance, r.rate_hz, r.duration_s)
}

/// The tables of `soak.html` (and the figures the terminal shows).
fn tables(r: &SoakReport) -> Vec<(String, Vec<Vec<String>>)> {
    let mut loops = vec![
        [
            "process",
            "ticks",
            "missed",
            "per million",
            "wake p50 µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "RSS Δ KiB",
            "allocs",
            "settings",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for (role, s) in r.sides.iter() {
        let q = s.wake_latency.quantiles.as_ref();
        loops.push(vec![
            role.name().to_string(),
            s.ticks.to_string(),
            s.missed_ticks.to_string(),
            format!("{:.1}", s.missed_per_million),
            fmt_opt(q.map(|q| q.p50), 1),
            fmt_opt(q.map(|q| q.p99), 1),
            fmt_opt(q.map(|q| q.p999), 1),
            fmt_opt(q.map(|q| q.max), 1),
            s.process.resources.rss_growth_kib.map_or_else(|| "-".into(), |g| g.to_string()),
            s.process.loop_allocations.map_or_else(|| "-".into(), |a| a.to_string()),
            s.process.realtime.clone().unwrap_or_default(),
        ]);
    }
    let c = &r.channel;
    loops.push(vec![
        Process::Channel.name().into(),
        c.released.to_string(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        c.process.resources.rss_growth_kib.map_or_else(|| "-".into(), |g| g.to_string()),
        c.process.loop_allocations.map_or_else(|| "-".into(), |a| a.to_string()),
        c.process.realtime.clone().unwrap_or_default(),
    ]);
    let mut dirs = vec![
        ["direction", "in", "out", "lost", "duplicated", "error p50 µs", "p99 µs", "p99.9 µs", "max µs"]
            .map(String::from)
            .to_vec(),
    ];
    for (direction, d) in r.directions.iter() {
        let q = d.delay_error.quantiles.as_ref();
        dirs.push(vec![
            direction.name().to_string(),
            d.samples_in.to_string(),
            d.samples_out.to_string(),
            d.lost.to_string(),
            d.duplicated.to_string(),
            fmt_opt(q.map(|q| q.p50), 1),
            fmt_opt(q.map(|q| q.p99), 1),
            fmt_opt(q.map(|q| q.p999), 1),
            fmt_opt(q.map(|q| q.max), 1),
        ]);
    }
    let mut worst = vec![
        ["side", "deadline (s)", "late µs", "missed", "other side µs", "channel error µs", "shared"]
            .map(String::from)
            .to_vec(),
    ];
    for (role, s) in r.sides.iter() {
        for w in &s.worst_wake_ups {
            worst.push(vec![
                role.name().to_string(),
                format!("{:.3}", w.t_s),
                format!("{:.0}", w.latency_us),
                w.missed.to_string(),
                format!("{:.0}", w.other_side_us),
                format!("{:.0}", w.channel_error_us),
                if w.shared { "yes".into() } else { "no".into() },
            ]);
        }
    }
    let mut out = vec![
        ("Loops".to_string(), loops),
        ("Channel directions".to_string(), dirs),
        (
            "Worst wake-ups (shared: the other side or the channel was at least half as late at the same moment)"
                .to_string(),
            worst,
        ),
    ];
    match &r.baseline {
        Some(Baseline::Ran { cyclictest, ratios }) => {
            let mut rows = vec![
                ["", "p50", "p99", "p99.9", "max", "periods late per million"].map(String::from).to_vec(),
            ];
            rows.push(vec![
                "cyclictest (µs)".into(),
                format!("{:.0}", cyclictest.p50),
                format!("{:.0}", cyclictest.p99),
                format!("{:.0}", cyclictest.p999),
                format!("{:.0}", cyclictest.max),
                format!("{:.1}", cyclictest.late_by_a_period_per_million),
            ]);
            for (side, q) in ratios.iter() {
                let missed = Some(r.sides[side].missed_per_million);
                rows.push(vec![
                    format!("{} / cyclictest", side.name()),
                    fmt_opt(q.p50, 2),
                    fmt_opt(q.p99, 2),
                    fmt_opt(q.p999, 2),
                    fmt_opt(q.max, 2),
                    fmt_opt(missed.map(|m| m / cyclictest.late_by_a_period_per_million.max(1e-9)), 2),
                ]);
            }
            out.push((format!("Baseline: {}", cyclictest.command), rows));
        }
        Some(Baseline::Skipped { skipped }) => {
            out.push(("Baseline skipped".into(), vec![vec![skipped.clone()]]))
        }
        None => {}
    }
    out
}

fn print_tables(r: &SoakReport) {
    println!("soak of {} s at {} Hz", r.duration_s, r.rate_hz);
    for (caption, rows) in tables(r) {
        println!("{caption}");
        let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
        // The settings column (last of the loops table) is left-aligned and unpadded.
        let widths: Vec<usize> = (0..columns)
            .map(|c| rows.iter().filter_map(|row| row.get(c)).map(|s| s.chars().count()).max().unwrap_or(0))
            .collect();
        for row in &rows {
            let mut line = String::new();
            for (c, cell) in row.iter().enumerate() {
                if c == 0 || caption == "Loops" && c + 1 == columns {
                    line.push_str(&format!("{cell:<w$}  ", w = if c == 0 { widths[c] } else { 0 }));
                } else {
                    line.push_str(&format!("{cell:>w$}  ", w = widths[c]));
                }
            }
            println!("  {}", line.trim_end());
        }
    }
}

/// `teleop soak`.
pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let duration_s = parse_duration_s(&args.duration).map_err(|e| anyhow!(e))?;
    let run_args = RunArgs {
        scenario: args.scenario.clone(),
        controller: None,
        instance: args.instance.clone(),
        tm: None,
        ts: None,
        out: args.out.clone(),
        clock: ClockMode::Realtime,
        profile: args.profile.clone(),
        rt: args.rt.clone(),
        soak_s: Some(duration_s),
        rate: args.rate,
    };
    let bar = indicatif::ProgressBar::new(duration_s.ceil() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} / {len}s [{bar:24}] {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let plain = bar.is_hidden();
    let started = Instant::now();
    let mut last = Instant::now() - SAMPLE_EVERY;
    let mut live: Option<Live> = None;
    let resources: RefCell<PerProcess<Resources>> = RefCell::new(PerProcess::default());
    let mut poll = |pids: &[(Process, u32)], out: &Path| {
        if last.elapsed() < SAMPLE_EVERY {
            return;
        }
        last = Instant::now();
        let t = started.elapsed().as_secs_f64();
        for (p, pid) in pids {
            if let Some((rss, cpu)) = proc_sample(*pid) {
                resources.borrow_mut()[*p].samples.push((t, rss, cpu));
            }
        }
        if live.is_none() {
            live = Live::new(out).ok();
        }
        let msg = live.as_mut().map_or_else(String::new, |l| {
            l.update();
            l.message()
        });
        bar.set_position(t as u64);
        bar.set_message(msg.clone());
        if plain && (t as u64).is_multiple_of(10) {
            eprintln!("[soak] {t:.0} s / {duration_s:.0} s: {msg}");
        }
    };
    let done: RefCell<Option<(PathBuf, SoakReport)>> = RefCell::new(None);
    let mut finish = |out: &Path, sc: &teleop_common::scenario::Scenario, _: &RunArgs| -> Result<()> {
        bar.finish_and_clear();
        let report = analyse(out, duration_s, sc.timing.rate_hz, &args.instance, &resources.borrow())?;
        write_outputs(out, &report)?;
        print_tables(&report);
        println!("report: {}", out.join("soak.html").display());
        *done.borrow_mut() = Some((out.to_path_buf(), report));
        Ok(())
    };
    let code = crate::run_cmd::execute(&run_args, &mut poll, &mut finish)?;
    if let (true, Some((out, mut report))) = (args.baseline, done.into_inner()) {
        let period_us = (1e6 / report.rate_hz).round() as u64;
        eprintln!(
            "[soak] baseline: {} for {duration_s} s",
            crate::baseline::arguments(duration_s, period_us, &args.rt).join(" ")
        );
        report.baseline = Some(match crate::baseline::run(duration_s, period_us, &args.rt) {
            Ok(c) => {
                for (side, s) in report.sides.iter() {
                    let p99 = s.wake_latency.quantiles.as_ref().map_or(f64::NAN, |q| q.p99);
                    println!(
                        "{}: p99 {p99:.1} µs = {:.2} × cyclictest's {:.1} µs",
                        side.name(),
                        p99 / c.p99.max(1.0),
                        c.p99
                    );
                }
                baseline_of(&report, c)
            }
            Err(why) => {
                eprintln!("[soak] {why}");
                Baseline::Skipped { skipped: why }
            }
        });
        write_outputs(&out, &report)?;
    }
    Ok(code)
}

/// `teleop report DIR`: rebuilds `soak.json`, the plots and `soak.html` of a soak
/// directory from its logs — after a soak that was stopped or crashed, or with a
/// newer `teleop`. Resource samples and a baseline already in `soak.json` are kept.
pub fn report(dir: &Path) -> Result<ExitCode> {
    let old: Option<SoakReport> = std::fs::read_to_string(dir.join("soak.json"))
        .ok()
        .map(|t| serde_json::from_str(&t))
        .transpose()
        .with_context(|| format!("{}: soak.json is not a soak report", dir.display()))?;
    let header = read_side_log(&dir.join("master.tlog"))
        .with_context(|| format!("{} is not a soak directory", dir.display()))?
        .header
        .ok_or_else(|| anyhow!("{}: master.tlog has no header", dir.display()))?;
    let resources = old.as_ref().map_or_else(PerProcess::default, |j| PerProcess {
        master: j.sides.master.process.resources.clone(),
        slave: j.sides.slave.process.resources.clone(),
        channel: j.channel.process.resources.clone(),
    });
    let duration_s = old.as_ref().map(|j| j.duration_s);
    let baseline = old.and_then(|j| j.baseline).map(|b| match b {
        Baseline::Ran { cyclictest, .. } => Ok(cyclictest),
        Baseline::Skipped { skipped } => Err(skipped),
    });
    let duration_s = match duration_s {
        Some(d) => d,
        None => read_side_log(&dir.join("master.tlog"))?.tick_timings().count() as f64 / header.rate_hz,
    };
    let mut report = analyse(dir, duration_s, header.rate_hz, &header.instance, &resources)?;
    report.baseline = baseline.map(|b| match b {
        Ok(mut c) => {
            c.count_late((1e6 / header.rate_hz).round() as u64);
            baseline_of(&report, c)
        }
        Err(skipped) => Baseline::Skipped { skipped },
    });
    write_outputs(dir, &report)?;
    print_tables(&report);
    println!("report: {}", dir.join("soak.html").display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(k: u64, late_us: i64, missed: u64) -> TickTiming {
        TickTiming { k, wake_latency_ns: late_us * 1000, compute_ns: 5_000, missed_before: missed }
    }

    #[test]
    fn the_worst_wake_ups_are_distinct_events_largest_first() {
        const P: u64 = 1_000_000;
        // A 3.5 ms stall at tick 500 (3 periods missed, resumed as tick 503), a
        // smaller one 50 ms later (same event window), and one 2 s later.
        let mut t: Vec<TickTiming> = (0..3000).map(|k| tick(k, 40, 0)).collect();
        t[503] = tick(503, 3500, 3);
        t[550] = tick(550, 900, 0);
        t[2500] = tick(2500, 1200, 1);
        t.remove(502);
        t.remove(501);
        t.remove(500);
        let w = worst_wake_ups(&t, P);
        assert_eq!(w[0], (500 * P, 3_500_000, 3), "deadline of the wake before the skip");
        assert_eq!(w[1], (2499 * P, 1_200_000, 1));
        assert!(w.iter().all(|x| x.0 != 550 * P), "within 100 ms of a worse one: {w:?}");
        assert_eq!(w.len(), WORST);
        assert!(w.windows(2).all(|p| p[0].1 >= p[1].1));
        assert_eq!(max_latency_between(&t, P, 499 * P, 504 * P), 3_500_000);
        assert_eq!(max_latency_between(&t, P, 504 * P, 549 * P), 40_000);
        assert_eq!(max_latency_between(&t, P, 5000 * P, 6000 * P), 0);
    }

    #[test]
    fn intervals_hold_every_point_once_with_their_misses() {
        let mut s = IntervalSeries::new(2.0).expect("series");
        for i in 0..10u64 {
            s.push(i * 500_000_000, (i as i64 + 1) * 1000, u64::from(i == 7));
        }
        let out = s.finish();
        assert_eq!(out.iter().map(|i| i.count).collect::<Vec<_>>(), [4, 4, 2]);
        assert_eq!(out.iter().map(|i| i.missed).collect::<Vec<_>>(), [0, 1, 0]);
        // hdrhistogram keeps three significant digits.
        assert_eq!(out[1].t_s, 2.0);
        assert!((out[2].max_us - 10.0).abs() < 0.01, "{}", out[2].max_us);
    }
}

#[cfg(test)]
mod roundtrip {
    use super::Resources;

    #[test]
    fn resource_samples_read_back_bit_for_bit() {
        // Times as the soak samples them: seconds since start with ns digits.
        let samples: Vec<(f64, u64, f64)> = (0..20_000u64)
            .map(|i| (i as f64 * 1.000_123_457 + 0.063_558_904, 17_996, i as f64 * 0.07))
            .collect();
        let r = Resources { samples, ..Resources::default() };
        let text = serde_json::to_string(&r).expect("json");
        let back: Resources = serde_json::from_str(&text).expect("parse");
        for (a, b) in r.samples.iter().zip(&back.samples) {
            assert_eq!(
                (a.0.to_bits(), a.2.to_bits()),
                (b.0.to_bits(), b.2.to_bits()),
                "{a:?} read back as {b:?}"
            );
        }
    }
}
