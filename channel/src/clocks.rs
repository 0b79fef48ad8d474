//! The channel's two clocks, the implementations of [`ChannelClock`]: real time
//! ([`RealtimeRelease`]) and the virtual clock ([`VirtualRelease`]); the crate's
//! documentation says how each releases and waits.

use teleop_common::control::Role;
use teleop_common::scenario::FaultPlan;
use teleop_common::vocab::{Direction, PerDirection, PerRole, Process};
use teleop_runtime::RuntimeError;
use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::transport::ChannelTransport;
use teleop_runtime::wake::EventWaiter;

use crate::{ChannelClock, FROZEN_WAIT, GrantPorts, IDLE_WAIT, Link, Outlet, ShmGrants};

/// Real time: release at the due time, sleep until the next one or an arrival.
#[derive(Debug, Clone)]
pub struct RealtimeRelease {
    /// Spin this long before a due release instead of sleeping through it (ns).
    pub spin_ns: u64,
    /// Tick 0 (ns, CLOCK_MONOTONIC).
    pub epoch_ns: u64,
    /// Hand each sample over this long before its due time (ns, MODEL §7 "Real
    /// time"); the receiver holds it until its due tick.
    pub lead_ns: u64,
    /// The tick period (ns).
    pub period_ns: u64,
    /// `[safety] link_timeout_ms` (ns): a sender silent this long is reported.
    pub link_timeout_ns: u64,
    /// The drills (a `freeze` of the channel releases nothing for a while).
    pub faults: FaultPlan,
}

impl RealtimeRelease {
    #[inline]
    fn frozen(&self, now_ns: u64) -> bool {
        self.faults.frozen(Process::Channel, now_ns.saturating_sub(self.epoch_ns) as f64 * 1e-9)
    }

    /// Releases every sample due by now (less the lead), unless a drill froze
    /// the channel.
    #[inline]
    fn release_due<T: ChannelTransport>(&self, links: &mut PerDirection<Link>, out: &mut Outlet<'_, T>) {
        if !self.frozen(monotonic_ns()) {
            for (_, link) in links.iter_mut() {
                out.drain(link, |l, send| l.release_due(monotonic_ns(), self.lead_ns, send));
            }
        }
    }
}

impl ChannelClock for RealtimeRelease {
    #[inline]
    fn release_first<T: ChannelTransport>(
        &mut self,
        links: &mut PerDirection<Link>,
        out: &mut Outlet<'_, T>,
    ) {
        self.release_due(links, out);
    }

    #[inline]
    fn release<T: ChannelTransport>(
        &mut self,
        links: &mut PerDirection<Link>,
        out: &mut Outlet<'_, T>,
    ) -> Result<bool, RuntimeError> {
        let now = monotonic_ns();
        for (_, link) in links.iter_mut() {
            if let Some(e) = link.watch(now, self.epoch_ns, self.link_timeout_ns) {
                out.sink.push(e);
            }
        }
        self.release_due(links, out);
        // Both senders are done, and each is the other's receiver: nothing
        // still held can reach a tick. It stays in the queue and is counted
        // `undelivered` (released after the end, as in virtual time and the
        // simulator), and a freeze longer than the run ends with the run.
        Ok(links.iter().all(|(_, l)| l.closed()))
    }

