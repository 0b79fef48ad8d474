//! The runtime's binary logs: one versioned encode/decode pair (bincode 2) for
//! every record a process writes, so the format can change in one file.
//!
//! A log is the 8-byte magic `TELEOPLG`, the format version (`u32`, little
//! endian), then frames: a `u32` little-endian length and that many bytes of one
//! bincode-encoded entry. The first frame is a [`LogHeader`]; the rest are
//! [`SideEntry`] (master, slave) or [`ChannelEntry`] (channel). A run that was
//! killed leaves at most a torn last frame, which [`FrameReader`] reports as a
//! truncated tail while every complete frame before it stays readable.

//!
//! The `frames` module holds the codec: the preamble, the framing, the one encoder and
//! the one decoder ([`FrameReader`]).

mod frames;

use bincode::{Decode, Encode};

pub use frames::{FrameReader, LogError, encode_frame, write_preamble};

use crate::safety::{Events, Mode, SafetyEvent};
use crate::tick::TickRecord;
pub use crate::vocab::Direction;
use crate::vocab::{ClockMode, Process};

/// The first bytes of every log.
pub const MAGIC: [u8; 8] = *b"TELEOPLG";
/// The log format version; bump on any change to the entries below.
/// Version 4 typed the header's process and clock; version 3 logs (the same
/// entries, a header of strings) are still read. Version 5 appended the safety
/// entries (side modes and events, channel sender watch), so 3 and 4 read as
/// they are. Version 6 added `f_ext` and `remote_age_ms` to [`SideTick`] and
/// the `Held` entry; logs of versions 3 to 5 are read through
/// [`legacy::SideEntryV5`]. Version 7 appended the channel's
/// [`ChannelEntry::Segment`] (the source of each profile switch), written
/// instead of `Switch`; older logs read as they are. Version 8 added the
/// header's `run_id` (older headers read with an empty one) and the
/// `QueueFull` drop cause. Version 9 added the header's `release_lead_ns` (older
/// headers read with 0, the release at the due instant) and `remote_seq` to
/// [`TickTiming`] (older soak logs read through [`legacy::SideEntryV8`], the
/// remote sample unknown). Version 10 appended [`SideEntry::PlantLate`] and the
/// `plant_late` / `plant_lost` safety events (issue 27); older logs read as
/// they are.
pub const FORMAT_VERSION: u32 = 10;
/// The oldest format version still read.
pub const OLDEST_READABLE_VERSION: u32 = 3;
/// Refuse frames longer than this (a corrupt length must not allocate gigabytes).
pub const MAX_FRAME: usize = 1 << 20;

/// Joints in the logs (the shipped arm).
pub const N: usize = crate::SHIPPED_JOINTS;

/// What a log is about.
#[derive(Debug, Clone, PartialEq, Encode, Decode)]
pub struct LogHeader {
    /// The process that wrote the log.
    pub process: Process,
    /// The run instance.
    pub instance: String,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// How the run's ticks were paced.
    pub clock: ClockMode,
    /// Controller kind.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// The real-time settings actually in force (`policy=… cpu=… mlock=… …`).
    pub realtime: String,
    /// The run this log belongs to (`run_id`; empty in logs before version 8).
    pub run_id: String,
    /// The channel's release lead (ns; MODEL §7 "Real time"): it hands a
    /// sample over this long before its due time, and a logged sample's release
    /// error is `release_ns - (due_ns - release_lead_ns)`. 0 for the sides, in
    /// virtual time, and in logs before version 9.
    pub release_lead_ns: u64,
}

/// One tick of one side, with its timing.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub struct SideTick {
    /// Tick index `k`.
    pub k: u64,
    /// `t_k` (s).
    pub t_s: f64,
    /// `q` (rad).
    pub q: [f64; N],
    /// `q'` (rad/s).
    pub qd: [f64; N],
    /// `q''` (rad/s²).
    pub qdd: [f64; N],
    /// `tau` (N m).
    pub tau: [f64; N],
    /// `e` (rad).
    pub e: [f64; N],
    /// `e'` (rad/s).
    pub ed: [f64; N],
    /// `s`.
    pub s: [f64; N],
    /// `w_hat` (N m).
    pub w_hat: f64,
    /// `theta`, row by rule.
    pub theta: [[f64; N]; crate::control::RULES],
    /// Sequence number of the remote sample used; `u64::MAX` for MODEL §2's history.
    pub remote_seq: u64,
    /// Actual minus scheduled wake-up (ns); 0 in virtual time.
    pub wake_latency_ns: i64,
    /// Time from wake-up to the sample being published (ns).
    pub compute_ns: u64,
    /// Deadlines missed just before this tick (their periods were held, ZOH).
    pub missed_before: u64,
    /// The outside world's torque at `t_k` (N m; format 6).
    pub f_ext: [f64; N],
    /// The age of the remote sample used, the achieved delay (ms; format 6).
    pub remote_age_ms: f64,
}

