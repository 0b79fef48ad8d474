//! Reading the runtime's telemetry logs back and turning them into the same
//! `master.csv`, `slave.csv` and `summary.json` that `teleop sim` writes, plus
//! loop timing and channel statistics.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::metrics::{RunMetrics, SafetyTally};
use teleop_common::safety::{Mode, SafetyEvent};
use teleop_common::telemetry::{
    ChannelEntry, ChannelSample, DropCause, FrameReader, LogHeader, RunEnd, SideEntry, SideTick, TickTiming,
};
use teleop_common::tick::TickRecord;
use teleop_common::vocab::{ClockMode, Direction, PerDirection, PerRole, Process};
use teleop_runtime::args::log_name;

use crate::output::RecordWriter;

/// A side's log.
#[derive(Debug, Default)]
pub struct SideLog {
    /// The header, if the file got that far.
    pub header: Option<LogHeader>,
    /// The log format version of its first file (0: none read).
    pub format: u32,
    /// Each file read and the run id its header names (empty before log
    /// format 8), for [`teleop_common::run_id::check_one_run`].
    pub run_ids: Vec<(String, String)>,
    /// Every complete tick entry.
    pub ticks: Vec<SideTick>,
    /// Timing-only tick entries (soak logs).
    pub timings: Vec<TickTiming>,
    /// The end entry of a run that ended in order.
    pub end: Option<(RunEnd, [f64; 2])>,
    /// Ticks whose sample the transport refused to publish.
    pub publish_failures: u64,
    /// True if the last frame was torn (the process was killed mid-write).
    pub truncated: bool,
    /// Each change of mode `(first tick, mode)` (MODEL §7a).
    pub modes: Vec<(u64, Mode)>,
    /// Every safety event.
    pub events: Vec<SafetyEvent>,
    /// Ticks a `freeze` drill kept in.
    pub withheld: Vec<u64>,
    /// Restarts `(rejoin tick, count)`.
    pub rejoins: Vec<(u64, u32)>,
    /// Ticks the loop held (did not run), as logged for the CSV.
    pub held_ticks: Vec<SideTick>,
}

/// The channel's log.
#[derive(Debug, Default)]
pub struct ChannelLog {
    /// The header.
    pub header: Option<LogHeader>,
    /// The log format version of its first file (0: none read).
    pub format: u32,
    /// Each file read and the run id its header names.
    pub run_ids: Vec<(String, String)>,
    /// Every released sample.
    pub samples: Vec<ChannelSample>,
    /// Sequence gaps on the way in: `(direction, missing)`.
    pub gaps: Vec<(Direction, u64)>,
    /// Per direction: the channel's totals at the end.
    pub counts: PerDirection<Option<LinkTotals>>,
    /// Per direction: sequence numbers the profile dropped.
    pub lost: PerDirection<Vec<u64>>,
    /// Per direction: profile switches, in order.
    pub switches: PerDirection<Vec<LoggedSwitch>>,
    /// Per direction: released samples the transport refused to deliver.
    pub delivery_failures: PerDirection<u64>,
    /// The end entry.
    pub end: Option<RunEnd>,
    /// True if the last frame was torn.
    pub truncated: bool,
    /// Per direction: samples a drill dropped, by cause.
    pub dropped: PerDirection<Vec<(u64, DropCause)>>,
    /// The watch of the senders: `(direction, silent, seq or last seq, at_ns)`.
    pub watch: Vec<(Direction, bool, u64, u64)>,
    /// Restarts of the channel `(count, at_ns)`.
    pub restarts: Vec<(u32, u64)>,
    /// Per direction, per restart: the first sequence number each restarted
    /// channel took in, and what the channel before it had released, lost or
    /// dropped below it (`u64::MAX` first: no sample came).
    pub restart_first_seq: PerDirection<Vec<u64>>,
}

/// A profile switch as the channel logged it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedSwitch {
    /// The first sequence number under the new profile.
    pub from_seq: u64,
    /// When it took effect (ns, CLOCK_MONOTONIC).
    pub at_ns: u64,
    /// The profile's name.
    pub profile: String,
    /// Where it came from, and the schedule index or live-swap id; `None` in
    /// logs older than format 7.
    pub source: Option<(teleop_common::network::SegmentSource, u64)>,
}

/// One direction's totals from the channel's end entry.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinkTotals {
    /// Samples taken in.
    pub received: u64,
    /// Still held at the end.
    pub undelivered: u64,
    /// Dropped by the profile.
    pub lost: u64,
    /// Extra copies.
    pub duplicated: u64,
    /// Released after a newer one.
    pub reordered: u64,
}