    #[inline]
    fn wait(&mut self, links: &PerDirection<Link>, wake: &EventWaiter) {
        if self.frozen(monotonic_ns()) {
            wake.wait_for(FROZEN_WAIT);
            return;
        }
        match links.iter().filter_map(|(_, l)| l.next_due_ns()).min().map(|d| d.saturating_sub(self.lead_ns))
        {
            None => {
                wake.wait_for(IDLE_WAIT);
            }
            Some(due) if due > monotonic_ns() + self.spin_ns => {
                // No sample still to arrive can be due for release before `due`
                // when the shortest delay less the lead (less a period for one
                // published a moment ago and still on its way) ends after it:
                // then the channel sleeps through the sides' notifications (an
                // absolute sleep) to its release or the next instant halfway
                // between two ticks, whichever is first, instead of waking at
                // every tick beside both sides; it takes their samples in then
                // (so a sample's logged arrival is up to a period late).
                let now = monotonic_ns();
                let arrivals_wait = links
                    .iter()
                    .filter(|(_, l)| !l.closed())
                    .map(|(_, l)| l.min_tick_to_release_ns(self.lead_ns))
                    .min()
                    .is_none_or(|m| now + m.saturating_sub(self.period_ns) >= due);
                if arrivals_wait {
                    let p = self.period_ns.max(1);
                    let between = self.epoch_ns + now.saturating_sub(self.epoch_ns) / p * p + p / 2;
                    let between = if between <= now { between + p } else { between };
                    teleop_runtime::clock::sleep_until_ns((due - self.spin_ns).min(between));
                } else {
                    wake.wait_until(due - self.spin_ns);
                }
            }
            Some(due) => {
                // Inside the spin window: spin to the release (arrivals are
                // drained right after it).
                while monotonic_ns() < due {
                    std::hint::spin_loop();
                }
            }
        }
    }
}

/// The virtual clock: grants each side tick `k` once everything it will see
/// at `k` is in and released to it.
#[derive(Debug)]
pub struct VirtualRelease<G = ShmGrants> {
    ticks: u64,
    rate_hz: f64,
    /// Where the grants go.
    pub ports: G,
    /// The last tick granted to each side.
    granted: PerRole<Option<u64>>,
    faults: FaultPlan,
}

impl VirtualRelease<ShmGrants> {
    /// Opens both sides' grant ports for a run of `ticks` at `rate_hz` with the
    /// drills of `faults` (a frozen channel grants ticks but releases nothing).
    pub fn open(ipc: &Ipc, ticks: u64, rate_hz: f64, faults: FaultPlan) -> Result<Self, RuntimeError> {
        Ok(Self::with_ports(ShmGrants::open(ipc)?, ticks, rate_hz, faults))
    }
}

impl<G: GrantPorts> VirtualRelease<G> {
    /// The virtual clock of a run of `ticks` at `rate_hz`, granting through `ports`.
    pub fn with_ports(ports: G, ticks: u64, rate_hz: f64, faults: FaultPlan) -> Self {
        Self { ticks, rate_hz, ports, granted: PerRole::default(), faults }
    }
}

impl<G: GrantPorts> ChannelClock for VirtualRelease<G> {
    fn release<T: ChannelTransport>(
        &mut self,
        links: &mut PerDirection<Link>,
        out: &mut Outlet<'_, T>,
    ) -> Result<bool, RuntimeError> {
        for receiver in [Role::Slave, Role::Master] {
            let incoming = Direction::to_receiver(receiver);
            let own = Direction::from_sender(receiver);
            loop {
                let next = self.granted[receiver].map_or(0, |g| g + 1);
                if next >= self.ticks {
                    break;
                }
                // The receiver must have finished tick next - 1 ...
                let own_done = next == 0 || links[own].last_seq().is_some_and(|s| s + 1 >= next);
                // ... and every sample due at `next` must be in.
                if !own_done || !links[incoming].complete_through_tick(next, self.ticks) {
                    break;
                }
                if !self.faults.frozen(Process::Channel, next as f64 / self.rate_hz) {
                    out.drain(&mut links[incoming], |l, send| {
                        l.release_through_tick(next, monotonic_ns(), send)
                    });
                }
                self.granted[receiver] = Some(next);
                let ports = &mut self.ports;
                out.counters.transport(|| ports.grant(receiver, next))?;
            }
        }
        let all_granted = self.granted.iter().all(|(_, g)| g.is_some_and(|g| g + 1 >= self.ticks));
        Ok(all_granted && links.iter().all(|(_, l)| l.closed()))
    }

    fn wait(&mut self, _links: &PerDirection<Link>, wake: &EventWaiter) {
        wake.wait_for(IDLE_WAIT);
    }
}