impl SideTick {
    /// A log entry from a tick record and its timing.
    pub fn new(
        r: &TickRecord<N>,
        remote_seq: Option<u64>,
        wake_latency_ns: i64,
        compute_ns: u64,
        missed_before: u64,
    ) -> Self {
        let mut theta = [[0.0; N]; crate::control::RULES];
        for (i, row) in theta.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = r.theta[(i, j)];
            }
        }
        Self {
            k: r.k,
            t_s: r.t_s,
            q: r.q.into(),
            qd: r.qd.into(),
            qdd: r.qdd.into(),
            tau: r.tau.into(),
            e: r.e.into(),
            ed: r.ed.into(),
            s: r.s.into(),
            w_hat: r.w_hat,
            theta,
            remote_seq: remote_seq.unwrap_or(u64::MAX),
            wake_latency_ns,
            compute_ns,
            missed_before,
            f_ext: r.f_ext.into(),
            remote_age_ms: r.remote_age_ms,
        }
    }

    /// The tick record back (for the CSV writer and the metrics), in `mode`
    /// (the log keeps a side's modes as [`SideEntry::Mode`] changes; its events
    /// as [`SideEntry::Safety`] entries, not in the record).
    pub fn record(&self, mode: Mode) -> TickRecord<N> {
        let theta = nalgebra::SMatrix::<f64, { crate::control::RULES }, N>::from_fn(|i, j| self.theta[i][j]);
        TickRecord {
            k: self.k,
            t_s: self.t_s,
            q: self.q.into(),
            qd: self.qd.into(),
            qdd: self.qdd.into(),
            tau: self.tau.into(),
            e: self.e.into(),
            ed: self.ed.into(),
            s: self.s.into(),
            w_hat: self.w_hat,
            theta,
            mode,
            events: Events::default(),
            f_ext: self.f_ext.into(),
            remote_age_ms: self.remote_age_ms,
            held: false,
            plant_behind_ticks: 0,
        }
    }
}

/// One tick's timing only (soak logs: a few dozen bytes a tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode)]
pub struct TickTiming {
    /// Tick index `k`.
    pub k: u64,
    /// Actual minus scheduled wake-up (ns).
    pub wake_latency_ns: i64,
    /// Time from wake-up to the sample being published (ns).
    pub compute_ns: u64,
    /// Deadlines missed just before this tick.
    pub missed_before: u64,
    /// Sequence number of the remote sample used; `u64::MAX` for MODEL §2's
    /// history, and in logs before version 9 (unknown).
    pub remote_seq: u64,
}

/// What a side's log holds.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub enum SideEntry {
    /// One tick.
    Tick(SideTick),
    /// One tick, timing only.
    Timing(TickTiming),
    /// The last entry of a run that ended in order.
    End {
        /// How it ended.
        end: RunEnd,
        /// `q` after the last tick's integration (rad).
        final_q: [f64; N],
    },
    /// The transport refused to publish tick `k`'s sample (format 4).
    PublishFailed {
        /// The tick.
        k: u64,
    },
    /// From tick `k` on the side is in `mode` (format 5; logged on every change,
    /// so a side's mode at any tick is the last change at or before it).
    Mode {
        /// The first tick in the mode.
        k: u64,
        /// The mode.
        mode: Mode,
    },
    /// A safety event (format 5).
    Safety(SafetyEvent),
    /// A tick the side held (its loop was late; format 6): the state at its
    /// start with the held torque; the controller's values repeat the last
    /// computed tick's.
    Held(SideTick),
    /// A `freeze` drill kept tick `k`'s sample in (format 5).
    Withheld {
        /// The tick.
        k: u64,
    },
    /// The process was restarted: the ticks after this entry come from a new
    /// process that rejoined at tick `k` (format 5).
    Rejoined {
        /// The tick it rejoined at.
        k: u64,
        /// Restarts so far.
        count: u32,
    },
    /// Tick `k` ran on an outside plant's state `behind_ticks` older than its
    /// own, which had not come (real time; format 10).
    PlantLate {
        /// The tick.
        k: u64,
        /// How many ticks older.
        behind_ticks: u64,
    },
}