/// Mean length of runs of consecutive sequence numbers in a sorted list.
pub fn mean_burst(seqs: &[u64]) -> Option<f64> {
    if seqs.is_empty() {
        return None;
    }
    let bursts = 1 + seqs.windows(2).filter(|w| w[1] != w[0] + 1).count();
    Some(seqs.len() as f64 / bursts as f64)
}

/// Reads a side's log (a missing file is an empty log).
pub fn read_side_log(path: &Path) -> Result<SideLog> {
    let mut log = SideLog::default();
    read_side_log_into(path, &mut log)?;
    Ok(log)
}

/// The restart numbers `n` of `process`'s logs `<process>.r<n>.tlog` in `dir`,
/// in order: every one there (a missing one in between does not hide the
/// later ones).
pub fn restart_numbers(dir: &Path, process: Process) -> Vec<u32> {
    let prefix = format!("{}.r", process.name());
    let mut ns: Vec<u32> = std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    name.strip_prefix(&prefix)?.strip_suffix(".tlog")?.parse::<u32>().ok().filter(|n| *n > 0)
                })
                .collect()
        })
        .unwrap_or_default();
    ns.sort_unstable();
    ns
}

/// Reads every log of a side in `dir`, its own and its restarts'
/// (`<side>.tlog`, `<side>.r1.tlog`, …), as one log: ticks in order, the end
/// entry of the last process.
pub fn read_side_logs(dir: &Path, process: Process) -> Result<SideLog> {
    let mut log = SideLog::default();
    let check = |path: &Path, log: &SideLog| -> Result<()> {
        // A log under another side's name (master.tlog and slave.tlog
        // swapped) is refused, naming what its header says.
        if let Some(h) = &log.header
            && h.process != process
        {
            anyhow::bail!(
                "{}: the {}'s log (its header says process {}), not the {}'s",
                path.display(),
                h.process.name(),
                h.process.name(),
                process.name()
            );
        }
        Ok(())
    };
    let first = dir.join(log_name(process, 0));
    read_side_log_into(&first, &mut log)?;
    check(&first, &log)?;
    for n in restart_numbers(dir, process) {
        log.end = None;
        let path = dir.join(log_name(process, n));
        read_side_log_into(&path, &mut log)?;
        check(&path, &log)?;
    }
    Ok(log)
}

fn read_side_log_into(path: &Path, log: &mut SideLog) -> Result<()> {
    let Ok(file) = File::open(path) else { return Ok(()) };
    let mut r = FrameReader::new(BufReader::new(file)).with_context(|| path.display().to_string())?;
    let header = r.header().with_context(|| path.display().to_string())?;
    if let Some(h) = &header {
        log.run_ids.push((path.display().to_string(), h.run_id.clone()));
    }
    if log.header.is_none() {
        log.header = header;
        log.format = r.version();
    }
    let version = r.version();
    loop {
        use teleop_common::telemetry::legacy::{SideEntryV5, SideEntryV8};
        let e = match version {
            ..6 => r.next_entry::<SideEntryV5>().map(|e| e.map(SideEntry::from)),
            6..9 => r.next_entry::<SideEntryV8>().map(|e| e.map(SideEntry::from)),
            _ => r.next_entry::<SideEntry>(),
        };
        let Some(e) = e.with_context(|| path.display().to_string())? else { break };
        match e {
            SideEntry::Tick(t) => log.ticks.push(t),
            SideEntry::Held(t) => log.held_ticks.push(t),
            SideEntry::Timing(t) => log.timings.push(t),
            SideEntry::End { end, final_q } => log.end = Some((end, final_q)),
            SideEntry::PublishFailed { .. } => log.publish_failures += 1,
            SideEntry::Mode { k, mode } => log.modes.push((k, mode)),
            SideEntry::Safety(e) => log.events.push(e),
            SideEntry::Withheld { k } => log.withheld.push(k),
            SideEntry::Rejoined { k, count } => log.rejoins.push((k, count)),
        }
    }
    log.truncated |= r.truncated();
    Ok(())
}

impl SideLog {
    /// The tick records, each in the mode the log says it ran in and carrying
    /// the safety events logged for it (an event of a held tick goes with the
    /// next tick that ran, as in the loop); held ticks are rows too, marked.
    pub fn records(&self) -> Vec<TickRecord<2>> {
        let (mut mi, mut ei) = (0, 0);
        let mut mode = Mode::Tracking;
        let mut all: Vec<(&SideTick, bool)> =
            self.ticks.iter().map(|t| (t, false)).chain(self.held_ticks.iter().map(|t| (t, true))).collect();
        all.sort_by_key(|(t, _)| t.k);
        all.into_iter()
            .map(|(t, held)| {
                while mi < self.modes.len() && self.modes[mi].0 <= t.k {
                    mode = self.modes[mi].1;
                    mi += 1;
                }
                let mut r = t.record(mode);
                r.held = held;
                if held {
                    return r;
                }
                while ei < self.events.len() && self.events[ei].k <= t.k {
                    r.events.push(self.events[ei]);
                    ei += 1;
                }
                r
            })
            .collect()
    }

