//! What crosses between the hosts, and the Zenoh keys it crosses on.
//!
//! The sample streams carry [`DataMessage`]s in a fixed little-endian layout
//! (docs/WIRE.md's `WireSample` fields in their order, after a tag byte):
//! encoding and decoding use a stack buffer, never the heap. The end of a
//! stream travels on the stream's own key, after its last sample, so that the
//! other host learns of the end only once it has every sample. Start-up and
//! the end of the run use small JSON documents ([`Hello`], [`Start`],
//! [`FileList`]).

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::vocab::Direction;
use teleop_runtime::wire::N;
use teleop_runtime::wire::WireSample;

/// Bytes of an encoded [`DataMessage::Sample`].
pub const SAMPLE_BYTES: usize = 1 + 5 * 8 + 2 * 4 + 4 * N * 8;

/// One message of a sample stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DataMessage {
    /// A side's sample, its times in the sender's clock.
    Sample(WireSample),
    /// The sender ended: `completed` (its DONE) or not (STOPPED); nothing follows.
    End {
        /// Ran to its end.
        completed: bool,
    },
}

const TAG_SAMPLE: u8 = 1;
const TAG_END: u8 = 2;

/// A message that is not one of ours.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "a sample stream message of {len} bytes with tag {tag}: allowed: tag 1 ({SAMPLE_BYTES} bytes) or 2 (2 bytes)"
)]
pub struct DecodeError {
    /// Its first byte.
    pub tag: u8,
    /// Its length.
    pub len: usize,
}

impl DataMessage {
    /// Encodes into `buf`; returns the bytes used.
    #[inline]
    pub fn encode(&self, buf: &mut [u8; SAMPLE_BYTES]) -> usize {
        match self {
            Self::End { completed } => {
                buf[0] = TAG_END;
                buf[1] = u8::from(*completed);
                2
            }
            Self::Sample(w) => {
                buf[0] = TAG_SAMPLE;
                let mut at = 1;
                let mut put = |bytes: &[u8]| {
                    buf[at..at + bytes.len()].copy_from_slice(bytes);
                    at += bytes.len();
                };
                for v in [w.seq, w.tick_mono_ns, w.publish_ns, w.release_ns, w.due_ns] {
                    put(&v.to_le_bytes());
                }
                put(&w.state.to_le_bytes());
                put(&w.flags.to_le_bytes());
                for a in [&w.q, &w.qd, &w.qdd, &w.tau] {
                    for x in a {
                        put(&x.to_le_bytes());
                    }
                }
                at
            }
        }
    }

    /// Decodes what [`DataMessage::encode`] wrote.
    #[inline]
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let err = || DecodeError { tag: bytes.first().copied().unwrap_or(0), len: bytes.len() };
        match bytes.first() {
            Some(&TAG_END) if bytes.len() == 2 => Ok(Self::End { completed: bytes[1] == 1 }),
            Some(&TAG_SAMPLE) if bytes.len() == SAMPLE_BYTES => {
                let mut at = 1;
                let mut take = |n: usize| {
                    let s = &bytes[at..at + n];
                    at += n;
                    s
                };
                let mut u64s = [0u64; 5];
                for v in &mut u64s {
                    *v = u64::from_le_bytes(take(8).try_into().map_err(|_| err())?);
                }
                let state = u32::from_le_bytes(take(4).try_into().map_err(|_| err())?);
                let flags = u32::from_le_bytes(take(4).try_into().map_err(|_| err())?);
                let mut arrays = [[0f64; N]; 4];
                for a in &mut arrays {
                    for x in a.iter_mut() {
                        *x = f64::from_le_bytes(take(8).try_into().map_err(|_| err())?);
                    }
                }
                let [seq, tick_mono_ns, publish_ns, release_ns, due_ns] = u64s;
                let [q, qd, qdd, tau] = arrays;
                Ok(Self::Sample(WireSample {
                    seq,
                    tick_mono_ns,
                    publish_ns,
                    release_ns,
                    due_ns,
                    state,
                    flags,
                    q,
                    qd,
                    qdd,
                    tau,
                }))
            }
            _ => Err(err()),
        }
    }
}

/// The Zenoh keys of one link (`teleop/<link>/…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The keys of link `link`.
    pub fn new(link: &str) -> Self {
        Self { prefix: format!("teleop/{link}") }
    }

    /// A sample stream: `teleop/<link>/data/<m2s|s2m>`.
    pub fn data(&self, d: Direction) -> String {
        format!("{}/data/{}", self.prefix, d.name())
    }

    /// The master host's clock (queryable): `teleop/<link>/clock`.
    pub fn clock(&self) -> String {
        format!("{}/clock", self.prefix)
    }

    /// The slave host's readiness (queryable): `teleop/<link>/ready`.
    pub fn ready(&self) -> String {
        format!("{}/ready", self.prefix)
    }

    /// The master host's epoch (queryable): `teleop/<link>/start`.
    pub fn start(&self) -> String {
        format!("{}/start", self.prefix)
    }

    /// A stop asked on one host: `teleop/<link>/stop/<role>`.
    pub fn stop(&self, from: Role) -> String {
        format!("{}/stop/{}", self.prefix, from.name())
    }

    /// The slave host's logs at the end (queryable): `teleop/<link>/files`.
    pub fn files(&self) -> String {
        format!("{}/files", self.prefix)
    }

    /// A host's bridge is up (a liveliness token): `teleop/<link>/alive/<role>`.
    pub fn alive(&self, role: Role) -> String {
        format!("{}/alive/{}", self.prefix, role.name())
    }
}