/// The side entries of formats 3 to 8, read and converted (`f_ext` unknown:
/// NaN; `remote_age_ms` unknown: NaN; a soak tick's remote sample unknown).
pub mod legacy {
    use bincode::{Decode, Encode};

    use super::{N, RunEnd, SideEntry, SideTick, TickTiming};

    /// [`TickTiming`] before format 9 (no remote sequence number).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode)]
    #[allow(missing_docs)]
    pub struct TickTimingV8 {
        pub k: u64,
        pub wake_latency_ns: i64,
        pub compute_ns: u64,
        pub missed_before: u64,
    }

    impl From<TickTimingV8> for TickTiming {
        fn from(t: TickTimingV8) -> Self {
            TickTiming {
                k: t.k,
                wake_latency_ns: t.wake_latency_ns,
                compute_ns: t.compute_ns,
                missed_before: t.missed_before,
                remote_seq: u64::MAX,
            }
        }
    }

    /// [`SideEntry`] of formats 6 to 8 (a soak tick without its remote sample).
    #[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
    #[allow(missing_docs)]
    pub enum SideEntryV8 {
        Tick(SideTick),
        Timing(TickTimingV8),
        End { end: RunEnd, final_q: [f64; N] },
        PublishFailed { k: u64 },
        Mode { k: u64, mode: Mode },
        Safety(SafetyEvent),
        Held(SideTick),
        Withheld { k: u64 },
        Rejoined { k: u64, count: u32 },
    }

    impl From<SideEntryV8> for SideEntry {
        fn from(e: SideEntryV8) -> Self {
            match e {
                SideEntryV8::Tick(t) => SideEntry::Tick(t),
                SideEntryV8::Timing(t) => SideEntry::Timing(t.into()),
                SideEntryV8::End { end, final_q } => SideEntry::End { end, final_q },
                SideEntryV8::PublishFailed { k } => SideEntry::PublishFailed { k },
                SideEntryV8::Mode { k, mode } => SideEntry::Mode { k, mode },
                SideEntryV8::Safety(e) => SideEntry::Safety(e),
                SideEntryV8::Held(t) => SideEntry::Held(t),
                SideEntryV8::Withheld { k } => SideEntry::Withheld { k },
                SideEntryV8::Rejoined { k, count } => SideEntry::Rejoined { k, count },
            }
        }
    }
    use crate::safety::{Mode, SafetyEvent};

    /// [`SideTick`] before format 6.
    #[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
    #[allow(missing_docs)]
    pub struct SideTickV5 {
        pub k: u64,
        pub t_s: f64,
        pub q: [f64; N],
        pub qd: [f64; N],
        pub qdd: [f64; N],
        pub tau: [f64; N],
        pub e: [f64; N],
        pub ed: [f64; N],
        pub s: [f64; N],
        pub w_hat: f64,
        pub theta: [[f64; N]; crate::control::RULES],
        pub remote_seq: u64,
        pub wake_latency_ns: i64,
        pub compute_ns: u64,
        pub missed_before: u64,
    }

    /// [`SideEntry`] before format 6 (the same variants in the same order,
    /// without `Held`).
    #[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
    #[allow(missing_docs)]
    pub enum SideEntryV5 {
        Tick(SideTickV5),
        Timing(TickTimingV8),
        End { end: RunEnd, final_q: [f64; N] },
        PublishFailed { k: u64 },
        Mode { k: u64, mode: Mode },
        Safety(SafetyEvent),
        Withheld { k: u64 },
        Rejoined { k: u64, count: u32 },
    }

