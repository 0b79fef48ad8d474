//! Whether a real-time run was the experiment the virtual clock defines
//! (MODEL §7 "Real time"): per side, did each tick act on the remote sample the
//! virtual clock gives it at that tick ([`Timeliness`]), and where did the loops
//! stall ([`StallReport`]: runs of held ticks, and a periodic pattern among
//! them).
//!
//! Both are computed from the logs alone: the channel's log has every released
//! sample's due time on its receiver's grid, a side's log the remote sample each
//! tick used and the ticks it held.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::telemetry::{ChannelSample, LogHeader};
use teleop_common::vocab::{Direction, PerRole};

use crate::logs::SideLog;

/// No remote sample (MODEL §2's history), as a side logs it.
const NONE: u64 = u64::MAX;

/// How one side's ticks met the virtual clock (`summary.json`, `soak.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timeliness {
    /// Ticks the side ran (held ticks act on nothing and are not counted).
    pub ticks: u64,
    /// Of those, ticks whose remote sample is the one the virtual clock would
    /// use at that tick: the freshest released sample due by it.
    pub on_time: u64,
    /// `on_time / ticks` (1 for a run without ticks).
    pub on_time_fraction: f64,
    /// Ticks that used a sample the virtual clock would not give yet: the
    /// delay shortened. Always 0 (the receiver holds a sample until its due
    /// tick); counted so that it is checked.
    pub early_ticks: u64,
    /// Remote samples first used one or more periods after the virtual clock
    /// would have (a late release or the receiver's own late tick).
    pub late_samples: LateSamples,
    /// The first tick that was not on time, if any.
    pub first_late_tick: Option<u64>,
}

/// Samples used late, and by how much (periods).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LateSamples {
    /// How many.
    pub count: u64,
    /// The largest lateness (periods; 0 without late samples).
    pub max_periods: u64,
    /// The mean lateness of the late ones (periods; 0 without).
    pub mean_periods: f64,
    /// `(periods late, samples)`, by lateness; lateness above 10 periods is
    /// counted at 10.
    pub by_periods: Vec<(u64, u64)>,
}

/// Follows one direction's released samples (in the channel's release order,
/// which is due order) beside its receiver's ticks (in tick order), in constant
/// memory beyond the ticks themselves: at each receiver tick, the sample the
/// virtual clock gives is the freshest one due by then.
#[derive(Debug)]
pub struct OnTime {
    /// The receiver's ticks `(k, remote seq used)`, by `k`.
    ticks: Vec<(u64, u64)>,
    next: usize,
    period_ns: u64,
    /// Half a period when the run was staggered and the receiver is the slave
    /// (its grid is half a period after the master's), minus half for the master.
    receiver_offset_ns: i64,
    receiver_epoch_ns: Option<i64>,
    /// The freshest sample due by the current tick.
    expected: u64,
    /// Samples the virtual clock has put in use but the side has not used yet:
    /// `(seq, tick it became the one to use)`.
    owed: VecDeque<(u64, u64)>,
    on_time: u64,
    early: u64,
    first_late: Option<u64>,
    late_count: u64,
    late_sum: u64,
    late_max: u64,
    by_periods: [u64; 11],
}

impl OnTime {
    /// The follower of `direction` at `period_ns`, its receiver's log
    /// `receiver`; `stagger` if the run staggered the slave.
    pub fn new(direction: Direction, receiver: &SideLog, period_ns: u64, stagger: bool) -> Self {
        let mut ticks: Vec<(u64, u64)> = receiver.tick_timings().map(|t| (t.k, t.remote_seq)).collect();
        ticks.sort_unstable_by_key(|t| t.0);
        let half = (period_ns / 2) as i64;
        let receiver_offset_ns = match (stagger, direction.receiver()) {
            (false, _) => 0,
            (true, Role::Slave) => half,
            (true, Role::Master) => -half,
        };
        Self {
            ticks,
            next: 0,
            period_ns,
            receiver_offset_ns,
            receiver_epoch_ns: None,
            expected: NONE,
            owed: VecDeque::new(),
            on_time: 0,
            early: 0,
            first_late: None,
            late_count: 0,
            late_sum: 0,
            late_max: 0,
            by_periods: [0; 11],
        }
    }

