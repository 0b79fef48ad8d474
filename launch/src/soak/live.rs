//! The soak's live figures: the three logs followed while they grow.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::Result;
use hdrhistogram::Histogram;
use teleop_common::control::Role;
use teleop_common::telemetry::{ChannelEntry, FrameReader, LogHeader, SideEntry};
use teleop_common::vocab::{Direction, PerDirection, PerRole};

/// Follows a log as it grows, handing each new complete entry on (the one
/// log decoder, [`FrameReader`], keeps a frame that is not complete yet for the
/// next call).
#[derive(Debug)]
struct Tail {
    path: PathBuf,
    reader: Option<FrameReader<BufReader<File>>>,
    header: Option<LogHeader>,
}

impl Tail {
    fn new(path: PathBuf) -> Self {
        Self { path, reader: None, header: None }
    }

    /// Opens the log and reads its header, once both are there; true then.
    fn open(&mut self) -> bool {
        if self.reader.is_none() {
            // Not there yet, or shorter than its preamble: try again next time.
            // Buffered: the decoder reads a frame's length and then its body,
            // two reads an entry; unbuffered that was two system calls an entry,
            // thousands a second, in bursts that held a loop off its CPU.
            self.reader = File::open(&self.path)
                .ok()
                .and_then(|f| FrameReader::new(BufReader::with_capacity(1 << 16, f)).ok());
        }
        let Some(r) = self.reader.as_mut() else { return false };
        if self.header.is_none()
            && let Ok(Some(h)) = r.header()
        {
            self.header = Some(h);
        }
        self.header.is_some()
    }

    /// Decodes what was appended since the last call.
    fn update<T: bincode::Decode<()>>(&mut self, mut on_entry: impl FnMut(T)) {
        if !self.open() {
            return;
        }
        let Some(r) = self.reader.as_mut() else { return };
        while let Ok(Some(e)) = r.next_entry::<T>() {
            on_entry(e);
        }
    }
}

/// The live figures of the progress line, from the three growing logs.
#[derive(Debug)]
pub(crate) struct Live {
    sides: PerRole<Tail>,
    channel: Tail,
    wake: PerRole<Histogram<u64>>,
    missed: PerRole<u64>,
    /// The last tick each side has logged.
    last_k: PerRole<u64>,
    /// Per direction: missing sequence numbers of gaps at ticks the sender has
    /// logged (so its held ticks are counted too), and gaps `(seq, missing)` the
    /// sender's log has not reached yet.
    gaps: PerDirection<u64>,
    pending: PerDirection<std::collections::VecDeque<(u64, u64)>>,
    delay_error: Histogram<u64>,
}

impl Live {
    pub(crate) fn new(out: &Path) -> Result<Self> {
        Ok(Self {
            sides: PerRole::from_fn(|r| Tail::new(out.join(format!("{}.tlog", r.name())))),
            channel: Tail::new(
                teleop_record::dir::RunDir::new(out).log(teleop_common::vocab::Process::Channel, 0),
            ),
            wake: PerRole { master: Histogram::new(3)?, slave: Histogram::new(3)? },
            missed: PerRole::default(),
            last_k: PerRole::default(),
            gaps: PerDirection::default(),
            pending: PerDirection::default(),
            delay_error: Histogram::new(3)?,
        })
    }

    pub(crate) fn update(&mut self) {
        for role in [Role::Master, Role::Slave] {
            let (wake, missed, last_k) =
                (&mut self.wake[role], &mut self.missed[role], &mut self.last_k[role]);
            self.sides[role].update(|e: SideEntry| {
                if let SideEntry::Timing(t) = e {
                    let _ = wake.record(t.wake_latency_ns.max(0) as u64);
                    *missed += t.missed_before;
                    *last_k = t.k;
                }
            });
        }
        let (pending, error) = (&mut self.pending, &mut self.delay_error);
        self.channel.open();
        let lead_ns = self.channel.header.as_ref().map_or(0, |h| h.release_lead_ns);
        self.channel.update(|e: ChannelEntry| match e {
            ChannelEntry::Sample(s) => {
                let _ = error.record(s.release_error_ns(lead_ns).max(0) as u64);
            }
            ChannelEntry::Gap { direction, seq, missing } => {
                pending[direction].push_back((seq, missing));
            }
            _ => {}
        });
        // The logs are flushed at different moments: a gap counts once its
        // sender's log has reached it, so that held ticks never show as lost.
        for d in Direction::ALL {
            while let Some(&(seq, missing)) = self.pending[d].front() {
                if seq > self.last_k[d.sender()] {
                    break;
                }
                self.gaps[d] += missing;
                self.pending[d].pop_front();
            }
        }
    }

    /// Lost so far: sequence gaps a sender's held ticks do not explain.
    fn lost(&self) -> u64 {
        Direction::ALL.into_iter().map(|d| self.gaps[d].saturating_sub(self.missed[d.sender()])).sum()
    }

    pub(crate) fn message(&self) -> String {
        let mut msg = String::new();
        for role in [Role::Master, Role::Slave] {
            msg.push_str(&format!(
                "{} p99 {:.0} max {:.0} µs missed {} | ",
                role.name(),
                self.wake[role].value_at_quantile(0.99) as f64 / 1e3,
                self.wake[role].max() as f64 / 1e3,
                self.missed[role]
            ));
        }
        msg.push_str(&format!(
            "channel error p99 {:.0} µs | lost {}",
            self.delay_error.value_at_quantile(0.99) as f64 / 1e3,
            self.lost()
        ));
        msg
    }
}