    /// Real time: each timeout's detection latency on the wall clock (ms), in
    /// event order: the nominal latency plus the declaring tick's wake-up
    /// latency and compute time.
    pub fn wall_detection_ms(&self, tally: &SafetyTally) -> Vec<Option<f64>> {
        tally
            .events
            .iter()
            .map(|e| match e.kind {
                teleop_common::safety::EventKind::LinkLost {
                    cause: teleop_common::safety::LossCause::Timeout,
                    latency_ns,
                } => self.ticks.iter().find(|t| t.k == e.k).map(|t| {
                    (latency_ns as f64 + t.wake_latency_ns.max(0) as f64 + t.compute_ns as f64) / 1e6
                }),
                _ => None,
            })
            .collect()
    }

    /// Ticks the side's process was down, as the channel saw it: from the
    /// tick after the last sample of it the channel released (`released`,
    /// its direction's) before each restart, to the tick the restart rejoined
    /// at. (Its own log may end a flush earlier than its last sample.)
    pub fn down_ticks(&self, released: &[&ChannelSample]) -> u64 {
        self.rejoins
            .iter()
            .map(|(k, _)| {
                let logged = self.tick_timings().map(|t| t.k).filter(|t| t < k).max();
                let sent = released.iter().map(|s| s.seq).filter(|s| s < k).max();
                let before = logged.max(sent);
                k.saturating_sub(before.map_or(0, |b| b + 1))
            })
            .sum()
    }

    /// The side's safety over the run, from its records.
    pub fn safety(&self, records: &[TickRecord<2>], torque_limit_nm: f64) -> SafetyTally {
        let mut t = SafetyTally::default();
        for r in records {
            t.observe(r, torque_limit_nm);
        }
        t
    }
}

/// Reads the channel's log (a missing file is an empty log).
pub fn read_channel_log(path: &Path) -> Result<ChannelLog> {
    let mut samples = Vec::new();
    let mut log = scan_channel_log(path, |s| samples.push(s))?;
    log.samples = samples;
    Ok(log)
}

/// Reads every log of the channel in `dir`, its own and its restarts', as one.
pub fn read_channel_logs(dir: &Path) -> Result<ChannelLog> {
    let mut samples = Vec::new();
    let mut log = ChannelLog::default();
    scan_channel_log_into(&dir.join(log_name(Process::Channel, 0)), &mut log, &mut |s| samples.push(s))?;
    for n in restart_numbers(dir, Process::Channel) {
        let path = dir.join(log_name(Process::Channel, n));
        log.end = None;
        for (d, _) in Direction::ALL.iter().map(|d| (*d, ())) {
            log.restart_first_seq[d].push(u64::MAX);
        }
        scan_channel_log_into(&path, &mut log, &mut |s| samples.push(s))?;
    }
    log.samples = samples;
    Ok(log)
}

impl ChannelLog {
    /// Across two hosts each host's channel held the direction it received:
    /// the run's channel log is this one with direction `d` taken from
    /// `other` (the other host's log, its times already in this host's clock).
    pub fn with_direction_from(mut self, d: Direction, mut other: ChannelLog) -> Self {
        self.samples.retain(|s| s.direction != d);
        self.samples.extend(other.samples.into_iter().filter(|s| s.direction == d));
        self.gaps.retain(|(x, _)| *x != d);
        self.gaps.extend(other.gaps.into_iter().filter(|(x, _)| *x == d));
        self.counts[d] = other.counts[d].take();
        self.lost[d] = std::mem::take(&mut other.lost[d]);
        self.switches[d] = std::mem::take(&mut other.switches[d]);
        self.delivery_failures[d] = other.delivery_failures[d];
        self.dropped[d] = std::mem::take(&mut other.dropped[d]);
        self.watch.retain(|w| w.0 != d);
        self.watch.extend(other.watch.into_iter().filter(|w| w.0 == d));
        self.restart_first_seq[d] = std::mem::take(&mut other.restart_first_seq[d]);
        self.restarts.extend(other.restarts);
        self.truncated |= other.truncated;
        // Both channels must have ended for the run's channel to have.
        if other.end.is_none() {
            self.end = None;
        }
        self
    }