    /// The receiver tick a released sample is due at.
    fn due_tick(&mut self, s: &ChannelSample) -> u64 {
        let epoch = *self.receiver_epoch_ns.get_or_insert_with(|| {
            s.tick_mono_ns as i64 - (s.seq * self.period_ns) as i64 + self.receiver_offset_ns
        });
        let rel = s.due_ns as i64 - epoch;
        if rel <= 0 { 0 } else { (rel as f64 / self.period_ns as f64).round() as u64 }
    }

    /// One released sample of the direction.
    pub fn sample(&mut self, s: &ChannelSample) {
        let due = self.due_tick(s);
        self.ticks_before(due);
        if self.expected == NONE || s.seq > self.expected {
            self.expected = s.seq;
            self.owed.push_back((s.seq, due));
        }
    }

    /// Judges every receiver tick before `tick` against what is due so far.
    fn ticks_before(&mut self, tick: u64) {
        while let Some(&(k, used)) = self.ticks.get(self.next) {
            if k >= tick {
                break;
            }
            self.next += 1;
            self.judge(k, used);
        }
    }

    fn judge(&mut self, k: u64, used: u64) {
        let used_some = used != NONE;
        let expected_some = self.expected != NONE;
        match (used_some, expected_some) {
            (false, false) => self.on_time += 1,
            (true, false) => self.early += 1,
            (_, true) if used_some && used == self.expected => self.on_time += 1,
            (_, true) if used_some && used > self.expected => self.early += 1,
            _ => {
                self.first_late.get_or_insert(k);
            }
        }
        // Every sample owed and now used (or passed over: a fresher one used).
        while let Some(&(seq, at)) = self.owed.front() {
            if !used_some || used < seq {
                break;
            }
            self.owed.pop_front();
            let late = k.saturating_sub(at);
            if late > 0 {
                self.late_count += 1;
                self.late_sum += late;
                self.late_max = self.late_max.max(late);
                self.by_periods[late.min(10) as usize] += 1;
            }
        }
    }

    /// The account, once every sample was seen.
    pub fn finish(mut self) -> Timeliness {
        self.ticks_before(u64::MAX);
        let ticks = self.ticks.len() as u64;
        Timeliness {
            ticks,
            on_time: self.on_time,
            on_time_fraction: if ticks == 0 { 1.0 } else { self.on_time as f64 / ticks as f64 },
            early_ticks: self.early,
            late_samples: LateSamples {
                count: self.late_count,
                max_periods: self.late_max,
                mean_periods: if self.late_count == 0 {
                    0.0
                } else {
                    self.late_sum as f64 / self.late_count as f64
                },
                by_periods: (1..=10)
                    .filter(|&p| self.by_periods[p] > 0)
                    .map(|p| (p as u64, self.by_periods[p]))
                    .collect(),
            },
            first_late_tick: self.first_late,
        }
    }
}

/// True if the channel's header says the run was staggered.
pub fn staggered(header: Option<&LogHeader>) -> bool {
    header.is_some_and(|h| h.realtime.contains("stagger=half-period"))
}

/// Each side's timeliness from the channel's released samples and the sides'
/// logs; `None` for logs before format 9 (the channel released at the due
/// instant then, and soak logs did not keep the remote sample).
pub fn timeliness(
    samples: &[ChannelSample],
    channel_header: Option<&LogHeader>,
    channel_format: u32,
    sides: PerRole<&SideLog>,
    period_ns: u64,
) -> Option<PerRole<Timeliness>> {
    if channel_format < 9 || sides.master.format < 9 || sides.slave.format < 9 {
        return None;
    }
    let stagger = staggered(channel_header);
    let mut to_slave = OnTime::new(Direction::MasterToSlave, sides.slave, period_ns, stagger);
    let mut to_master = OnTime::new(Direction::SlaveToMaster, sides.master, period_ns, stagger);
    for s in samples {
        match s.direction {
            Direction::MasterToSlave => to_slave.sample(s),
            Direction::SlaveToMaster => to_master.sample(s),
        }
    }
    Some(PerRole { master: to_master.finish(), slave: to_slave.finish() })
}

