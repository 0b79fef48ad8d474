//! Telemetry out of the real-time loop: a bounded lock-free SPSC queue (rtrb) to
//! a writer thread that encodes each entry with `teleop_common::telemetry`.
//!
//! The loop's [`TelemetrySink::push`] never blocks and never allocates: when the
//! queue is full the entry is dropped and counted. The writer flushes every 10 ms,
//! so a killed process loses at most about the last 10 ms (and a restarted side
//! rejoins from a sample at most that old), and a stopped one nothing.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bincode::Encode;
use teleop_common::telemetry::{LogHeader, encode_frame, write_preamble};

use crate::RuntimeError;

/// How long the writer sleeps when the queue is empty: long enough to stay out
/// of the loops' way (each wake is a context switch on a 2-core machine), short
/// enough that 65 536 entries never fill (65 ms at 1 MHz of entries).
pub const WRITER_IDLE: Duration = Duration::from_millis(10);
/// How often the writer flushes to the file.
pub const FLUSH_EVERY: Duration = Duration::from_millis(10);

/// The loop's end of the telemetry queue.
#[derive(Debug)]
pub struct TelemetrySink<T> {
    producer: rtrb::Producer<T>,
    dropped: u64,
    done: Arc<AtomicBool>,
    writer: Option<JoinHandle<std::io::Result<u64>>>,
}

impl<T: Encode + Send + 'static> TelemetrySink<T> {
    /// Creates the log at `path` (preamble and header written by the writer
    /// thread) and a queue of `capacity` entries, pre-faulted with copies of
    /// `probe` when given.
    pub fn spawn(
        path: &Path,
        header: LogHeader,
        capacity: usize,
        probe: Option<T>,
    ) -> Result<Self, RuntimeError>
    where
        T: Copy,
    {
        let file = File::create(path)
            .map_err(|source| RuntimeError::Io { what: format!("creating {}", path.display()), source })?;
        let (mut producer, mut consumer) = rtrb::RingBuffer::<T>::new(capacity);
        // Touch every slot once now, so the ring's pages are resident before the
        // loop starts (otherwise RSS creeps up for the first lap of the ring and a
        // first-touch page fault lands inside a tick).
        if let Some(probe) = probe {
            while producer.push(probe).is_ok() {}
            while consumer.pop().is_ok() {}
        }
        let done = Arc::new(AtomicBool::new(false));
        let done_w = Arc::clone(&done);
        let writer = std::thread::Builder::new()
            .name("telemetry".into())
            .spawn(move || -> std::io::Result<u64> {
                crate::rt::demote_helper_thread();
                let mut w = BufWriter::with_capacity(1 << 16, file);
                write_preamble(&mut w)?;
                encode_frame(&header, &mut w)?;
                w.flush()?;
                let mut written = 0u64;
                let mut last_flush = Instant::now();
                loop {
                    let finishing = done_w.load(Ordering::Acquire);
                    let mut n = 0;
                    while let Ok(entry) = consumer.pop() {
                        encode_frame(&entry, &mut w)?;
                        n += 1;
                    }
                    written += n;
                    if finishing {
                        w.flush()?;
                        return Ok(written);
                    }
                    if last_flush.elapsed() >= FLUSH_EVERY {
                        w.flush()?;
                        last_flush = Instant::now();
                    }
                    if n == 0 {
                        std::thread::sleep(WRITER_IDLE);
                    }
                }
            })
            .map_err(|source| RuntimeError::Io { what: "starting the telemetry thread".into(), source })?;
        Ok(Self { producer, dropped: 0, done, writer: Some(writer) })
    }

    /// Queues one entry; drops and counts it if the queue is full. Lock-free,
    /// allocation-free.
    #[inline]
    pub fn push(&mut self, entry: T) {
        if self.producer.push(entry).is_err() {
            self.dropped += 1;
        }
    }

    /// Entries dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Queues `last` (waiting for room if needed), lets the writer drain, and
    /// returns the number of entries written.
    pub fn finish(mut self, last: T) -> Result<u64, RuntimeError> {
        let mut entry = last;
        loop {
            match self.producer.push(entry) {
                Ok(()) => break,
                Err(rtrb::PushError::Full(e)) => {
                    entry = e;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
        self.done.store(true, Ordering::Release);
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(Ok(n))) => Ok(n),
            Some(Ok(Err(source))) => Err(RuntimeError::Io { what: "writing telemetry".into(), source }),
            _ => Err(RuntimeError::ThreadDied("telemetry writer")),
        }
    }
}

impl<T> Drop for TelemetrySink<T> {
    /// A sink dropped without `finish` (an error path) still drains what it has.
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}
