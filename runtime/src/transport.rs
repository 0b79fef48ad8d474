//! The sample transport seam: how a side's samples leave it and the remote
//! side's samples reach it, and how the channel takes them in and lets them
//! out. iceoryx2 shared memory ([`ShmSideTransport`], [`ShmChannelTransport`])
//! is the transport of the processes; [`mem`] is an in-memory one (one
//! process, for tests and for loops driven without iceoryx2). One conformance
//! suite (`runtime/tests/transport_conformance.rs`) holds both to the same
//! contract. Across two hosts the bridge carries the same [`WireSample`]s on
//! the same iceoryx2 services, so the loops are unchanged there too.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use teleop_common::control::Role;
use teleop_common::vocab::{Direction, PerDirection};

use crate::RuntimeError;
use crate::ipc::Ipc;
use crate::wire::{ProfileState, WireSample, services};

/// A side's end of the transport.
pub trait SideTransport {
    /// Publishes the local sample and wakes its reader (the channel; across
    /// two hosts, the bridge); false if the transport refused it (counted by
    /// the loop).
    fn publish(&mut self, sample: &WireSample) -> bool;
    /// Hands every remote sample delivered since the last call to `each`, in
    /// the order they arrived.
    fn receive_all(&mut self, each: impl FnMut(WireSample));
    /// Wakes the channel (and across two hosts the bridge) once more, after
    /// the side's DONE.
    fn wake_channel(&mut self);
}

/// The channel's end of the transport.
pub trait ChannelTransport {
    /// The next sample that arrived in `direction`, if any.
    fn receive(&mut self, direction: Direction) -> Option<WireSample>;
    /// Delivers a released sample to `direction`'s receiver; false if refused.
    fn deliver(&mut self, direction: Direction, sample: &WireSample) -> bool;
    /// Tells taps which profile is in force in each direction (at the start
    /// and after every switch); false if refused. A transport without taps
    /// ignores it.
    fn announce_profiles(&mut self, _state: &ProfileState) -> bool {
        true
    }
}

/// The leaf a side publishes to and the leaf it receives from.
fn side_leaves(role: Role) -> (&'static str, &'static str) {
    match role {
        Role::Master => (services::MASTER_TO_CHANNEL, services::CHANNEL_TO_MASTER),
        Role::Slave => (services::SLAVE_TO_CHANNEL, services::CHANNEL_TO_SLAVE),
    }
}

/// A side over iceoryx2: publisher into the channel, subscriber out of it,
/// notifier on `channel_wake`; across two hosts, a publish notifies
/// `bridge_wake` instead (the bridge carries the sample away; this host's
/// channel, which holds only the incoming direction, is not woken for it).
#[derive(Debug)]
pub struct ShmSideTransport {
    publisher: Publisher<ipc::Service, WireSample, ()>,
    inbox: Subscriber<ipc::Service, WireSample, ()>,
    channel_wake: Notifier<ipc::Service>,
    bridge_wake: Option<Notifier<ipc::Service>>,
}

impl ShmSideTransport {
    /// Opens the ports of `role`; `across_hosts` for a side of a run across
    /// two hosts (its samples leave through the bridge).
    pub fn open(ipc: &Ipc, role: Role, across_hosts: bool) -> Result<Self, RuntimeError> {
        let (out_leaf, in_leaf) = side_leaves(role);
        Ok(Self {
            publisher: ipc.publisher::<WireSample>(out_leaf)?,
            inbox: ipc.subscriber::<WireSample>(in_leaf)?,
            channel_wake: ipc.notifier(services::CHANNEL_WAKE)?,
            bridge_wake: across_hosts.then(|| ipc.notifier(services::BRIDGE_WAKE)).transpose()?,
        })
    }
}

impl SideTransport for ShmSideTransport {
    #[inline]
    fn publish(&mut self, sample: &WireSample) -> bool {
        let sent = self.publisher.send_copy(*sample).is_ok();
        let _ = self.bridge_wake.as_ref().unwrap_or(&self.channel_wake).notify();
        sent
    }

    #[inline]
    fn receive_all(&mut self, mut each: impl FnMut(WireSample)) {
        while let Ok(Some(s)) = self.inbox.receive() {
            each(*s.payload());
        }
    }

    fn wake_channel(&mut self) {
        let _ = self.channel_wake.notify();
        if let Some(bridge) = &self.bridge_wake {
            let _ = bridge.notify();
        }
    }
}

/// One direction's ports at the channel.
#[derive(Debug)]
struct DirectionPorts {
    from: Subscriber<ipc::Service, WireSample, ()>,
    to: Publisher<ipc::Service, WireSample, ()>,
}

/// The channel over iceoryx2: a subscriber and a publisher per direction
/// (on one host of a run across two hosts: for the direction it receives only;
/// the bridge carries the other away).
#[derive(Debug)]
pub struct ShmChannelTransport {
    ports: PerDirection<Option<DirectionPorts>>,
    profiles: Publisher<ipc::Service, ProfileState, ()>,
}

impl ShmChannelTransport {
    /// Opens both directions' ports.
    pub fn open(ipc: &Ipc) -> Result<Self, RuntimeError> {
        Self::open_directions(ipc, &Direction::ALL)
    }