/// A run of held ticks on one side or both (`soak.json`, `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StallEpisode {
    /// Its first held tick's time (s since tick 0).
    pub start_s: f64,
    /// From its first held tick to the end of its last (ms).
    pub length_ms: f64,
    /// Held ticks of each side in it.
    pub held: PerRole<u64>,
    /// `master`, `slave` or `both`.
    pub sides: String,
    /// `start` modulo 100 ms (ms): a fixed phase across episodes is a stall on
    /// the run's own 100 ms grid.
    pub phase_100ms_ms: f64,
    /// `start` modulo 1 s (ms).
    pub phase_1s_ms: f64,
}

/// A periodic pattern among the episodes: their starts gather at one phase of
/// a grid (Rayleigh's test of circular uniformity).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Periodic {
    /// The grid (ms): 100 or 1000, or the period a search found (`searched`).
    pub grid_ms: f64,
    /// The mean phase of the starts on it (ms).
    pub phase_ms: f64,
    /// The mean resultant length (0: phases spread evenly; 1: all at one phase).
    pub resultant: f64,
    /// Rayleigh's p-value: the chance of a concentration this strong among
    /// this many episodes placed at random (for a searched period, at any of
    /// the periods tried).
    pub p_value: f64,
    /// True when `grid_ms` is not one of the run's grids but the period found
    /// by a search over periods ([`period_search`]): a stall from outside the
    /// run's clock (on this project's VM, the kernel's DAMON thread `kdamond`
    /// every 512 ms). Absent in `soak.json` and `summary.json` when false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub searched: bool,
}

/// The stall episodes of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StallReport {
    /// How many episodes.
    pub count: u64,
    /// Of those, shared by both sides.
    pub shared: u64,
    /// Held ticks in all of them, per side.
    pub held: PerRole<u64>,
    /// The first [`MAX_EPISODES_LISTED`] episodes, in time order.
    pub episodes: Vec<StallEpisode>,
    /// A periodic pattern, if the starts gather on the 100 ms or the 1 s grid,
    /// or, failing both, at one phase of a period a search finds.
    pub periodic: Vec<Periodic>,
}

/// Episodes listed in full; the counts cover all.
pub const MAX_EPISODES_LISTED: usize = 1000;
/// Held ticks at most this far apart (s) belong to one episode.
pub const EPISODE_GAP_S: f64 = 0.010;
/// Episodes needed before a pattern is looked for.
pub const MIN_EPISODES_FOR_PATTERN: usize = 5;
/// The p-value under which a concentration of phases is a pattern.
pub const PATTERN_P_VALUE: f64 = 1e-3;
/// Episodes needed before a period is searched for.
pub const MIN_EPISODES_FOR_SEARCH: usize = 10;
/// The shortest period searched (ms): episodes are at least [`EPISODE_GAP_S`]
/// apart, so a shorter one could not be told from a run of them.
pub const SEARCH_MIN_PERIOD_MS: f64 = 40.0;
/// The longest period searched (ms), and at most the starts' span over
/// [`SEARCH_MIN_CYCLES`].
pub const SEARCH_MAX_PERIOD_MS: f64 = 5000.0;
/// Cycles of a period the starts must span for it to be searched.
pub const SEARCH_MIN_CYCLES: f64 = 20.0;
/// The first this many episodes are searched (bounding the work).
pub const SEARCH_MAX_EPISODES: usize = 2000;
/// At most this many periods are tried (in a long run the shortest period
/// tried is then longer than [`SEARCH_MIN_PERIOD_MS`]).
pub const SEARCH_MAX_TRIALS: usize = 200_000;
/// Trial frequencies per independent one (one per 1/span).
pub const SEARCH_OVERSAMPLING: f64 = 5.0;
/// A pattern every `P` gathers as strongly on `P/2`, `P/3`, … (its events
/// fall at one phase of those too), and much less on `2P`, `3P`, … (half, a
/// third of its events at each of two, three phases): the period reported is
/// the longest multiple `k·P` of the strongest `P` whose concentration is at
/// least this share of `P`'s.
pub const SEARCH_FUNDAMENTAL_SHARE: f64 = 0.5;

