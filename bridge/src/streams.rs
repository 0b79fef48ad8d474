//! The sample streams: this host's side's samples put on Zenoh as they are
//! published (`send_local`, its own thread), and the other host's received
//! on Zenoh's thread (`Inbound`), moved into this host's clock and published
//! into this host's channel as if the remote side were here.

use super::*;

/// What the sending thread counted.
#[derive(Debug, Default)]
pub(crate) struct Sent {
    pub(crate) sent: u64,
    pub(crate) failures: u64,
}

/// This host's side's samples onto Zenoh, as they are published (woken by
/// `bridge_wake`, which the side notifies across hosts instead of
/// `channel_wake`), then the stream's end.
pub(crate) fn send_local(
    instance: &str,
    role: Role,
    session: &zenoh::Session,
    key: &str,
    stop: &StopFlag,
    shared: &Shared,
) -> Sent {
    let run = || -> Result<Sent, BridgeError> {
        let ipc = Ipc::new(instance, "bridge")?;
        let samples = ipc.subscriber::<WireSample>(to_channel(role))?;
        let wake = EventWaiter::new(ipc.listener(services::BRIDGE_WAKE)?);
        let publisher = session
            .declare_publisher(key.to_string())
            // Block, not drop: no sample is lost while the link is up (this
            // thread waits instead; the side's loop never does, and what it
            // publishes meanwhile waits in the iceoryx2 queue, whose overflow
            // is safe: the oldest goes first).
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(z("declaring the sample publisher"))?;
        let mut counts = Sent::default();
        let mut buf = [0u8; SAMPLE_BYTES];
        loop {
            // The end first: what was published before it is drained below.
            let end = shared.local_side.load();
            while let Ok(Some(s)) = samples.receive() {
                let n = DataMessage::Sample(*s.payload()).encode(&mut buf);
                match publisher.put(buf[..n].to_vec()).wait() {
                    Ok(()) => counts.sent += 1,
                    Err(_) => counts.failures += 1,
                }
            }
            if end != SideEnd::Running {
                let n = DataMessage::End { completed: end == SideEnd::Done }.encode(&mut buf);
                let _ = publisher.put(buf[..n].to_vec()).wait();
                return Ok(counts);
            }
            if stop.is_set() {
                return Ok(counts);
            }
            wake.wait_for(Duration::from_millis(10));
        }
    };
    run().unwrap_or_else(|e| {
        tracing::error!("sending this host's samples: {e}");
        Sent::default()
    })
}

/// What the receiving callback counted.
#[derive(Debug)]
pub(crate) struct Received {
    pub(crate) received: u64,
    pub(crate) missing: u64,
    pub(crate) failures: u64,
    pub(crate) one_way_ns: Histogram<u64>,
}

impl Default for Received {
    fn default() -> Self {
        Self {
            received: 0,
            missing: 0,
            failures: 0,
            one_way_ns: Histogram::new(3)
                .unwrap_or_else(|_| unreachable!("3 significant digits are allowed")),
        }
    }
}

/// The other host's samples into this host's shared memory, their times in
/// this host's clock, as if the other side published them here: a Zenoh
/// callback, on Zenoh's own thread as each sample arrives (no hop to a
/// thread of the bridge's: 15-20 µs one way and about 1 % of a core less per
/// bridge on the test machine, BENCHMARKS.md), through ports of a thread-safe
/// iceoryx2 node.
pub(crate) struct Inbound {
    remote_minus_local_ns: i64,
    shared: Arc<Shared>,
    state: std::sync::Mutex<InboundState>,
}

/// What [`Inbound`] publishes with and counts.
pub(crate) struct InboundState {
    publisher: Publisher<ipc_threadsafe::Service, WireSample, ()>,
    wake: iceoryx2::port::notifier::Notifier<ipc_threadsafe::Service>,
    counts: Received,
    last_seq: Option<u64>,
    /// The other side's stream has ended: later samples are not its.
    ended: bool,
    /// Kept alive with its ports.
    _node: ThreadSafeIpc,
}

impl Inbound {
    /// Opens the ports into this host's `*_to_channel` of `remote` (its
    /// channel's input, as if the remote side were here) and `channel_wake`.
    pub(crate) fn open(
        instance: &str,
        remote: Role,
        remote_minus_local_ns: i64,
        shared: Arc<Shared>,
    ) -> Result<Self, BridgeError> {
        let node = ThreadSafeIpc::new(instance, "bridge-in")?;
        let publisher = node.publisher::<WireSample>(to_channel(remote))?;
        let wake = node.notifier(services::CHANNEL_WAKE)?;
        Ok(Self {
            remote_minus_local_ns,
            shared,
            state: std::sync::Mutex::new(InboundState {
                publisher,
                wake,
                counts: Received::default(),
                last_seq: None,
                ended: false,
                _node: node,
            }),
        })
    }

    /// One message from the other host: a sample (published here, the
    /// channel woken) or the stream's end (told to the channel by
    /// [`follow_run`]).
    pub(crate) fn on_sample(&self, sample: &zenoh::sample::Sample) {
        let arrival = monotonic_ns();
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if st.ended {
            return;
        }
        match DataMessage::decode(&sample.payload().to_bytes()) {
            Ok(DataMessage::Sample(mut w)) => {
                w.tick_mono_ns = to_local_ns(w.tick_mono_ns, self.remote_minus_local_ns);
                w.publish_ns = to_local_ns(w.publish_ns, self.remote_minus_local_ns);
                let _ = st.counts.one_way_ns.record(arrival.saturating_sub(w.publish_ns));
                if let Some(l) = st.last_seq
                    && w.seq > l + 1
                {
                    st.counts.missing += w.seq - l - 1;
                }
                st.last_seq = Some(st.last_seq.map_or(w.seq, |l| l.max(w.seq)));
                st.counts.received += 1;
                if st.publisher.send_copy(w).is_err() {
                    st.counts.failures += 1;
                }
                let _ = st.wake.notify();
            }
            Ok(DataMessage::End { completed }) => {
                self.shared.remote_side.store(if completed { SideEnd::Done } else { SideEnd::Stopped });
                st.ended = true;
            }
            Err(e) => tracing::warn!("from the other host: {e}"),
        }
    }

    /// What arrived so far.
    pub(crate) fn counts(&self) -> Received {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        std::mem::take(&mut st.counts)
    }
}