    /// The same log with every time moved by `ns` (the other host's clock
    /// into this host's: `+ master_minus_slave_ns` for the slave host's log).
    pub fn shifted(mut self, ns: i64) -> Self {
        let at = |t: u64| if t == 0 { 0 } else { (t as i128 + ns as i128).clamp(0, u64::MAX as i128) as u64 };
        for s in &mut self.samples {
            (s.tick_mono_ns, s.publish_ns, s.arrival_ns, s.due_ns, s.release_ns) =
                (at(s.tick_mono_ns), at(s.publish_ns), at(s.arrival_ns), at(s.due_ns), at(s.release_ns));
        }
        for w in &mut self.watch {
            w.3 = at(w.3);
        }
        for r in &mut self.restarts {
            r.1 = at(r.1);
        }
        self
    }
}

/// Reads the channel's log, handing each sample to `on_sample` instead of
/// keeping it (`samples` stays empty): a soak's log of hours in constant memory.
/// The header of the log at `path`, if it has one yet.
pub fn read_header(path: &Path) -> Option<LogHeader> {
    let file = File::open(path).ok()?;
    FrameReader::new(BufReader::new(file)).ok()?.header().ok().flatten()
}

impl ChannelLog {
    /// The channel's release lead (ns; 0 in virtual time and before format 9).
    pub fn release_lead_ns(&self) -> u64 {
        self.header.as_ref().map_or(0, |h| h.release_lead_ns)
    }
}

pub fn scan_channel_log(path: &Path, mut on_sample: impl FnMut(ChannelSample)) -> Result<ChannelLog> {
    let mut log = ChannelLog::default();
    scan_channel_log_into(path, &mut log, &mut on_sample)?;
    Ok(log)
}

fn scan_channel_log_into(
    path: &Path,
    log: &mut ChannelLog,
    on_sample: &mut dyn FnMut(ChannelSample),
) -> Result<()> {
    let Ok(file) = File::open(path) else { return Ok(()) };
    let mut r = FrameReader::new(BufReader::new(file)).with_context(|| path.display().to_string())?;
    let header = r.header().with_context(|| path.display().to_string())?;
    if let Some(h) = &header {
        log.run_ids.push((path.display().to_string(), h.run_id.clone()));
    }
    if log.header.is_none() {
        log.header = header;
        log.format = r.version();
    }
    let first = |log: &mut ChannelLog, d: Direction, seq: u64| {
        if let Some(f) = log.restart_first_seq[d].last_mut() {
            *f = (*f).min(seq);
        }
    };
    while let Some(e) = r.next_entry::<ChannelEntry>().with_context(|| path.display().to_string())? {
        match e {
            ChannelEntry::Dropped { direction, seq, cause } => {
                first(log, direction, seq);
                log.dropped[direction].push((seq, cause));
            }
            ChannelEntry::SenderSilent { direction, last_seq, at_ns } => {
                log.watch.push((direction, true, last_seq, at_ns));
            }
            ChannelEntry::SenderBack { direction, seq, at_ns } => {
                log.watch.push((direction, false, seq, at_ns))
            }
            ChannelEntry::Restarted { count, at_ns } => log.restarts.push((count, at_ns)),
            ChannelEntry::Sample(s) => {
                first(log, s.direction, s.seq);
                on_sample(s);
            }
            ChannelEntry::Lost { direction, seq } => {
                first(log, direction, seq);
                log.lost[direction].push(seq);
            }
            e => scan_entry(log, e),
        }
    }
    log.truncated |= r.truncated();
    Ok(())
}

fn scan_entry(log: &mut ChannelLog, e: ChannelEntry) {
    {
        match e {
            ChannelEntry::Gap { direction, missing, .. } => log.gaps.push((direction, missing)),
            ChannelEntry::Counts { direction, received, undelivered, lost, duplicated, reordered } => {
                // Summed over a channel and its restarts (a killed one wrote none).
                let before = log.counts[direction].unwrap_or_default();
                log.counts[direction] = Some(LinkTotals {
                    received: before.received + received,
                    undelivered,
                    lost: before.lost + lost,
                    duplicated: before.duplicated + duplicated,
                    reordered: before.reordered + reordered,
                });
            }
            ChannelEntry::Switch { direction, from_seq, at_ns, len, name } => {
                let profile = String::from_utf8_lossy(&name[..usize::from(len).min(name.len())]).into_owned();
                log.switches[direction].push(LoggedSwitch { from_seq, at_ns, profile, source: None });
            }
            ChannelEntry::Segment { direction, from_seq, at_ns, source, id, len, name } => {
                let profile = String::from_utf8_lossy(&name[..usize::from(len).min(name.len())]).into_owned();
                log.switches[direction].push(LoggedSwitch {
                    from_seq,
                    at_ns,
                    profile,
                    source: Some((source, id)),
                });
            }
            ChannelEntry::End(end) => log.end = Some(end),
            ChannelEntry::DeliveryFailed { direction, .. } => log.delivery_failures[direction] += 1,
            // Taken by the caller.
            ChannelEntry::Sample(_)
            | ChannelEntry::Lost { .. }
            | ChannelEntry::Dropped { .. }
            | ChannelEntry::SenderSilent { .. }
            | ChannelEntry::SenderBack { .. }
            | ChannelEntry::Restarted { .. } => {}
        }
    }
}