    impl From<SideEntryV5> for SideEntry {
        fn from(e: SideEntryV5) -> Self {
            match e {
                SideEntryV5::Tick(t) => SideEntry::Tick(SideTick {
                    k: t.k,
                    t_s: t.t_s,
                    q: t.q,
                    qd: t.qd,
                    qdd: t.qdd,
                    tau: t.tau,
                    e: t.e,
                    ed: t.ed,
                    s: t.s,
                    w_hat: t.w_hat,
                    theta: t.theta,
                    remote_seq: t.remote_seq,
                    wake_latency_ns: t.wake_latency_ns,
                    compute_ns: t.compute_ns,
                    missed_before: t.missed_before,
                    f_ext: [f64::NAN; N],
                    remote_age_ms: f64::NAN,
                }),
                SideEntryV5::Timing(t) => SideEntry::Timing(t.into()),
                SideEntryV5::End { end, final_q } => SideEntry::End { end, final_q },
                SideEntryV5::PublishFailed { k } => SideEntry::PublishFailed { k },
                SideEntryV5::Mode { k, mode } => SideEntry::Mode { k, mode },
                SideEntryV5::Safety(e) => SideEntry::Safety(e),
                SideEntryV5::Withheld { k } => SideEntry::Withheld { k },
                SideEntryV5::Rejoined { k, count } => SideEntry::Rejoined { k, count },
            }
        }
    }
}

/// How a process's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode)]
pub struct RunEnd {
    /// Ticks run (sides) or samples handled (channel).
    pub count: u64,
    /// Deadlines missed over the run (sides).
    pub missed: u64,
    /// Entries that could not enter the telemetry queue because it was full.
    pub dropped_entries: u64,
    /// True if a stop request ended the run before its duration.
    pub stopped_early: bool,
    /// Heap allocations made by the loop's thread after warm-up (counted when the
    /// process runs with the counting allocator).
    pub loop_allocations: u64,
    /// Of those, the ones made inside iceoryx2's publish calls (iceoryx2 0.10
    /// allocates one small `Rc` per loaned sample). `loop_allocations -
    /// transport_allocations` is Teleop's own share and must be 0.
    pub transport_allocations: u64,
    /// CPU time the whole process used by the end (ns, CLOCK_PROCESS_CPUTIME_ID).
    pub cpu_time_ns: u64,
    /// Wall time from the start command to the end (ns).
    pub wall_ns: u64,
    /// Sides: remote samples ignored because a newer one had been used already
    /// (possible only with `free` ordering).
    pub stale_dropped: u64,
}

impl RunEnd {
    /// The end of a process told to stop before it started ticking.
    pub fn not_started(cpu_time_ns: u64) -> Self {
        Self {
            count: 0,
            missed: 0,
            dropped_entries: 0,
            stopped_early: true,
            loop_allocations: 0,
            transport_allocations: 0,
            cpu_time_ns,
            wall_ns: 0,
            stale_dropped: 0,
        }
    }
}

/// One sample through the channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode)]
pub struct ChannelSample {
    /// Direction.
    pub direction: Direction,
    /// The sender's sequence number.
    pub seq: u64,
    /// The sender's tick time, absolute (ns, CLOCK_MONOTONIC; `epoch + seq ·
    /// period`). Every `*_ns` of a channel sample is CLOCK_MONOTONIC.
    pub tick_mono_ns: u64,
    /// When the sender published it (ns).
    pub publish_ns: u64,
    /// When the channel took it in (ns).
    pub arrival_ns: u64,
    /// When the receiver may use it (ns): the receiver's tick at or after
    /// `tick_mono_ns` plus the delay in whole ticks (format 9; before, the
    /// unrounded `tick_mono_ns + delay`, released then).
    pub due_ns: u64,
    /// When it went out (ns): `release_lead_ns` (the log header's) before
    /// `due_ns`, plus the channel's wake-up latency.
    pub release_ns: u64,
}

impl ChannelSample {
    /// When the channel meant to hand it over (ns): its due time less the
    /// release lead (MODEL §7 "Real time").
    #[inline]
    pub fn target_release_ns(&self, lead_ns: u64) -> u64 {
        self.due_ns.saturating_sub(lead_ns)
    }

    /// The channel's release error (ns): how late it handed the sample over
    /// against [`ChannelSample::target_release_ns`].
    #[inline]
    pub fn release_error_ns(&self, lead_ns: u64) -> i64 {
        self.release_ns as i64 - self.target_release_ns(lead_ns) as i64
    }

    /// From when the receiver may use it (ns): its due time, or its release
    /// if the channel was later than that.
    #[inline]
    pub fn usable_ns(&self) -> u64 {
        self.release_ns.max(self.due_ns)
    }
}

