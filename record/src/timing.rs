//! Loop timing and channel statistics from the logs: each process's ticks
//! run and held, its tick latency and CPU, and each direction's samples from
//! the sender's publish to the receiver (MODEL §7 Real time; the counters are
//! defined once, in WIRE.md's "Every sample accounted for").

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::metrics::RunMetrics;
use teleop_common::telemetry::{ChannelSample, DropCause, LogHeader, RunEnd, TickTiming};
use teleop_common::tick::TickRecord;
use teleop_common::vocab::{ClockMode, Direction, PerDirection, PerRole};

use crate::logs::{ChannelLog, SideLog, mean_burst};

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