/// The channel's watch of the senders as `summary.json` events (`t_s` from tick
/// 0, found from the released samples' tick stamps).
pub fn channel_watch(log: &ChannelLog, period_ns: u64) -> Vec<crate::summary::EventRecord> {
    let epoch_ns = log.samples.first().map_or(0, |s| s.tick_mono_ns.saturating_sub(s.seq * period_ns));
    let t = |at_ns: u64| at_ns.saturating_sub(epoch_ns) as f64 * 1e-9;
    let mut events: Vec<crate::summary::EventRecord> = log
        .watch
        .iter()
        .map(|(d, silent, seq, at_ns)| crate::summary::EventRecord {
            wall_latency_ms: None,
            t_s: t(*at_ns),
            kind: if *silent { "sender_silent" } else { "sender_back" }.into(),
            detail: if *silent {
                format!(
                    "the {} sender sent nothing for link_timeout_ms (last sequence {})",
                    d.name(),
                    if *seq == u64::MAX { "none".into() } else { seq.to_string() }
                )
            } else {
                format!("the {} sender is back (sequence {seq})", d.name())
            },
        })
        .collect();
    events.extend(log.restarts.iter().map(|(count, at_ns)| crate::summary::EventRecord {
        wall_latency_ms: None,
        t_s: t(*at_ns),
        kind: "restarted".into(),
        detail: format!("channel restarted (restart {count}) with empty queues"),
    }));
    events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    events
}

/// Writes `path` as CSV from a side's tick records.
pub fn write_side_csv(path: &Path, records: &[TickRecord<2>]) -> Result<()> {
    let mut w = RecordWriter::create::<2>(path)?;
    for r in records {
        w.write(r)?;
    }
    w.finish()
}

/// The run's tracking metrics from both sides' records, over the ticks before
/// `until_s` (the first fault; the duration when there was none).
pub fn metrics(
    dt_s: f64,
    master: (&SideLog, &[TickRecord<2>]),
    slave: (&SideLog, &[TickRecord<2>]),
    until_s: f64,
) -> RunMetrics<2> {
    let mut m = RunMetrics::<2>::new(dt_s);
    for r in master.1.iter().filter(|r| r.t_s < until_s) {
        m.observe_side(Role::Master, r);
    }
    for r in slave.1.iter().filter(|r| r.t_s < until_s) {
        m.observe_side(Role::Slave, r);
    }
    let (master, slave) = (master.0, slave.0);
    let last_q =
        |l: &SideLog| l.end.map(|(_, q)| q).or_else(|| l.ticks.last().map(|t| t.q)).unwrap_or([f64::NAN; 2]);
    m.finish(last_q(master), last_q(slave));
    m
}

pub use teleop_common::stats::{Quantiles, histogram_quantiles, quantiles_us};

/// One process's loop timing.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProcessTiming {
    /// Sides: ticks the loop ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks_run: Option<u64>,
    /// Sides: ticks held, not run, after missed deadlines (each is a CSV row
    /// with `held = 1`); `ticks_run + ticks_held` is the run's length.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks_held: Option<u64>,
    /// Channel: copies released to the receivers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_released: Option<u64>,
    /// Channel, real time: releases more than one tick period past their due
    /// time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_releases: Option<u64>,
    /// Sides, real time: actual minus scheduled wake-up, µs.
    pub wake_latency_us: Option<Quantiles>,
    /// Channel, real time: the release error, release minus its target (the
    /// due time less the release lead), µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_latency_us: Option<Quantiles>,
    /// Wake-up to publish (sides), µs.
    pub compute_us: Option<Quantiles>,
    /// How the loop ended and what it allocated and dropped.
    #[serde(flatten)]
    pub end: LoopEnd,
    /// Samples the transport refused to publish (sides) or deliver (channel).
    #[serde(default)]
    pub publish_failures: u64,
    /// CPU time of the whole process over the run, as a share of one core (%).
    pub cpu_percent: Option<f64>,
    /// The log's last frame was torn.
    pub log_truncated: bool,
    /// Sides, real time: did each tick act on the remote sample the virtual
    /// clock gives it (MODEL §7 "Real time"); none for logs before format 9.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeliness: Option<crate::timeliness::Timeliness>,
}