/// The stall episodes from each side's held runs `(first held tick, held
/// ticks)`, at `rate_hz`.
pub fn stall_episodes(held: PerRole<Vec<(u64, u64)>>, rate_hz: f64) -> StallReport {
    let mut runs: Vec<(u64, u64, Role)> = Vec::new();
    for r in [Role::Master, Role::Slave] {
        runs.extend(held[r].iter().filter(|(_, n)| *n > 0).map(|&(k, n)| (k, n, r)));
    }
    runs.sort_unstable_by_key(|r| r.0);
    let gap_ticks = (EPISODE_GAP_S * rate_hz).ceil() as u64;
    let period_ms = 1e3 / rate_hz;
    let mut episodes: Vec<(u64, u64, PerRole<u64>)> = Vec::new();
    for (k, n, role) in runs {
        match episodes.last_mut() {
            Some((_, end, h)) if k <= *end + gap_ticks => {
                *end = (*end).max(k + n);
                h[role] += n;
            }
            _ => {
                let mut h = PerRole::<u64>::default();
                h[role] = n;
                episodes.push((k, k + n, h));
            }
        }
    }
    let mut report = StallReport { count: episodes.len() as u64, ..StallReport::default() };
    let starts_ms: Vec<f64> = episodes.iter().map(|e| e.0 as f64 * period_ms).collect();
    for (start, end, h) in &episodes {
        let both = h.master > 0 && h.slave > 0;
        report.shared += u64::from(both);
        report.held.master += h.master;
        report.held.slave += h.slave;
        if report.episodes.len() < MAX_EPISODES_LISTED {
            let start_ms = *start as f64 * period_ms;
            report.episodes.push(StallEpisode {
                start_s: start_ms / 1e3,
                length_ms: (end - start) as f64 * period_ms,
                held: *h,
                sides: if both {
                    "both"
                } else if h.master > 0 {
                    "master"
                } else {
                    "slave"
                }
                .into(),
                phase_100ms_ms: start_ms.rem_euclid(100.0),
                phase_1s_ms: start_ms.rem_euclid(1000.0),
            });
        }
    }
    if starts_ms.len() >= MIN_EPISODES_FOR_PATTERN {
        for grid_ms in [100.0, 1000.0] {
            let p = rayleigh(&starts_ms, grid_ms);
            if p.p_value < PATTERN_P_VALUE {
                report.periodic.push(p);
            }
        }
    }
    if report.periodic.is_empty() {
        report.periodic.extend(period_search(&starts_ms));
    }
    report
}

/// The period at which the episodes' starts (ms since tick 0, in order) gather
/// at one phase, if they do: Rayleigh's statistic at trial periods from
/// [`SEARCH_MIN_PERIOD_MS`] to [`SEARCH_MAX_PERIOD_MS`] (frequencies
/// [`SEARCH_OVERSAMPLING`] to each independent one), the strongest one's
/// longest multiple that keeps [`SEARCH_FUNDAMENTAL_SHARE`] of its
/// concentration (the fundamental), its p-value multiplied by the
/// number of independent frequencies tried (Bonferroni), a pattern under
/// [`PATTERN_P_VALUE`]. Post-run work only: up to [`SEARCH_MAX_EPISODES`] ×
/// [`SEARCH_MAX_TRIALS`] phase evaluations.
pub fn period_search(starts_ms: &[f64]) -> Option<Periodic> {
    let starts = &starts_ms[..starts_ms.len().min(SEARCH_MAX_EPISODES)];
    let (first, last) = (*starts.first()?, *starts.last()?);
    let span_ms = last - first;
    let longest_ms = SEARCH_MAX_PERIOD_MS.min(span_ms / SEARCH_MIN_CYCLES);
    if starts.len() < MIN_EPISODES_FOR_SEARCH || longest_ms <= SEARCH_MIN_PERIOD_MS {
        return None;
    }
    let step = 1.0 / (SEARCH_OVERSAMPLING * span_ms);
    let low = 1.0 / longest_ms;
    let high = (1.0 / SEARCH_MIN_PERIOD_MS).min(low + step * SEARCH_MAX_TRIALS as f64);
    let concentration = |frequency: f64| {
        let (c, s) = starts.iter().fold((0.0, 0.0), |(c, s), t| {
            let (sin, cos) = (std::f64::consts::TAU * frequency * (t - first)).sin_cos();
            (c + cos, s + sin)
        });
        c * c + s * s
    };
    let (strongest, z) = (0..)
        .map(|i| low + i as f64 * step)
        .take_while(|f| *f <= high)
        .map(|f| (f, concentration(f)))
        .fold((low, 0.0), |best, t| if t.1 > best.1 { t } else { best });
    let fundamental = (2..)
        .map(|k| strongest / k as f64)
        .take_while(|f| *f >= low)
        .filter(|f| concentration(*f) >= SEARCH_FUNDAMENTAL_SHARE * z)
        .last()
        .unwrap_or(strongest);
    let mut found = rayleigh(starts, 1.0 / fundamental);
    let independent = (span_ms * (high - low)).max(1.0);
    found.p_value = (found.p_value * independent).min(1.0);
    found.searched = true;
    (found.p_value < PATTERN_P_VALUE).then_some(found)
}

