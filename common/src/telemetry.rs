//! The runtime's binary logs: one versioned encode/decode pair (bincode 2) for
//! every record a process writes, so the format can change in one file.
//!
//! A log is the 8-byte magic `TELEOPLG`, the format version (`u32`, little
//! endian), then frames: a `u32` little-endian length and that many bytes of one
//! bincode-encoded entry. The first frame is a [`LogHeader`]; the rest are
//! [`SideEntry`] (master, slave) or [`ChannelEntry`] (channel). A run that was
//! killed leaves at most a torn last frame, which [`FrameReader`] reports as a
//! truncated tail while every complete frame before it stays readable.

use std::io::{self, Read, Write};

use bincode::{Decode, Encode};

use crate::tick::TickRecord;
pub use crate::vocab::Direction;
use crate::vocab::{ClockMode, Process};

/// The first bytes of every log.
pub const MAGIC: [u8; 8] = *b"TELEOPLG";
/// The log format version; bump on any change to the entries below.
/// Version 4 typed the header's process and clock; version 3 logs (the same
/// entries, a header of strings) are still read.
pub const FORMAT_VERSION: u32 = 4;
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
}

/// The header of a version 3 log: the same fields as strings.
#[derive(Debug, Clone, Decode)]
#[cfg_attr(test, derive(Encode))]
struct LogHeaderV3 {
    process: String,
    instance: String,
    rate_hz: f64,
    clock: String,
    controller: String,
    scenario: String,
    realtime: String,
}

impl LogHeaderV3 {
    fn upgrade(self) -> Result<LogHeader, String> {
        Ok(LogHeader {
            process: self.process.parse()?,
            instance: self.instance,
            rate_hz: self.rate_hz,
            clock: self.clock.parse()?,
            controller: self.controller,
            scenario: self.scenario,
            realtime: self.realtime,
        })
    }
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
        }
    }

    /// The tick record back (for the CSV writer and the metrics).
    pub fn record(&self) -> TickRecord<N> {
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
    /// The sender's tick time (ns).
    pub t_ns: u64,
    /// When the sender published it (ns).
    pub publish_ns: u64,
    /// When the channel took it in (ns).
    pub arrival_ns: u64,
    /// When it was due out: `t_ns + delay` (ns).
    pub due_ns: u64,
    /// When it went out (ns).
    pub release_ns: u64,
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
}

impl ChannelEntry {
    /// A switch entry (the name is cut to 47 bytes).
    pub fn switch(direction: Direction, from_seq: u64, at_ns: u64, profile: &str) -> Self {
        let bytes = profile.as_bytes();
        let n = bytes.len().min(47);
        let mut name = [0u8; 47];
        name[..n].copy_from_slice(&bytes[..n]);
        Self::Switch { direction, from_seq, at_ns, len: n as u8, name }
    }
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_little_endian().with_fixed_int_encoding()
}

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read.
    #[error("reading the log: {0}")]
    Io(#[from] io::Error),
    /// Not a Teleop log, or another format version.
    #[error("not a Teleop log of format version {FORMAT_VERSION} (found {0})")]
    Format(String),
    /// A frame did not decode.
    #[error("frame {frame}: {message}")]
    Decode {
        /// 0-based frame index.
        frame: u64,
        /// The decoder's message.
        message: String,
    },
}

/// Writes the magic and version.
pub fn write_preamble<W: Write>(w: &mut W) -> io::Result<()> {
    w.write_all(&MAGIC)?;
    w.write_all(&FORMAT_VERSION.to_le_bytes())
}

/// Encodes one entry as a frame (the one encoder).
pub fn encode_frame<T: Encode, W: Write>(entry: &T, w: &mut W) -> io::Result<()> {
    let bytes = bincode::encode_to_vec(entry, config()).map_err(io::Error::other)?;
    w.write_all(&(bytes.len() as u32).to_le_bytes())?;
    w.write_all(&bytes)
}

/// Reads frames back: the one decoder, for finished logs and for logs still
/// being written. A frame that is not complete yet (the writer is behind, or was
/// killed mid-write) is kept: the next call goes on reading it, so a follower
/// calls [`FrameReader::next_entry`] again once the file has grown.
#[derive(Debug)]
pub struct FrameReader<R> {
    r: R,
    version: u32,
    frame: u64,
    /// The bytes of the frame being read (length prefix, then payload).
    buf: Vec<u8>,
    /// How many of them are in.
    have: usize,
}

