//! The log codec: preamble, frames, the one encoder and the one decoder.

use std::io::{self, Read, Write};

use bincode::{Decode, Encode};

use super::{FORMAT_VERSION, LogHeader, MAGIC, MAX_FRAME, OLDEST_READABLE_VERSION};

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
            run_id: String::new(),
            release_lead_ns: 0,
        })
    }
}

/// The header of a version 4 to 7 log: no run id.
#[derive(Debug, Clone, Decode)]
struct LogHeaderV7 {
    process: crate::vocab::Process,
    instance: String,
    rate_hz: f64,
    clock: crate::vocab::ClockMode,
    controller: String,
    scenario: String,
    realtime: String,
}

impl LogHeaderV7 {
    fn upgrade(self) -> LogHeader {
        LogHeader {
            process: self.process,
            instance: self.instance,
            rate_hz: self.rate_hz,
            clock: self.clock,
            controller: self.controller,
            scenario: self.scenario,
            realtime: self.realtime,
            run_id: String::new(),
            release_lead_ns: 0,
        }
    }
}

/// The header of a version 8 log: no release lead.
#[derive(Debug, Clone, Decode)]
struct LogHeaderV8 {
    process: crate::vocab::Process,
    instance: String,
    rate_hz: f64,
    clock: crate::vocab::ClockMode,
    controller: String,
    scenario: String,
    realtime: String,
    run_id: String,
}

impl LogHeaderV8 {
    fn upgrade(self) -> LogHeader {
        LogHeader {
            process: self.process,
            instance: self.instance,
            rate_hz: self.rate_hz,
            clock: self.clock,
            controller: self.controller,
            scenario: self.scenario,
            realtime: self.realtime,
            run_id: self.run_id,
            release_lead_ns: 0,
        }
    }
}

/// The one bincode configuration. The limit bounds what decoding may allocate
/// to one frame's worth: a corrupt length inside a frame (a string's, say)
/// is an error, not a multi-gigabyte allocation.
fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_little_endian().with_fixed_int_encoding().with_limit::<MAX_FRAME>()
}

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read.
    #[error("reading the log")]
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
        if self.version < 8 {
            return Ok(self.next_entry::<LogHeaderV7>()?.map(LogHeaderV7::upgrade));
        }
        if self.version < 9 {
            return Ok(self.next_entry::<LogHeaderV8>()?.map(LogHeaderV8::upgrade));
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
    use crate::telemetry::{ChannelEntry, ChannelSample, Direction, RunEnd, SideEntry, SideTick, TickTiming};
    use crate::vocab::{ClockMode, Process};

    fn header() -> LogHeader {
        LogHeader {
            process: Process::Master,
            instance: "t".into(),
            rate_hz: 1000.0,
            clock: ClockMode::Virtual,
            controller: "nftsm".into(),
            scenario: "paper".into(),
            realtime: "policy=SCHED_OTHER".into(),
            run_id: "20261216T163512Z-3f9a1c2b".into(),
            release_lead_ns: 1_000_000,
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
        let entry = SideEntry::Timing(TickTiming {
            k: 4,
            wake_latency_ns: -3,
            compute_ns: 9,
            missed_before: 1,
            remote_seq: 2,
        });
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
        assert_eq!(r.header().unwrap(), Some(LogHeader { run_id: String::new(), release_lead_ns: 0, ..h }));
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
                compute_ns: seq / 2, missed_before: k / 3, f_ext: [x[1], x[0]], remote_age_ms: x[0],
            };
            let back = roundtrip(&SideEntry::Tick(t));
            // Compare bit patterns: NaN != NaN but must survive the codec.
            let SideEntry::Tick(b) = back else { panic!("variant changed") };
            prop_assert_eq!(b.k, t.k);
            prop_assert_eq!(b.q.map(f64::to_bits), t.q.map(f64::to_bits));
            prop_assert_eq!(b.theta[4].map(f64::to_bits), t.theta[4].map(f64::to_bits));
            prop_assert_eq!((b.remote_seq, b.wake_latency_ns, b.compute_ns, b.missed_before),
                            (t.remote_seq, t.wake_latency_ns, t.compute_ns, t.missed_before));
            prop_assert_eq!(b.f_ext.map(f64::to_bits), t.f_ext.map(f64::to_bits));
            prop_assert_eq!(b.remote_age_ms.to_bits(), t.remote_age_ms.to_bits());
        }

        #[test]
        fn channel_entries_roundtrip(seq in any::<u64>(), a in any::<u64>(), b in any::<u64>(), up in any::<bool>()) {
            let direction = if up { Direction::MasterToSlave } else { Direction::SlaveToMaster };
            let s = ChannelEntry::Sample(ChannelSample {
                direction, seq, tick_mono_ns: a, publish_ns: b, arrival_ns: a ^ b, due_ns: a / 2, release_ns: b / 2,
            });
            prop_assert_eq!(roundtrip(&s), s);
            let g = ChannelEntry::Gap { direction, seq, missing: a };
            prop_assert_eq!(roundtrip(&g), g);
        }
    }

    proptest! {
        /// A decoder never panics nor allocates beyond a frame, whatever the
        /// bytes: flipped bytes of a real log, or noise after a valid preamble.
        #[test]
        fn corrupt_logs_are_errors_not_panics(flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..16),
                                              noise in prop::collection::vec(any::<u8>(), 0..4096)) {
            let mut log = Vec::new();
            write_preamble(&mut log).unwrap();
            encode_frame(&header(), &mut log).unwrap();
            for k in 0..20u64 {
                let t = SideTick::new(&crate::tick::TickRecord {
                    k, t_s: k as f64, q: [0.1, 0.2].into(), qd: [0.0; 2].into(), qdd: [0.0; 2].into(),
                    tau: [1.0, 2.0].into(), e: [0.0; 2].into(), ed: [0.0; 2].into(), s: [0.0; 2].into(),
                    w_hat: 0.0, theta: nalgebra::SMatrix::repeat(0.0), mode: crate::safety::Mode::Tracking,
                    events: crate::safety::Events::default(), f_ext: [0.0; 2].into(), remote_age_ms: 0.0, held: false,
                    plant_behind_ticks: 0,
                }, None, 0, 0, 0);
                encode_frame(&SideEntry::Tick(t), &mut log).unwrap();
            }
            let mut flipped = log.clone();
            for (at, b) in &flips {
                let i = 12 + at % (flipped.len() - 12);
                flipped[i] ^= b | 1;
            }
            let mut noisy = log[..12].to_vec();
            noisy.extend_from_slice(&noise);
            for bytes in [flipped, noisy] {
                let mut r = FrameReader::new(bytes.as_slice()).unwrap();
                let _ = r.header();
                for _ in 0..64 {
                    match r.next_entry::<SideEntry>() {
                        Ok(Some(_)) => {}
                        Ok(None) | Err(_) => break,
                    }
                }
            }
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