/// Rayleigh's test of the starts' phases on a grid of `grid_ms`.
fn rayleigh(starts_ms: &[f64], grid_ms: f64) -> Periodic {
    let n = starts_ms.len() as f64;
    let (c, s) = starts_ms.iter().fold((0.0, 0.0), |(c, s), t| {
        let a = std::f64::consts::TAU * t.rem_euclid(grid_ms) / grid_ms;
        (c + a.cos(), s + a.sin())
    });
    let rn = (c * c + s * s).sqrt();
    let resultant = rn / n;
    // Zar's approximation of the Rayleigh p-value (Biostatistical Analysis, 27.4).
    let p_value = ((1.0 + 4.0 * n + 4.0 * (n * n - rn * rn)).sqrt() - (1.0 + 2.0 * n)).exp().clamp(0.0, 1.0);
    Periodic {
        grid_ms,
        phase_ms: (s.atan2(c).rem_euclid(std::f64::consts::TAU)) / std::f64::consts::TAU * grid_ms,
        resultant,
        p_value,
        searched: false,
    }
}

/// A side's held runs `(first held tick, held ticks)` from its log.
pub fn held_runs(log: &SideLog) -> Vec<(u64, u64)> {
    log.tick_timings()
        .filter(|t| t.missed_before > 0)
        .map(|t| (t.k - t.missed_before, t.missed_before))
        .collect()
}

#[cfg(test)]
mod tests {
    use teleop_common::telemetry::TickTiming;

    use super::*;

    #[test]
    fn a_planted_stall_every_second_at_one_phase_is_found_as_a_pattern() {
        // Both sides hold 8 ticks at 66 ms past every second (and a few
        // scattered single ticks): 20 shared episodes on the 1 s grid.
        let rate = 1000.0;
        let mut held = PerRole::<Vec<(u64, u64)>>::default();
        for s in 0..20u64 {
            held.master.push((s * 1000 + 66, 8));
            held.slave.push((s * 1000 + 67, 7));
        }
        for k in [12_345u64, 15_432, 17_777] {
            held.slave.push((k, 1));
        }
        let r = stall_episodes(held, rate);
        assert_eq!(r.count, 23);
        assert_eq!(r.shared, 20);
        assert_eq!(r.held.master, 160);
        let first = &r.episodes[0];
        assert_eq!(first.sides, "both");
        assert!((first.phase_1s_ms - 66.0).abs() < 1e-9 && (first.length_ms - 8.0).abs() < 1e-9);
        let on_1s = r.periodic.iter().find(|p| p.grid_ms == 1000.0).expect("the 1 s pattern");
        assert!((on_1s.phase_ms - 66.0).abs() < 80.0, "phase {}", on_1s.phase_ms);
        assert!(on_1s.p_value < 1e-6);
    }