impl<R: Read> FrameReader<R> {
    /// Checks the preamble.
    pub fn new(mut r: R) -> Result<Self, LogError> {
        let mut pre = [0u8; 12];
        let n = read_full(&mut r, &mut pre)?;
        if n < pre.len() {
            return Err(LogError::Format("a file shorter than the preamble".into()));
        }
        if pre[..8] != MAGIC {
            return Err(LogError::Format("no TELEOPLG magic".into()));
        }
        let version = u32::from_le_bytes([pre[8], pre[9], pre[10], pre[11]]);
        if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(LogError::Format(format!("version {version}")));
        }
        Ok(Self { r, version, frame: 0, buf: Vec::new(), have: 0 })
    }

    /// The format version of this log.
    pub fn version(&self) -> u32 {
        self.version
    }

    /// The header, the first frame (`None` if it is not complete yet).
    pub fn header(&mut self) -> Result<Option<LogHeader>, LogError> {
        if self.version == 3 {
            let frame = self.frame;
            return self
                .next_entry::<LogHeaderV3>()?
                .map(LogHeaderV3::upgrade)
                .transpose()
                .map_err(|message| LogError::Decode { frame, message });
        }
        self.next_entry::<LogHeader>()
    }

    /// Reads until `self.buf` holds `n` bytes; false if the input ended first.
    fn fill(&mut self, n: usize) -> io::Result<bool> {
        if self.buf.len() < n {
            self.buf.resize(n, 0);
        }
        while self.have < n {
            match self.r.read(&mut self.buf[self.have..n]) {
                Ok(0) => return Ok(false),
                Ok(k) => self.have += k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(true)
    }

    /// The next entry; `None` at the end of the input or inside a frame that is
    /// not complete (see [`FrameReader::truncated`]).
    pub fn next_entry<T: Decode<()>>(&mut self) -> Result<Option<T>, LogError> {
        if !self.fill(4)? {
            return Ok(None);
        }
        let len = u32::from_le_bytes([self.buf[0], self.buf[1], self.buf[2], self.buf[3]]) as usize;
        if len > MAX_FRAME {
            return Err(LogError::Decode {
                frame: self.frame,
                message: format!("frame length {len} is too large (at most {MAX_FRAME})"),
            });
        }
        if !self.fill(4 + len)? {
            return Ok(None);
        }
        let (v, _) = bincode::decode_from_slice(&self.buf[4..4 + len], config())
            .map_err(|e| LogError::Decode { frame: self.frame, message: e.to_string() })?;
        self.have = 0;
        self.frame += 1;
        Ok(Some(v))
    }

    /// True if the input ended inside a frame (the writer was killed mid-write,
    /// or is still writing it).
    pub fn truncated(&self) -> bool {
        self.have > 0
    }
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> LogHeader {
        LogHeader {
            process: Process::Master,
            instance: "t".into(),
            rate_hz: 1000.0,
            clock: ClockMode::Virtual,
            controller: "nftsm".into(),
            scenario: "paper".into(),
            realtime: "policy=SCHED_OTHER".into(),
        }
    }

    #[test]
    fn a_torn_last_frame_keeps_every_frame_before_it() {
        let mut bytes = Vec::new();
        write_preamble(&mut bytes).unwrap();
        encode_frame(&header(), &mut bytes).unwrap();
        let end = SideEntry::End {
            end: RunEnd {
                count: 3,
                missed: 1,
                dropped_entries: 0,
                stopped_early: true,
                loop_allocations: 0,
                transport_allocations: 0,
                cpu_time_ns: 5,
                wall_ns: 7,
                stale_dropped: 0,
            },
            final_q: [0.5, -0.5],
        };
        encode_frame(&end, &mut bytes).unwrap();
        let whole = bytes.len();
        encode_frame(&end, &mut bytes).unwrap();
        bytes.truncate(whole + 5); // killed mid-frame
        let mut r = FrameReader::new(bytes.as_slice()).unwrap();
        assert_eq!(r.header().unwrap(), Some(header()));
        assert_eq!(r.next_entry::<SideEntry>().unwrap(), Some(end));
        assert_eq!(r.next_entry::<SideEntry>().unwrap(), None);
        assert!(r.truncated());
    }

    #[test]
    fn a_growing_log_is_followed_frame_by_frame() {
        let mut bytes = Vec::new();
        write_preamble(&mut bytes).unwrap();
        encode_frame(&header(), &mut bytes).unwrap();
        let entry =
            SideEntry::Timing(TickTiming { k: 4, wake_latency_ns: -3, compute_ns: 9, missed_before: 1 });
        encode_frame(&entry, &mut bytes).unwrap();
        // The reader sees the file grow a few bytes at a time.
        let shared = std::rc::Rc::new(std::cell::RefCell::new((bytes, 0usize, 13usize)));
        struct Growing(std::rc::Rc<std::cell::RefCell<(Vec<u8>, usize, usize)>>);
        impl Read for Growing {
            fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
                let mut s = self.0.borrow_mut();
                let (ref bytes, ref mut pos, visible) = *s;
                let n = out.len().min(visible.min(bytes.len()) - *pos);
                out[..n].copy_from_slice(&bytes[*pos..*pos + n]);
                *pos += n;
                Ok(n)
            }
        }
        let mut r = FrameReader::new(Growing(shared.clone())).unwrap();
        let mut got = Vec::new();
        let mut header_seen = None;
        let total = shared.borrow().0.len();
        for visible in (13..=total).step_by(3).chain([total]) {
            shared.borrow_mut().2 = visible;
            if header_seen.is_none() {
                header_seen = r.header().unwrap();
                if header_seen.is_none() {
                    continue;
                }
            }
            while let Some(e) = r.next_entry::<SideEntry>().unwrap() {
                got.push(e);
            }
        }
        assert_eq!(header_seen, Some(header()));
        assert_eq!(got, [entry]);
        assert!(!r.truncated());
    }

    #[test]
    fn a_version_3_log_is_still_read() {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&3u32.to_le_bytes());
        let h = header();
        let v3 = LogHeaderV3 {
            process: "master".into(),
            instance: h.instance.clone(),
            rate_hz: h.rate_hz,
            clock: "virtual".into(),
            controller: h.controller.clone(),
            scenario: h.scenario.clone(),
            realtime: h.realtime.clone(),
        };
        encode_frame(&v3, &mut bytes).unwrap();
        let mut r = FrameReader::new(bytes.as_slice()).unwrap();
        assert_eq!(r.version(), 3);
        assert_eq!(r.header().unwrap(), Some(h));
    }

    use proptest::prelude::*;

    fn roundtrip<T: Encode + Decode<()> + PartialEq + std::fmt::Debug>(v: &T) -> T {
        let mut bytes = Vec::new();
        write_preamble(&mut bytes).unwrap();
        encode_frame(v, &mut bytes).unwrap();
        FrameReader::new(bytes.as_slice()).unwrap().next_entry::<T>().unwrap().unwrap()
    }

    proptest! {
        #[test]
        fn side_ticks_roundtrip(k in any::<u64>(), x in prop::array::uniform2(any::<f64>()),
                                lat in any::<i64>(), seq in any::<u64>()) {
            let t = SideTick {
                k, t_s: x[0], q: x, qd: x, qdd: x, tau: x, e: x, ed: x, s: x, w_hat: x[1],
                theta: [x; crate::control::RULES], remote_seq: seq, wake_latency_ns: lat,
                compute_ns: seq / 2, missed_before: k / 3,
            };
            let back = roundtrip(&SideEntry::Tick(t));
            // Compare bit patterns: NaN != NaN but must survive the codec.
            let SideEntry::Tick(b) = back else { panic!("variant changed") };
            prop_assert_eq!(b.k, t.k);
            prop_assert_eq!(b.q.map(f64::to_bits), t.q.map(f64::to_bits));
            prop_assert_eq!(b.theta[4].map(f64::to_bits), t.theta[4].map(f64::to_bits));
            prop_assert_eq!((b.remote_seq, b.wake_latency_ns, b.compute_ns, b.missed_before),
                            (t.remote_seq, t.wake_latency_ns, t.compute_ns, t.missed_before));
        }

        #[test]
        fn channel_entries_roundtrip(seq in any::<u64>(), a in any::<u64>(), b in any::<u64>(), up in any::<bool>()) {
            let direction = if up { Direction::MasterToSlave } else { Direction::SlaveToMaster };
            let s = ChannelEntry::Sample(ChannelSample {
                direction, seq, t_ns: a, publish_ns: b, arrival_ns: a ^ b, due_ns: a / 2, release_ns: b / 2,
            });
            prop_assert_eq!(roundtrip(&s), s);
            let g = ChannelEntry::Gap { direction, seq, missing: a };
            prop_assert_eq!(roundtrip(&g), g);
        }
    }

    #[test]
    fn other_files_are_refused() {
        assert!(FrameReader::new(&b"PNG....."[..]).is_err());
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&99u32.to_le_bytes());
        assert!(matches!(FrameReader::new(bytes.as_slice()), Err(LogError::Format(_))));
    }
}