/// How a process's loop ended, from its log: what `summary.json` and
/// `soak.json` both report of every process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopEnd {
    /// Heap allocations of the loop thread after warm-up made by Teleop's own code
    /// (telemetry included; must be 0).
    pub loop_allocations: Option<u64>,
    /// Heap allocations inside iceoryx2 0.10's publish calls (one `Rc` per loaned
    /// sample, an upstream property), reported apart.
    pub transport_allocations: Option<u64>,
    /// Telemetry entries dropped because the queue was full.
    pub dropped_telemetry: Option<u64>,
    /// The real-time settings actually in force.
    pub realtime: Option<String>,
    /// The process ended in order (its log has an end entry).
    pub ended_in_order: bool,
}

impl LoopEnd {
    /// From a log's header and end entry (either may be missing after a crash).
    pub fn new(header: Option<&LogHeader>, end: Option<&RunEnd>) -> Self {
        Self {
            loop_allocations: end.map(|e| e.loop_allocations - e.transport_allocations),
            transport_allocations: end.map(|e| e.transport_allocations),
            dropped_telemetry: end.map(|e| e.dropped_entries),
            realtime: header.map(|h| h.realtime.clone()),
            ended_in_order: end.is_some(),
        }
    }
}

fn cpu_percent(e: &RunEnd) -> Option<f64> {
    (e.wall_ns > 0).then(|| 100.0 * e.cpu_time_ns as f64 / e.wall_ns as f64)
}

impl SideLog {
    /// Every tick's timing, from full or timing-only entries.
    pub fn tick_timings(&self) -> impl Iterator<Item = TickTiming> + '_ {
        self.ticks
            .iter()
            .map(|t| TickTiming {
                k: t.k,
                wake_latency_ns: t.wake_latency_ns,
                compute_ns: t.compute_ns,
                missed_before: t.missed_before,
                remote_seq: t.remote_seq,
            })
            .chain(self.timings.iter().copied())
    }
}

/// A side's timing from its log.
pub fn side_timing(log: &SideLog) -> ProcessTiming {
    ProcessTiming {
        ticks_run: Some(log.tick_timings().count() as u64),
        ticks_held: Some(log.tick_timings().map(|t| t.missed_before).sum()),
        samples_released: None,
        late_releases: None,
        wake_latency_us: quantiles_us(log.tick_timings().map(|t| t.wake_latency_ns)),
        release_latency_us: None,
        compute_us: quantiles_us(log.tick_timings().map(|t| t.compute_ns as i64)),
        end: LoopEnd::new(log.header.as_ref(), log.end.as_ref().map(|(e, _)| e)),
        cpu_percent: log.end.and_then(|(e, _)| cpu_percent(&e)),
        publish_failures: log.publish_failures,
        log_truncated: log.truncated,
        timeliness: None,
    }
}

/// One direction through the channel: totals over the run (the profiles in
/// force and what each did are `summary.json` `network`). Each counter counts
/// one thing; README "Counters" defines them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DirectionStats {
    /// Samples the channel took in.
    pub samples_in: u64,
    /// Copies released to the receiver (a duplicate counts twice).
    pub samples_out: u64,
    /// Samples still held when the run ended (their release was after the end).
    pub undelivered_at_end: u64,
    /// Samples the delay profile's loss dropped (on purpose).
    pub lost_by_profile: u64,
    /// `lost_by_profile / samples_in`.
    pub loss_rate: Option<f64>,
    /// Mean length of runs of consecutive samples lost by the profile.
    pub mean_loss_burst: Option<f64>,
    /// Extra copies the profile delivered.
    pub duplicated: u64,
    /// Samples released after a newer one (free ordering).
    pub reordered: u64,
    /// Samples the receiver ignored as older than one it had used.
    pub stale_dropped_by_receiver: u64,
    /// Released samples the transport refused to deliver.
    pub delivery_failures: u64,
    /// Sequence numbers skipped on the way in (never reached the channel).
    pub sequence_gaps: u64,
    /// Of those, ticks the sender held after missing deadlines (never published).
    pub held_by_sender: u64,
    /// Of those, the ones no held tick, drill or restart explains: lost between
    /// the sender and the channel (shared memory; must be 0).
    pub lost_in_transport: u64,
    /// Samples a `[[faults]]` drill dropped (a blackout; in virtual time also
    /// a frozen sender's, handed over marked withheld).
    pub dropped_by_drill: u64,
    /// Samples the channel dropped to make room in a full queue (queues are
    /// sized for every profile of the run: must be 0).
    #[serde(default)]
    pub dropped_queue_full: u64,
    /// Ticks a `freeze` drill of the sender kept in.
    pub withheld_by_sender: u64,
    /// Ticks the sender's process was down (between its death and its restart's
    /// first tick): never published.
    pub unpublished_while_down: u64,
    /// Samples the sender published that no channel released, lost or dropped
    /// because the channel died with them in flight (or they were sent while
    /// it was down) and was restarted with empty queues.
    pub lost_to_channel_restart: u64,
    /// Release minus due time (real time only), µs.
    pub delay_error_us: Option<Quantiles>,
    /// Sender's publish to the channel's release, µs (real time only; at zero
    /// delay: the forwarding latency).
    pub publish_to_release_us: Option<Quantiles>,
}