/// What each host tells the other at start-up: the run must be the same run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// docs/WIRE.md's layout version.
    pub wire_layout: u32,
    /// The scenario's name.
    pub scenario: String,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Ticks of the run.
    pub ticks: u64,
    /// The controllers, master's and slave's.
    pub controllers: [String; 2],
    /// This host's run id (each host's launcher makes its own): the other
    /// host records it as its `peer_run_id`, so that the two hosts' files of
    /// one run are told from another run's.
    #[serde(default)]
    pub run_id: String,
}

impl Hello {
    /// Why the other host's run cannot be joined with this one, or `None`.
    pub fn mismatch(&self, other: &Self) -> Option<String> {
        let mut diffs = Vec::new();
        if self.wire_layout != other.wire_layout {
            diffs.push(format!("wire layout {} here, {} there", self.wire_layout, other.wire_layout));
        }
        if self.rate_hz != other.rate_hz {
            diffs.push(format!("rate_hz {} here, {} there", self.rate_hz, other.rate_hz));
        }
        if self.ticks != other.ticks {
            diffs.push(format!("{} ticks here, {} there (duration_s)", self.ticks, other.ticks));
        }
        if self.controllers != other.controllers {
            diffs.push(format!("controllers {:?} here, {:?} there", self.controllers, other.controllers));
        }
        (!diffs.is_empty()).then(|| diffs.join("; "))
    }
}

/// The slave host's answer to `ready`: its run, and the clock offset it found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ready {
    /// Its run.
    pub hello: Hello,
    /// The clocks' offset.
    pub clock: crate::clock::ClockOffset,
}

/// The master host's answer to `start`: tick 0 in the master host's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Start {
    /// Tick 0 (ns, the master host's CLOCK_MONOTONIC).
    pub epoch_ns: u64,
}

/// The slave host's answer to `files`: the logs it has for the master host.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileList {
    /// File names in the slave host's run directory, with their sizes (bytes).
    pub files: Vec<(String, u64)>,
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn the_end_and_garbage() {
        let mut buf = [0u8; SAMPLE_BYTES];
        for completed in [true, false] {
            let n = DataMessage::End { completed }.encode(&mut buf);
            assert_eq!(DataMessage::decode(&buf[..n]), Ok(DataMessage::End { completed }));
        }
        let e = DataMessage::decode(&[7, 1, 2]).unwrap_err();
        assert_eq!(e, DecodeError { tag: 7, len: 3 });
        assert!(e.to_string().contains("tag 7"), "{e}");
        assert!(DataMessage::decode(&buf[..SAMPLE_BYTES - 1]).is_err());
        assert!(DataMessage::decode(&[]).is_err());
    }

    #[test]
    fn docs_wire_md_states_the_encoding() {
        let doc = include_str!("../../docs/WIRE.md");
        assert!(doc.contains(&format!("(tag 1, {SAMPLE_BYTES} bytes)")), "docs/WIRE.md: the sample's size");
        for key in ["data/m2s", "clock", "ready", "start", "stop/<role>", "files", "alive/<role>"] {
            assert!(doc.contains(&format!("`{key}")), "docs/WIRE.md: key {key}");
        }
    }

    #[test]
    fn the_keys() {
        let k = Keys::new("lab");
        assert_eq!(k.data(Direction::MasterToSlave), "teleop/lab/data/m2s");
        assert_eq!(k.stop(Role::Slave), "teleop/lab/stop/slave");
        assert_eq!(k.alive(Role::Master), "teleop/lab/alive/master");
    }

    #[test]
    fn a_different_run_is_named() {
        let a = Hello {
            wire_layout: 1,
            scenario: "paper".into(),
            rate_hz: 1000.0,
            ticks: 20_000,
            controllers: ["nftsm".into(), "nftsm".into()],
            run_id: "20261216T163512Z-3f9a1c2b".into(),
        };
        assert_eq!(a.mismatch(&a.clone()), None);
        // Each host has its own run id: not a mismatch.
        assert_eq!(a.mismatch(&Hello { run_id: "other".into(), ..a.clone() }), None);
        let b = Hello { rate_hz: 500.0, ticks: 10_000, ..a.clone() };
        let m = a.mismatch(&b).unwrap();
        assert!(m.contains("rate_hz 1000 here, 500 there") && m.contains("20000 ticks here"), "{m}");
    }

    proptest! {
        #[test]
        fn a_sample_decodes_as_encoded(
            u in proptest::array::uniform5(any::<u64>()),
            state in any::<u32>(), flags in any::<u32>(),
            x in proptest::array::uniform8(any::<f64>()),
        ) {
            let w = WireSample {
                seq: u[0], tick_mono_ns: u[1], publish_ns: u[2], release_ns: u[3], due_ns: u[4],
                state, flags,
                q: [x[0], x[1]], qd: [x[2], x[3]], qdd: [x[4], x[5]], tau: [x[6], x[7]],
            };
            let mut buf = [0u8; SAMPLE_BYTES];
            let n = DataMessage::Sample(w).encode(&mut buf);
            prop_assert_eq!(n, SAMPLE_BYTES);
            let DataMessage::Sample(back) = DataMessage::decode(&buf[..n]).unwrap() else { panic!("not a sample") };
            // Bit for bit (NaNs included).
            prop_assert_eq!(back.seq, w.seq);
            prop_assert_eq!((back.tick_mono_ns, back.publish_ns, back.release_ns, back.due_ns), (w.tick_mono_ns, w.publish_ns, w.release_ns, w.due_ns));
            prop_assert_eq!((back.state, back.flags), (w.state, w.flags));
            for (a, b) in [(back.q, w.q), (back.qd, w.qd), (back.qdd, w.qdd), (back.tau, w.tau)] {
                prop_assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            }
        }
    }
}
