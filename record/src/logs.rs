//! Reading the runtime's telemetry logs back and turning them into the same
//! `master.csv`, `slave.csv` and `summary.json` that `teleop sim` writes, plus
//! loop timing and channel statistics.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::metrics::SafetyTally;
use teleop_common::safety::{Mode, SafetyEvent};
use teleop_common::telemetry::{
    ChannelEntry, ChannelSample, DropCause, FrameReader, LogHeader, RunEnd, SideEntry, SideTick, TickTiming,
};
use teleop_common::tick::TickRecord;
use teleop_common::vocab::{Direction, PerDirection, Process};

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
    /// Ticks that ran on an outside plant's older state `(k, ticks behind)`
    /// (real time, format 10), in order.
    pub plant_late: Vec<(u64, u64)>,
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
    crate::dir::RunDir::new(dir).restarts(process)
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
    let first = dir.join(crate::dir::log_name(process, 0));
    read_side_log_into(&first, &mut log)?;
    check(&first, &log)?;
    for n in restart_numbers(dir, process) {
        log.end = None;
        let path = dir.join(crate::dir::log_name(process, n));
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
            SideEntry::PlantLate { k, behind_ticks } => log.plant_late.push((k, behind_ticks)),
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
        let (mut mi, mut ei, mut pi) = (0, 0, 0);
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
                while pi < self.plant_late.len() && self.plant_late[pi].0 < t.k {
                    pi += 1;
                }
                if let Some((_, behind)) = self.plant_late.get(pi).filter(|(k, _)| *k == t.k) {
                    r.plant_behind_ticks = *behind;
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
    scan_channel_log_into(&dir.join(crate::dir::log_name(Process::Channel, 0)), &mut log, &mut |s| {
        samples.push(s)
    })?;
    for n in restart_numbers(dir, Process::Channel) {
        let path = dir.join(crate::dir::log_name(Process::Channel, n));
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