/// The channel's statistics per direction and its timing.
pub fn channel_stats(
    log: &ChannelLog,
    sides: PerRole<&SideLog>,
    period_ns: u64,
) -> (PerDirection<DirectionStats>, ProcessTiming) {
    let realtime = log.header.as_ref().is_none_or(|h| h.clock == ClockMode::Realtime);
    let lead_ns = log.release_lead_ns();
    let stats = PerDirection::from_fn(|dir| {
        direction_stats(log, dir, sides[dir.sender()], sides[dir.receiver()], realtime)
    });
    let late =
        realtime.then(|| log.samples.iter().filter(|s| s.usable_ns() - s.due_ns > period_ns).count() as u64);
    let timing = ProcessTiming {
        ticks_run: None,
        ticks_held: None,
        samples_released: Some(log.samples.len() as u64),
        late_releases: late,
        wake_latency_us: None,
        release_latency_us: if realtime {
            quantiles_us(log.samples.iter().map(|s| s.release_error_ns(lead_ns)))
        } else {
            None
        },
        compute_us: None,
        end: LoopEnd::new(log.header.as_ref(), log.end.as_ref()),
        cpu_percent: log.end.as_ref().and_then(cpu_percent),
        publish_failures: log.delivery_failures.m2s + log.delivery_failures.s2m,
        log_truncated: log.truncated,
        timeliness: None,
    };
    (stats, timing)
}