    #[test]
    fn a_planted_stall_every_512_ms_off_the_runs_grids_is_found_by_the_search() {
        // 4 kHz: one side holds 2 ticks every 2048 ticks (512 ms: kdamond on
        // this project's VM) at 104 ms past tick 0, in 3 of every 4 cycles;
        // 80 more episodes scattered (a fixed LCG). 60 s.
        let rate = 4000.0;
        let mut held = PerRole::<Vec<(u64, u64)>>::default();
        for c in (0..117u64).filter(|c| c % 4 != 3) {
            held.master.push((416 + c * 2048, 2));
        }
        let mut x = 99u64;
        for _ in 0..80 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            held.slave.push(((x >> 33) % 240_000, 1));
        }
        let r = stall_episodes(held, rate);
        assert!(r.periodic.iter().all(|p| p.grid_ms != 100.0 && p.grid_ms != 1000.0), "{:?}", r.periodic);
        let p = r.periodic.iter().find(|p| p.searched).expect("the 512 ms pattern");
        assert!((p.grid_ms - 512.0).abs() < 1.0, "period {} ms, not 512 (nor 256, 170.7, …)", p.grid_ms);
        assert!((p.phase_ms - 104.0).abs() < 5.0, "phase {}", p.phase_ms);
        assert!(p.p_value < 1e-6, "p {}", p.p_value);
    }

    #[test]
    fn a_search_finds_nothing_among_random_stalls() {
        // 50 runs of 10-200 episodes at random over 60 s: no period.
        let mut x = 7u64;
        let mut next = || {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            x >> 33
        };
        for _ in 0..50 {
            let n = 10 + next() % 190;
            let mut starts: Vec<f64> = (0..n).map(|_| (next() % 60_000_000) as f64 / 1e3).collect();
            starts.sort_by(f64::total_cmp);
            assert_eq!(period_search(&starts), None, "{n} random starts");
        }
    }

    #[test]
    fn scattered_stalls_are_no_pattern() {
        let mut held = PerRole::<Vec<(u64, u64)>>::default();
        // Pseudo-random starts (a fixed LCG), far apart.
        let mut x = 12_345u64;
        for _ in 0..40 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            held.master.push(((x >> 33) % 600_000, 1));
        }
        let r = stall_episodes(held, 1000.0);
        assert!(r.periodic.is_empty(), "{:?}", r.periodic);
        assert_eq!(r.shared, 0);
    }

    fn side(ticks: &[(u64, u64)]) -> SideLog {
        SideLog {
            format: 9,
            timings: ticks
                .iter()
                .map(|&(k, seq)| TickTiming {
                    k,
                    wake_latency_ns: 0,
                    compute_ns: 0,
                    missed_before: 0,
                    remote_seq: seq,
                })
                .collect(),
            ..SideLog::default()
        }
    }

    fn released(seq: u64, due_tick: u64) -> ChannelSample {
        let p = 1_000_000;
        ChannelSample {
            direction: Direction::MasterToSlave,
            seq,
            tick_mono_ns: 5_000_000_000 + seq * p,
            publish_ns: 0,
            arrival_ns: 0,
            due_ns: 5_000_000_000 + due_tick * p,
            release_ns: 0,
        }
    }

    #[test]
    fn a_tick_on_the_sample_before_the_due_one_is_late_and_says_by_how_much() {
        // Seq s due at tick s + 3. The slave used seq 1 at tick 5 (seq 2 was due):
        // seq 2 is one period late; every other tick is on time.
        let ticks: Vec<(u64, u64)> = (0..8)
            .map(|k| {
                (
                    k,
                    if k < 3 {
                        NONE
                    } else if k == 5 {
                        1
                    } else {
                        k - 3
                    },
                )
            })
            .collect();
        let mut f = OnTime::new(Direction::MasterToSlave, &side(&ticks), 1_000_000, false);
        for s in 0..6 {
            f.sample(&released(s, s + 3));
        }
        let t = f.finish();
        assert_eq!((t.ticks, t.on_time, t.early_ticks), (8, 7, 0));
        assert_eq!(t.first_late_tick, Some(5));
        assert_eq!((t.late_samples.count, t.late_samples.max_periods), (1, 1));
    }

    #[test]
    fn a_sample_used_before_its_due_tick_is_counted_early() {
        let ticks = [(0, NONE), (1, 0), (2, 0)];
        let mut f = OnTime::new(Direction::MasterToSlave, &side(&ticks), 1_000_000, false);
        f.sample(&released(0, 2));
        let t = f.finish();
        assert_eq!(t.early_ticks, 1, "{t:?}");
        assert_eq!(t.on_time, 2);
    }
}
