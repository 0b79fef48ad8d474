//! A soak's analysis: its three logs into a [`SoakReport`], streaming the
//! channel's (a sample per tick per direction) so that hours fit in constant
//! memory.

use std::path::Path;

use anyhow::Result;
use hdrhistogram::Histogram;
use teleop_common::control::Role;
use teleop_common::telemetry::TickTiming;
use teleop_common::vocab::{Direction, PerDirection, PerProcess, PerRole, Process};

use super::cyclictest::CyclictestResult;
use super::resources::Resources;
use super::{
    Baseline, ChannelSoak, DirectionSoak, Drift, Interval, ProcessSoak, Ratios, SOAK_SCHEMA_VERSION,
    SideSoak, SoakReport, WorstWake, hist, hist_of,
};
use crate::logs::{ChannelLog, SideLog, read_side_log, scan_channel_log};
use crate::timeliness::{OnTime, held_runs, staggered, stall_episodes};
use crate::timing::{Quantiles, histogram_quantiles};

/// Cuts `(tick_mono_ns, value_ns, missed)` points, in time order, into intervals of a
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

    fn push(&mut self, tick_mono_ns: u64, value_ns: i64, missed: u64) {
        let index = tick_mono_ns / self.width_ns;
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

/// Worst wake-ups kept per side, each a distinct event.
pub(crate) const WORST: usize = 10;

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

fn quantiles_of(values: &[i64]) -> Option<Quantiles> {
    crate::timing::quantiles_us(values.iter().copied())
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

/// The worst wake-ups of `role`, each with the other side's lateness in the same
/// window, and the window `(from, to)` in ns since the epoch (for the channel's).
fn worst_beside_the_other_side(
    timings: &PerRole<Vec<TickTiming>>,
    role: Role,
    period_ns: u64,
) -> Vec<(WorstWake, u64, u64)> {
    let other = &timings[other_side(role)];
    worst_wake_ups(&timings[role], period_ns)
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
        .collect()
}

/// One direction's figures, accumulated while the channel's log streams by.
struct Acc {
    epoch_ns: Option<u64>,
    out: u64,
    error: Histogram<u64>,
    series: IntervalSeries,
}

/// The channel's log is the big one (a sample per tick per direction): it is
/// streamed into per-direction histograms and series, never held whole. The
/// worst wake-ups learn the channel's error in their windows on the way.
fn stream_channel(
    out: &Path,
    period_ns: u64,
    interval_s: f64,
    worst: &mut PerRole<Vec<(WorstWake, u64, u64)>>,
    on_time: &mut Option<PerDirection<OnTime>>,
) -> Result<(ChannelLog, PerDirection<Acc>)> {
    let acc = || -> Result<Acc> {
        Ok(Acc {
            epoch_ns: None,
            out: 0,
            error: Histogram::new(3)?,
            series: IntervalSeries::new(interval_s)?,
        })
    };
    let mut accs = PerDirection { m2s: acc()?, s2m: acc()? };
    let path = out.join(crate::dir::log_name(teleop_common::vocab::Process::Channel, 0));
    let lead_ns = crate::logs::read_header(&path).map_or(0, |h| h.release_lead_ns);
    let ch = scan_channel_log(&path, |s| {
        let a = &mut accs[s.direction];
        // A sample's `tick_mono_ns` is its sender's tick time on CLOCK_MONOTONIC,
        // `epoch + seq · period`: the run's epoch is one sample away.
        let epoch = *a.epoch_ns.get_or_insert(s.tick_mono_ns.saturating_sub(s.seq * period_ns));
        let error = s.release_error_ns(lead_ns);
        let _ = a.error.record(error.max(0) as u64);
        a.series.push(s.tick_mono_ns.saturating_sub(epoch), error, 0);
        a.out += 1;
        if let Some(f) = on_time.as_mut() {
            f[s.direction].sample(&s);
        }
        let due = s.target_release_ns(lead_ns).saturating_sub(epoch);
        for (w, from, to) in worst.master.iter_mut().chain(worst.slave.iter_mut()) {
            if (*from..=*to).contains(&due) {
                w.channel_error_us = w.channel_error_us.max(error as f64 / 1e3);
                w.shared |= 2.0 * error as f64 / 1e3 >= w.latency_us;
            }
        }
    })?;
    Ok((ch, accs))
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
        master: read_side_log(&crate::dir::RunDir::new(out).log(teleop_common::vocab::Process::Master, 0))?,
        slave: read_side_log(&crate::dir::RunDir::new(out).log(teleop_common::vocab::Process::Slave, 0))?,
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
    let run_ids: Vec<(String, String)> = logs.iter().flat_map(|(_, l)| l.run_ids.clone()).collect();
    let stalls = stall_episodes(PerRole::from_fn(|r| held_runs(&logs[r])), rate_hz);
    // What each side used against what the virtual clock gives it, followed
    // while the channel's log streams by (logs of format 9 on).
    let channel_path = out.join(crate::dir::log_name(teleop_common::vocab::Process::Channel, 0));
    let channel_header = crate::logs::read_header(&channel_path);
    let mut on_time =
        (logs.master.format >= 9 && logs.slave.format >= 9 && channel_header.is_some()).then(|| {
            let stagger = staggered(channel_header.as_ref());
            PerDirection::from_fn(|d: Direction| OnTime::new(d, &logs[d.receiver()], period_ns, stagger))
        });
    drop(logs);
    let mut worst = PerRole::from_fn(|role| worst_beside_the_other_side(&timings, role, period_ns));
    drop(timings);
    let (ch, accs) = stream_channel(out, period_ns, interval_s, &mut worst, &mut on_time)?;
    let timeliness =
        on_time.map(|PerDirection { m2s, s2m }| PerRole { master: s2m.finish(), slave: m2s.finish() });
    // The three logs are of one soak.
    let run_id = teleop_common::run_id::check_one_run(
        run_ids.iter().chain(ch.run_ids.iter()).map(|(f, id)| (f.clone(), id.as_str())),
    )
    .map_err(anyhow::Error::msg)?
    .unwrap_or_default();
    let direction = |dir: Direction, a: Acc| -> Result<DirectionSoak> {
        let gaps: u64 = ch.gaps.iter().filter(|(d, _)| *d == dir).map(|(_, n)| n).sum();
        let held = sides[dir.sender()].missed_ticks;
        let counts = ch.counts[dir].unwrap_or_default();
        Ok(DirectionSoak {
            samples_in: counts.received,
            samples_out: a.out,
            undelivered_at_end: counts.undelivered,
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
        run_id,
        duration_s,
        ran_s,
        stopped_early: ran_s + 0.5 / rate_hz < duration_s,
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
        timeliness,
        stalls,
        host: None,
        verdict: None,
    })
}

/// The ratios of the sides' wake latency to cyclictest's.
pub fn baseline_of(report: &SoakReport, c: CyclictestResult) -> Baseline {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(k: u64, late_us: i64, missed: u64) -> TickTiming {
        TickTiming {
            k,
            wake_latency_ns: late_us * 1000,
            compute_ns: 5_000,
            missed_before: missed,
            remote_seq: u64::MAX,
        }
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