fn direction_stats(
    log: &ChannelLog,
    dir: Direction,
    sender: &SideLog,
    receiver: &SideLog,
    realtime: bool,
) -> DirectionStats {
    let samples: Vec<&ChannelSample> = log.samples.iter().filter(|s| s.direction == dir).collect();
    let gaps: u64 = log.gaps.iter().filter(|(d, _)| *d == dir).map(|(_, n)| n).sum();
    let held: u64 = sender.tick_timings().map(|t| t.missed_before).sum();
    // In real time a frozen sender's samples never reach the channel: gaps.
    let withheld = sender.withheld.len() as u64;
    let withheld_gaps = if realtime { withheld } else { 0 };
    let down = sender.down_ticks(&samples);
    let lost_to_restart = match log.restart_first_seq[dir].iter().copied().filter(|s| *s != u64::MAX).max() {
        None => 0,
        Some(first) => {
            let mut accounted: Vec<u64> = samples.iter().map(|s| s.seq).collect();
            accounted.extend(log.lost[dir].iter().copied());
            accounted.extend(log.dropped[dir].iter().map(|(s, _)| *s));
            accounted.sort_unstable();
            let mut withheld_sorted = sender.withheld.clone();
            withheld_sorted.sort_unstable();
            sender
                .tick_timings()
                .map(|t| t.k)
                .filter(|k| {
                    *k < first
                        && accounted.binary_search(k).is_err()
                        && withheld_sorted.binary_search(k).is_err()
                })
                .count() as u64
        }
    };
    let counts = log.counts[dir];
    let q = |f: &dyn Fn(&ChannelSample) -> i64| {
        // In virtual time due times are virtual: no delay error to speak of.
        if realtime { quantiles_us(samples.iter().map(|s| f(s))) } else { None }
    };
    DirectionStats {
        // A channel that died wrote no totals: with restarts, what the channel
        // processes accounted for (released, dropped, still held, less copies).
        samples_in: if log.restarts.is_empty() {
            counts.map_or(samples.len() as u64, |c| c.received)
        } else {
            (samples.len() as u64
                + log.lost[dir].len() as u64
                + log.dropped[dir].len() as u64
                + counts.map_or(0, |c| c.undelivered))
            .saturating_sub(counts.map_or(0, |c| c.duplicated))
        },
        undelivered_at_end: counts.map_or(0, |c| c.undelivered),
        lost_by_profile: counts.map_or(0, |c| c.lost),
        loss_rate: counts.filter(|c| c.received > 0).map(|c| c.lost as f64 / c.received as f64),
        mean_loss_burst: mean_burst(&log.lost[dir]),
        duplicated: counts.map_or(0, |c| c.duplicated),
        reordered: counts.map_or(0, |c| c.reordered),
        stale_dropped_by_receiver: receiver.end.map_or(0, |(e, _)| e.stale_dropped),
        delivery_failures: log.delivery_failures[dir],
        samples_out: samples.len() as u64,
        sequence_gaps: gaps,
        held_by_sender: held.min(gaps),
        lost_in_transport: gaps.saturating_sub(held + withheld_gaps + down),
        unpublished_while_down: down,
        dropped_by_drill: log.dropped[dir].iter().filter(|(_, c)| *c != DropCause::QueueFull).count() as u64,
        dropped_queue_full: log.dropped[dir].iter().filter(|(_, c)| *c == DropCause::QueueFull).count()
            as u64,
        withheld_by_sender: withheld,
        lost_to_channel_restart: lost_to_restart,
        delay_error_us: q(&|s| s.release_error_ns(log.release_lead_ns())),
        publish_to_release_us: q(&|s| s.release_ns as i64 - s.publish_ns as i64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::telemetry::ChannelSample;
    use teleop_common::vocab::ClockMode;

    fn header(clock: ClockMode) -> LogHeader {
        LogHeader {
            process: teleop_common::vocab::Process::Channel,
            instance: "t".into(),
            rate_hz: 1000.0,
            clock,
            controller: "nftsm".into(),
            scenario: "paper".into(),
            realtime: String::new(),
            run_id: "r".into(),
            release_lead_ns: 0,
        }
    }

    fn sample(direction: Direction, seq: u64, delay_ms: u64, late_us: u64) -> ChannelSample {
        let tick_mono_ns = 1_000_000_000 + seq * 1_000_000;
        let due_ns = tick_mono_ns + delay_ms * 1_000_000;
        ChannelSample {
            direction,
            seq,
            tick_mono_ns,
            publish_ns: tick_mono_ns + 10_000,
            arrival_ns: tick_mono_ns + 20_000,
            due_ns,
            release_ns: due_ns + late_us * 1000,
        }
    }

    #[test]
    fn held_ticks_are_told_from_losses_in_transport() {
        let m2s = Direction::MasterToSlave;
        let mut log = ChannelLog { header: Some(header(ClockMode::Realtime)), ..ChannelLog::default() };
        // m2s: 0..20 at 5 ms; seqs 12..=14 never arrived (3 missing) and the
        // master held 2 ticks: 1 lost in transport.
        for seq in (0..20).filter(|s| !(12..=14).contains(s)) {
            log.samples.push(sample(m2s, seq, 5, 30));
        }
        log.gaps.push((m2s, 3));
        let mut master = SideLog::default();
        master.timings.push(TickTiming {
            k: 14,
            wake_latency_ns: 2_000_000,
            compute_ns: 0,
            missed_before: 2,
            remote_seq: u64::MAX,
        });
        let slave = SideLog::default();
        let (stats, timing) = channel_stats(&log, PerRole { master: &master, slave: &slave }, 1_000_000);
        let d = &stats.m2s;
        assert_eq!((d.sequence_gaps, d.held_by_sender, d.lost_in_transport), (3, 2, 1));
        assert_eq!(d.samples_out, 17);
        assert!((d.delay_error_us.as_ref().expect("error").p50 - 30.0).abs() < 0.1);
        assert_eq!(stats.s2m.samples_out, 0);
        assert_eq!(timing.samples_released, Some(17));
    }

    #[test]
    fn in_virtual_time_no_delay_error_is_reported() {
        let mut log = ChannelLog { header: Some(header(ClockMode::Virtual)), ..ChannelLog::default() };
        log.samples.push(sample(Direction::SlaveToMaster, 0, 600, 0));
        let (stats, timing) = channel_stats(
            &log,
            PerRole { master: &SideLog::default(), slave: &SideLog::default() },
            1_000_000,
        );
        assert_eq!(stats.s2m.samples_out, 1);
        assert!(stats.s2m.delay_error_us.is_none() && timing.release_latency_us.is_none());
        assert_eq!(timing.late_releases, None, "virtual time has no late releases to count");
    }

    #[test]
    fn the_quantiles_of_a_constant_are_exact() {
        let q = quantiles_us(std::iter::repeat_n(600_000_000i64, 5000)).expect("values");
        assert_eq!(
            (q.p50, q.p99, q.p999, q.max, q.count),
            (600_000.0, 600_000.0, 600_000.0, 600_000.0, 5000)
        );
    }

    #[test]
    fn quantiles_cover_the_whole_range_of_values() {
        // 1..=10_000 µs: p50 ≈ 5 ms, p99 ≈ 9.9 ms, max 10 ms (3 significant digits).
        let q = quantiles_us((1..=10_000).map(|us| us * 1000)).expect("values");
        assert!((q.p50 - 5000.0).abs() < 10.0, "{q:?}");
        assert!((q.p99 - 9900.0).abs() < 20.0, "{q:?}");
        assert!((q.max - 10_000.0).abs() < 10.0, "{q:?}");
        assert_eq!(q.count, 10_000);
        assert!(quantiles_us(std::iter::empty()).is_none());
        // Negative latencies (early) count as 0.
        assert_eq!(quantiles_us([-5]).expect("one").max, 0.0);
    }
}