/// What the channel's log holds.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub enum ChannelEntry {
    /// One released sample.
    Sample(ChannelSample),
    /// A sequence gap on the way in: `missing` samples before `seq` never arrived.
    Gap {
        /// Direction.
        direction: Direction,
        /// The first sequence number after the gap.
        seq: u64,
        /// How many are missing.
        missing: u64,
    },
    /// From `from_seq` on, this direction follows the profile `name`.
    Switch {
        /// Direction.
        direction: Direction,
        /// The first sequence number under the new profile.
        from_seq: u64,
        /// When the switch took effect (ns, CLOCK_MONOTONIC).
        at_ns: u64,
        /// Bytes of `name` in use.
        len: u8,
        /// The profile's name, UTF-8.
        name: [u8; 47],
    },
    /// The profile dropped this sample.
    Lost {
        /// Direction.
        direction: Direction,
        /// Its sequence number.
        seq: u64,
    },
    /// Per-direction totals, written once at the end.
    Counts {
        /// Direction.
        direction: Direction,
        /// Samples taken in.
        received: u64,
        /// Samples still held when the run ended (due after the end).
        undelivered: u64,
        /// Samples the profile dropped.
        lost: u64,
        /// Extra copies the profile delivered.
        duplicated: u64,
        /// Releases of a sample older than the one released before it.
        reordered: u64,
    },
    /// The last entry of a run that ended in order.
    End(RunEnd),
    /// The transport refused to deliver this released sample (format 4).
    DeliveryFailed {
        /// Direction.
        direction: Direction,
        /// Its sequence number.
        seq: u64,
    },
    /// A `[[faults]]` drill dropped this sample (format 5).
    Dropped {
        /// Direction.
        direction: Direction,
        /// Its sequence number.
        seq: u64,
        /// Which drill.
        cause: DropCause,
    },
    /// The sender of `direction` has sent nothing for `link_timeout_ms`
    /// (format 5).
    SenderSilent {
        /// Direction.
        direction: Direction,
        /// The last sequence number it sent (`u64::MAX`: none yet).
        last_seq: u64,
        /// When the channel noticed (ns, CLOCK_MONOTONIC).
        at_ns: u64,
    },
    /// A silent sender is sending again (format 5).
    SenderBack {
        /// Direction.
        direction: Direction,
        /// The sequence number that came.
        seq: u64,
        /// When it came (ns, CLOCK_MONOTONIC).
        at_ns: u64,
    },
    /// This channel process is a restart: it began with empty queues at
    /// `at_ns` (format 5).
    Restarted {
        /// Restarts of the channel so far.
        count: u32,
        /// When it took over (ns, CLOCK_MONOTONIC).
        at_ns: u64,
    },
    /// From `from_seq` on, this direction follows the profile `name`, which
    /// came from `source` (format 7; replaces [`ChannelEntry::Switch`]).
    Segment {
        /// Direction.
        direction: Direction,
        /// The first sequence number under the new profile.
        from_seq: u64,
        /// When the switch took effect (ns, CLOCK_MONOTONIC).
        at_ns: u64,
        /// `schedule` or `live_swap`.
        source: crate::network::SegmentSource,
        /// A schedule switch: its index among the direction's
        /// `[[channel.schedule]]` entries; a live swap: the id the channel's
        /// control thread gave it in `channel.swaps.jsonl`.
        id: u64,
        /// Bytes of `name` in use.
        len: u8,
        /// The profile's name, UTF-8.
        name: [u8; 47],
    },
}

/// Why the channel dropped a sample (a drill, or a full queue).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode)]
pub enum DropCause {
    /// A `blackout` of its direction.
    Blackout,
    /// A `freeze` of its sender (virtual clock: the sender still hands the
    /// sample over, so that the clock can go on, and the channel drops it).
    SenderFrozen,
    /// Not a drill: the channel's queue was full and its oldest sample made
    /// room (queues are sized for every profile of the run, so this is a bug
    /// or a profile's tail past its estimate; counted, never silent).
    QueueFull,
}

impl ChannelEntry {
    /// A segment entry (the name is cut to 47 bytes).
    pub fn segment(
        direction: Direction,
        from_seq: u64,
        at_ns: u64,
        source: crate::network::SegmentSource,
        id: u64,
        profile: &str,
    ) -> Self {
        let bytes = profile.as_bytes();
        let n = bytes.len().min(47);
        let mut name = [0u8; 47];
        name[..n].copy_from_slice(&bytes[..n]);
        Self::Segment { direction, from_seq, at_ns, source, id, len: n as u8, name }
    }
}
