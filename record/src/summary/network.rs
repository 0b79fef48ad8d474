//! The summary's network (MODEL §6): each direction's segments, what each
//! achieved, and the swaps refused.

use serde::{Deserialize, Serialize};
use teleop_common::network::{ConfiguredLink, SegmentSource};
use teleop_common::stats::Quantiles;
use teleop_common::vocab::{Direction, PerDirection};

/// What the samples sent under one segment got.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AchievedLink {
    /// Samples sent under it that reached the link (the channel took them in).
    pub samples_in: u64,
    /// Copies released to the receiver (a duplicate counts twice).
    pub samples_out: u64,
    /// Of `samples_in`, dropped by the profile's loss.
    pub lost_by_profile: u64,
    /// Of `samples_in`, dropped by a `[[faults]]` drill.
    pub dropped_by_drill: u64,
    /// `lost_by_profile / samples_in`; null when nothing came.
    pub loss_rate: Option<f64>,
    /// Each released copy's delay, release minus the sender's tick time (ms):
    /// in `sim` and the virtual clock whole ticks, in real time the wall clock.
    pub delay_ms: Option<Quantiles>,
}

/// One stretch of a direction under one profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSegment {
    /// The profile's name.
    pub profile: String,
    /// Its one-line description.
    pub description: String,
    /// `scenario` (from tick 0), `schedule` (`[[channel.schedule]]`) or
    /// `live_swap` (`teleop profile set`).
    pub source: SegmentSource,
    /// The first sequence number (= the sender's tick) under it.
    pub from_seq: u64,
    /// That tick's time (s).
    pub from_t_s: f64,
    /// What the profile promised (null: a live swap in a log older than
    /// format 7, whose figures were not recorded).
    pub configured: Option<ConfiguredLink>,
    /// What the samples got.
    pub achieved: AchievedLink,
}

/// One direction of the network: every profile segment actually in force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectionNetwork {
    /// In order; the first from sequence 0.
    pub segments: Vec<NetworkSegment>,
}

impl DirectionNetwork {
    /// The profiles in order, `wifi-lossy → lan`.
    pub fn profiles_line(&self) -> String {
        self.segments.iter().map(|s| s.profile.as_str()).collect::<Vec<_>>().join(" → ")
    }
}

/// A live swap the channel refused (`teleop run` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefusedSwap {
    /// When it was asked for (s since tick 0).
    pub t_s: f64,
    /// What was asked for (a library name or a file).
    pub request: String,
    /// Why it was refused.
    pub error: String,
}

/// `summary.json` `network`: per direction, what ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSummary {
    /// Master → slave.
    pub m2s: DirectionNetwork,
    /// Slave → master.
    pub s2m: DirectionNetwork,
    /// Live swaps refused (`teleop run` only; omitted when none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused_swaps: Vec<RefusedSwap>,
}

impl NetworkSummary {
    /// The network of a simulation: the segments its links went through.
    pub fn of_simulation<A, PM, RM, PS, RS, const N: usize>(
        sim: &teleop_common::sim::Simulation<A, PM, RM, PS, RS, N>,
        rate_hz: f64,
    ) -> Self
    where
        A: teleop_common::plant::Arm<N>,
        PM: teleop_common::plant::Plant<N>,
        RM: teleop_common::safety::SafeState<N>,
        PS: teleop_common::plant::Plant<N>,
        RS: teleop_common::safety::SafeState<N>,
    {
        let direction = |d: Direction| DirectionNetwork {
            segments: sim
                .link(d)
                .segments()
                .map(|g| {
                    let from_seq = g.from_seq.unwrap_or(0);
                    NetworkSegment {
                        profile: g.profile.clone(),
                        description: g.description.clone(),
                        source: g.source,
                        from_seq,
                        from_t_s: from_seq as f64 / rate_hz,
                        configured: Some(g.configured.clone()),
                        achieved: AchievedLink {
                            samples_in: g.sent,
                            samples_out: g.released,
                            lost_by_profile: g.lost,
                            dropped_by_drill: g.blacked_out,
                            loss_rate: (g.sent > 0).then(|| g.lost as f64 / g.sent as f64),
                            delay_ms: g.achieved_delay.quantiles_ms(),
                        },
                    }
                })
                .collect(),
        };
        Self {
            m2s: direction(Direction::MasterToSlave),
            s2m: direction(Direction::SlaveToMaster),
            refused_swaps: Vec::new(),
        }
    }

    /// The two directions, keyed by direction.
    pub fn directions(&self) -> PerDirection<&DirectionNetwork> {
        PerDirection { m2s: &self.m2s, s2m: &self.s2m }
    }

    /// One line per segment: `m2s  0.000 s  wifi-lossy (scenario)  delay 5 ms sd 2 ms → p50 5.0 ms  loss 3.85% → 5.94%`.
    pub fn lines(&self) -> String {
        let mut out = String::new();
        for (name, d) in self.directions().iter().map(|(d, n)| (d.name(), *n)) {
            for g in &d.segments {
                let a = &g.achieved;
                // Figures of a few samples are said to be so (a segment of 3
                // delays measured out of 2000 sent is no p50 of the profile).
                let measured = a.delay_ms.as_ref().map_or(0, |q| q.count);
                let few = if a.samples_in > 0 && measured * 10 < a.samples_in {
                    format!("  (delay of {measured} of {} samples)", a.samples_in)
                } else {
                    String::new()
                };
                out.push_str(&format!(
                    "{name:<4} from {:>8.3} s  {:<14} {:<9}  delay {} → p50 {} max {}  loss {} → {}{few}\n",
                    g.from_t_s,
                    g.profile,
                    g.source.name(),
                    g.configured.as_ref().map_or_else(|| "?".into(), ConfiguredLink::delay_words),
                    a.delay_ms.as_ref().map_or_else(|| "-".into(), |q| format!("{:.1} ms", q.p50)),
                    a.delay_ms.as_ref().map_or_else(|| "-".into(), |q| format!("{:.1} ms", q.max)),
                    g.configured
                        .as_ref()
                        .map_or_else(|| "?".into(), |c| format!("{:.2}%", 100.0 * c.loss_rate)),
                    a.loss_rate.map_or_else(|| "-".into(), |r| format!("{:.2}%", 100.0 * r)),
                ));
            }
        }
        for r in &self.refused_swaps {
            out.push_str(&format!("swap at {:.3} s refused: {} ({})\n", r.t_s, r.request, r.error));
        }
        out
    }
}
