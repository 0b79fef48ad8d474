//! `summary.json` `network` of a `teleop run`: every profile segment in force
//! per direction, rebuilt from the channel's log and `channel.swaps.jsonl`.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::network::{ConfiguredLink, Profile, SWAPS_FILE, SegmentSource, SwapRecord};
use teleop_common::scenario::{Network, Scenario};
use teleop_common::stats::DelayHistogram;
use teleop_common::telemetry::DropCause;
use teleop_common::vocab::Direction;

use crate::logs::ChannelLog;
use crate::summary::{AchievedLink, DirectionNetwork, NetworkSegment, NetworkSummary, RefusedSwap};

/// Reads `channel.swaps.jsonl` in `dir` (none: no swap was asked for).
pub fn read_swaps(dir: &Path) -> Result<Vec<SwapRecord>> {
    let path = dir.join(SWAPS_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(Vec::new()) };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{} line {}: not a swap record", path.display(), i + 1))
        })
        .collect()
}

/// Where a segment starts, and what it is.
struct Start {
    from_seq: u64,
    profile: String,
    description: String,
    source: SegmentSource,
    configured: Option<ConfiguredLink>,
}

impl Start {
    fn of(from_seq: u64, p: &Profile, source: SegmentSource) -> Self {
        Self {
            from_seq,
            profile: p.name.clone(),
            description: p.description.clone(),
            source,
            configured: Some(ConfiguredLink::of(p)),
        }
    }
}

/// The segments of one direction in order: the scenario's profile from
/// sequence 0 (and again from the first sample of each restarted channel,
/// which starts afresh), then every logged switch; of several starting at the
/// same sample only the last was in force.
fn starts(log: &ChannelLog, sc: &Scenario, swaps: &[SwapRecord], dir: Direction) -> Vec<Start> {
    let scenario = sc.network.profile(dir);
    let schedule = Network::direction_schedule(&sc.schedule, dir);
    let mut list: Vec<(u8, Start)> = vec![(0, Start::of(0, &scenario, SegmentSource::Scenario))];
    for &first in log.restart_first_seq[dir].iter().filter(|s| **s != u64::MAX) {
        list.push((0, Start::of(first, &scenario, SegmentSource::Scenario)));
    }
    for w in &log.switches[dir] {
        let start = match w.source {
            Some((SegmentSource::Schedule, i)) => {
                schedule.get(i as usize).map(|(_, p)| Start::of(w.from_seq, p, SegmentSource::Schedule))
            }
            Some((SegmentSource::LiveSwap, id)) => swaps.iter().find(|r| r.id == id).map(|r| Start {
                from_seq: w.from_seq,
                profile: w.profile.clone(),
                description: r.description.clone().unwrap_or_default(),
                source: SegmentSource::LiveSwap,
                configured: r.configured.clone(),
            }),
            // Older logs do not say: a scheduled profile of that name, else a
            // live swap (its figures unknown).
            _ => None,
        };
        let start = start.unwrap_or_else(|| match schedule.iter().find(|(_, p)| p.name == w.profile) {
            Some((_, p)) => Start::of(w.from_seq, p, SegmentSource::Schedule),
            None => Start {
                from_seq: w.from_seq,
                profile: w.profile.clone(),
                description: String::new(),
                source: SegmentSource::LiveSwap,
                configured: None,
            },
        });
        list.push((1, start));
    }
    list.sort_by_key(|(rank, s)| (s.from_seq, *rank));
    let mut out: Vec<Start> = Vec::new();
    for (_, s) in list {
        if out.last().is_some_and(|l| l.from_seq == s.from_seq) {
            out.pop();
        }
        out.push(s);
    }
    out
}

/// `network` of a run from its channel log, `channel.swaps.jsonl` and the
/// scenario. The achieved delay of a released copy is its release minus the
/// sender's tick time (in virtual time the receiver tick it was released for:
/// whole ticks, as in `teleop sim`).
pub fn run_network(log: &ChannelLog, sc: &Scenario, swaps: &[SwapRecord]) -> NetworkSummary {
    let rate = sc.timing.rate_hz;
    let direction = |dir: Direction| {
        let starts = starts(log, sc, swaps, dir);
        let samples: Vec<_> = log.samples.iter().filter(|s| s.direction == dir).collect();
        let undelivered = log.counts[dir].map_or(0, |c| c.undelivered);
        let n = starts.len();
        let segments = starts
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let to = starts.get(i + 1).map_or(u64::MAX, |n| n.from_seq);
                let inside = |seq: u64| seq >= s.from_seq && seq < to;
                let mut delay = DelayHistogram::new();
                let mut released: Vec<u64> = Vec::new();
                for x in samples.iter().filter(|x| inside(x.seq)) {
                    // The achieved delay: from the sender's tick to when the receiver
                    // may use it (its due tick, or a late release).
                    delay.record(x.usable_ns().saturating_sub(x.tick_mono_ns));
                    released.push(x.seq);
                }
                let samples_out = released.len() as u64;
                released.sort_unstable();
                released.dedup();
                let lost = log.lost[dir].iter().filter(|q| inside(**q)).count() as u64;
                let dropped = log.dropped[dir]
                    .iter()
                    .filter(|(q, cause)| inside(*q) && *cause == DropCause::Blackout)
                    .count() as u64;
                // Samples still held at the end were sent last: the last segment's.
                let held = if i + 1 == n { undelivered } else { 0 };
                let samples_in = released.len() as u64 + lost + dropped + held;
                NetworkSegment {
                    profile: s.profile.clone(),
                    description: s.description.clone(),
                    source: s.source,
                    from_seq: s.from_seq,
                    from_t_s: s.from_seq as f64 / rate,
                    configured: s.configured.clone(),
                    achieved: AchievedLink {
                        samples_in,
                        samples_out,
                        lost_by_profile: lost,
                        dropped_by_drill: dropped,
                        loss_rate: (samples_in > 0).then(|| lost as f64 / samples_in as f64),
                        delay_ms: delay.quantiles_ms(),
                    },
                }
            })
            .collect();
        DirectionNetwork { segments }
    };
    let epoch_ns =
        log.samples.first().map_or(0, |s| s.tick_mono_ns.saturating_sub(s.seq * sc.timing.period_ns()));
    NetworkSummary {
        m2s: direction(Direction::MasterToSlave),
        s2m: direction(Direction::SlaveToMaster),
        refused_swaps: swaps
            .iter()
            .filter_map(|r| {
                Some(RefusedSwap {
                    t_s: r.id.saturating_sub(epoch_ns) as f64 / 1e9,
                    request: r.request.clone(),
                    error: r.error.clone()?,
                })
            })
            .collect(),
    }
}