    /// Opens the ports of `directions` only.
    pub fn open_directions(ipc: &Ipc, directions: &[Direction]) -> Result<Self, RuntimeError> {
        let open = |d: Direction| -> Result<Option<DirectionPorts>, RuntimeError> {
            if !directions.contains(&d) {
                return Ok(None);
            }
            let (from, _) = side_leaves(d.sender());
            let (_, to) = side_leaves(d.receiver());
            Ok(Some(DirectionPorts {
                from: ipc.subscriber::<WireSample>(from)?,
                to: ipc.publisher::<WireSample>(to)?,
            }))
        };
        Ok(Self {
            ports: PerDirection {
                m2s: open(Direction::MasterToSlave)?,
                s2m: open(Direction::SlaveToMaster)?,
            },
            profiles: ipc.publisher::<ProfileState>(services::PROFILES)?,
        })
    }
}

impl ChannelTransport for ShmChannelTransport {
    #[inline]
    fn receive(&mut self, direction: Direction) -> Option<WireSample> {
        self.ports[direction].as_ref()?.from.receive().ok().flatten().map(|s| *s.payload())
    }

    #[inline]
    fn deliver(&mut self, direction: Direction, sample: &WireSample) -> bool {
        self.ports[direction].as_ref().is_some_and(|p| p.to.send_copy(*sample).is_ok())
    }

    #[inline]
    fn announce_profiles(&mut self, state: &ProfileState) -> bool {
        self.profiles.send_copy(*state).is_ok()
    }
}

/// An in-memory transport: a run's two side ends and the channel's end in one
/// process, joined by bounded queues (for tests and for driving the loops
/// without iceoryx2). It takes a lock per call: not for a real-time tick.
pub mod mem {
    use std::collections::VecDeque;
    use std::sync::{Arc, Mutex};

    use teleop_common::control::Role;
    use teleop_common::vocab::{Direction, PerDirection};

    use super::{ChannelTransport, SideTransport};
    use crate::wire::{ProfileState, WireSample};

    #[derive(Debug, Default)]
    struct Queues {
        /// Each direction's samples on their way into the channel.
        into_channel: PerDirection<VecDeque<WireSample>>,
        /// Each direction's released samples on their way to the receiver.
        out_of_channel: PerDirection<VecDeque<WireSample>>,
        /// Wake-ups of the channel (publishes and `wake_channel`).
        wakes: u64,
        /// The profiles announced, last first.
        profiles: Option<ProfileState>,
    }

    /// One side's end.
    #[derive(Debug, Clone)]
    pub struct MemSide {
        role: Role,
        capacity: usize,
        queues: Arc<Mutex<Queues>>,
    }

    /// The channel's end.
    #[derive(Debug, Clone)]
    pub struct MemChannel {
        capacity: usize,
        queues: Arc<Mutex<Queues>>,
    }

    /// The three ends of one run; each queue holds `capacity` samples, and a
    /// publish or a delivery beyond it is refused (false).
    pub fn link(capacity: usize) -> (MemSide, MemSide, MemChannel) {
        let queues = Arc::new(Mutex::new(Queues::default()));
        let side = |role| MemSide { role, capacity, queues: Arc::clone(&queues) };
        (side(Role::Master), side(Role::Slave), MemChannel { capacity, queues: Arc::clone(&queues) })
    }

    fn push(q: &mut VecDeque<WireSample>, capacity: usize, s: &WireSample) -> bool {
        if q.len() >= capacity {
            return false;
        }
        q.push_back(*s);
        true
    }

    impl MemChannel {
        /// How often the channel was woken so far.
        pub fn wakes(&self) -> u64 {
            self.queues.lock().map_or(0, |q| q.wakes)
        }

        /// The profiles last announced.
        pub fn announced(&self) -> Option<ProfileState> {
            self.queues.lock().ok().and_then(|q| q.profiles)
        }
    }

    impl SideTransport for MemSide {
        fn publish(&mut self, sample: &WireSample) -> bool {
            let Ok(mut q) = self.queues.lock() else { return false };
            q.wakes += 1;
            let d = Direction::from_sender(self.role);
            push(&mut q.into_channel[d], self.capacity, sample)
        }

        fn receive_all(&mut self, mut each: impl FnMut(WireSample)) {
            let d = Direction::to_receiver(self.role);
            // Taken out first, so that `each` may publish.
            let taken: Vec<WireSample> =
                self.queues.lock().map(|mut q| q.out_of_channel[d].drain(..).collect()).unwrap_or_default();
            taken.into_iter().for_each(&mut each);
        }

        fn wake_channel(&mut self) {
            if let Ok(mut q) = self.queues.lock() {
                q.wakes += 1;
            }
        }
    }

    impl ChannelTransport for MemChannel {
        fn receive(&mut self, direction: Direction) -> Option<WireSample> {
            self.queues.lock().ok()?.into_channel[direction].pop_front()
        }

        fn deliver(&mut self, direction: Direction, sample: &WireSample) -> bool {
            let Ok(mut q) = self.queues.lock() else { return false };
            push(&mut q.out_of_channel[direction], self.capacity, sample)
        }

        fn announce_profiles(&mut self, state: &ProfileState) -> bool {
            let Ok(mut q) = self.queues.lock() else { return false };
            q.profiles = Some(*state);
            true
        }
    }
}
