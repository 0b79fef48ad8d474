//! The channel process: subscribes to both directions, holds each sample until
//! its release time (its send stamp plus the delay of its direction, MODEL §2),
//! then publishes it to the other side. Every sample is released exactly once and
//! in order.
//!
//! Realtime: the loop sleeps until the next due release or the next arrival,
//! whichever is first: it waits on the `channel_wake` event (the sides notify it
//! after every publish) with `ppoll` and a deadline at the next release (see
//! `teleop_runtime::wake`: iceoryx2's own timed wait rounds to milliseconds).
//! There is no polling.
//!
//! Virtual: the channel is the clock. It grants a side tick `k` once that side has
//! finished tick `k - 1` and every sample due at `k` (published at
//! `k - round(T/dt)`, MODEL §7) is in and released to it. The run is then lockstep
//! and bit-identical to `teleop sim`.
//!
//! The queues are allocated at start-up for the longest delay at the scenario's
//! rate, so the loop never allocates.

mod link;
mod swap_server;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use teleop_common::alloc_count::thread_allocations;
use teleop_common::network::Profile;
use teleop_common::scenario::Network;
use teleop_common::telemetry::{ChannelEntry, Direction, LogHeader, RunEnd};
use teleop_common::wire::{Control, Grant, Process, ProfileRequest, Status, WireSample, services};
use teleop_runtime::RuntimeError;
use teleop_runtime::args::{ClockMode, ProcessArgs};
use teleop_runtime::clock::{monotonic_ns, process_cpu_ns};
use teleop_runtime::ipc::Ipc;
use teleop_runtime::side::{TELEMETRY_QUEUE, stop_requested, wait_for_start};
use teleop_runtime::signals::StopFlag;
use teleop_runtime::telemetry::TelemetrySink;
use teleop_runtime::wake::EventWaiter;

pub use link::Link;

/// Longest wait on the event with nothing queued.
const IDLE_WAIT: Duration = Duration::from_millis(20);

struct Ports {
    from: Subscriber<ipc::Service, WireSample, ()>,
    to: Publisher<ipc::Service, WireSample, ()>,
}

/// Runs the channel to the end of the run (or a stop).
pub fn run(args: &ProcessArgs, stop: &StopFlag) -> Result<(), RuntimeError> {
    let sc = args.scenario()?;
    let ipc = Ipc::new(&args.instance, "channel")?;
    let m2s = Ports {
        from: ipc.subscriber::<WireSample>(services::MASTER_TO_CHANNEL)?,
        to: ipc.publisher::<WireSample>(services::CHANNEL_TO_SLAVE)?,
    };
    let s2m = Ports {
        from: ipc.subscriber::<WireSample>(services::SLAVE_TO_CHANNEL)?,
        to: ipc.publisher::<WireSample>(services::CHANNEL_TO_MASTER)?,
    };
    let wake = EventWaiter::new(ipc.listener(services::CHANNEL_WAKE)?);
    let control = ipc.subscriber::<Control>(services::CONTROL)?;
    let status = ipc.publisher::<Status>(services::STATUS)?;
    let statuses = ipc.subscriber::<Status>(services::STATUS)?;
    let grants = match args.clock {
        ClockMode::Virtual => Some((
            ipc.publisher::<Grant>(services::GRANT_TO_MASTER)?,
            ipc.notifier(services::MASTER_WAKE)?,
            ipc.publisher::<Grant>(services::GRANT_TO_SLAVE)?,
            ipc.notifier(services::SLAVE_WAKE)?,
        )),
        ClockMode::Realtime => None,
    };

    let rate = sc.timing.rate_hz;
    let ticks = sc.ticks();
    let mut links = [
        Link::new(Direction::MasterToSlave, sc.network.m2s_profile(), rate),
        Link::new(Direction::SlaveToMaster, sc.network.s2m_profile(), rate),
    ];
    links[0].schedule(Network::direction_schedule(&sc.schedule, true));
    links[1].schedule(Network::direction_schedule(&sc.schedule, false));
    // Live swaps: a control thread serves `teleop profile set`, validates (file
    // I/O, parsing, allocation: never in this loop) and hands validated profiles
    // over through a bounded lock-free queue.
    let (swap_tx, mut swaps) = rtrb::RingBuffer::<(u32, Profile)>::new(16);
    let control_stop = Arc::new(AtomicBool::new(false));
    let control_thread = swap_server::spawn(&args.instance, swap_tx, Arc::clone(&control_stop))?;
    let rt = teleop_runtime::rt::apply(&args.rt_request(&sc, 2));
    let spin_ns = rt.spin_us * 1000;
    let header = LogHeader {
        realtime: rt.describe(),
        process: "channel".into(),
        instance: args.instance.clone(),
        rate_hz: rate,
        clock: args.clock.name().into(),
        controller: sc.master.controller.kind.name().into(),
        scenario: sc.name.clone(),
    };
    let mut sink = TelemetrySink::<ChannelEntry>::spawn(
        &args.out.join("channel.tlog"),
        header,
        TELEMETRY_QUEUE,
        Some(ChannelEntry::End(RunEnd::not_started(0))),
    )?;
    tracing::info!(
        m2s = sc.network.m2s_profile().name.as_str(),
        s2m = sc.network.s2m_profile().name.as_str(),
        queue_capacity = links[0].capacity(),
        realtime = rt.describe().as_str(),
        clock = args.clock.name(),
        "ready"
    );
    let Some(_epoch) = wait_for_start(&control, &status, Process::Channel, stop)? else {
        let end = RunEnd::not_started(process_cpu_ns());
        sink.finish(ChannelEntry::End(end))?;
        return Ok(());
    };

    // Virtual clock state: the last tick granted to each receiver (slave, master)
    // and the last tick each sender finished.
    let mut granted: [Option<u64>; 2] = [None, None];
    let mut stopped_early = false;
    let mut wakes = 0u64;
    let mut allocs_at_warmup = None;
    // Allocations inside iceoryx2 publish calls (one small Rc per loan in 0.10).
    let mut transport_allocations = 0u64;
    let mut counted_send = |send: &mut dyn FnMut() -> bool, counting: bool| -> bool {
        let before = thread_allocations();
        let ok = send();
        if counting {
            transport_allocations += thread_allocations() - before;
        }
        ok
    };
    let started = Instant::now();
    let started_ns = monotonic_ns();
    loop {
        wakes += 1;
        if wakes == 100 {
            allocs_at_warmup = Some(thread_allocations());
        }
        if stop_requested(&control, stop) {
            stopped_early = true;
            break;
        }
        // Status before data: a DONE is published after the sender's last sample.
        while let Ok(Some(st)) = statuses.receive() {
            if st.payload().state == Status::DONE {
                match Process::from_code(st.payload().process) {
                    Some(Process::Master) => links[0].close(),
                    Some(Process::Slave) => links[1].close(),
                    _ => {}
                }
            }
        }
        while let Ok((dirs, profile)) = swaps.pop() {
            if dirs & ProfileRequest::M2S != 0 {
                links[0].stage(profile.clone());
            }
            if dirs & ProfileRequest::S2M != 0 {
                links[1].stage(profile);
            }
        }
        for (link, ports) in links.iter_mut().zip([&m2s, &s2m]) {
            while let Ok(Some(s)) = ports.from.receive() {
                for entry in link.arrive(*s.payload(), monotonic_ns()).into_iter().flatten() {
                    sink.push(entry);
                }
            }
        }

        match &grants {
            None => {
                let counting = allocs_at_warmup.is_some();
                for (link, ports) in links.iter_mut().zip([&m2s, &s2m]) {
                    while let Some(entry) = link.release_due(monotonic_ns(), |w| {
                        counted_send(&mut || ports.to.send_copy(*w).is_ok(), counting)
                    }) {
                        sink.push(entry);
                    }
                }
                if links.iter().all(Link::finished) {
                    break;
                }
                // Sleep until the next release or the next arrival.
                match links.iter().filter_map(Link::next_due_ns).min() {
                    None => {
                        wake.wait_for(IDLE_WAIT);
                    }
                    Some(due) if due > monotonic_ns() + spin_ns => {
                        wake.wait_until(due - spin_ns);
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
            Some((grant_m, notify_m, grant_s, notify_s)) => {
                // Receiver of links[0] is the slave, of links[1] the master.
                for (r, (grant_pub, notify)) in
                    [(grant_s, notify_s), (grant_m, notify_m)].into_iter().enumerate()
                {
                    let (incoming, receivers_own) = if r == 0 { (0, 1) } else { (1, 0) };
                    loop {
                        let next = granted[r].map_or(0, |g| g + 1);
                        if next >= ticks {
                            break;
                        }
                        // The receiver must have finished tick next - 1 ...
                        let own_done =
                            next == 0 || links[receivers_own].last_seq().is_some_and(|s| s + 1 >= next);
                        // ... and every sample due at `next` must be in.
                        if !own_done || !links[incoming].complete_through_tick(next, ticks) {
                            break;
                        }
                        let link = &mut links[incoming];
                        let to = if r == 0 { &m2s.to } else { &s2m.to };
                        let counting = allocs_at_warmup.is_some();
                        while let Some(entry) = link.release_through_tick(next, monotonic_ns(), |w| {
                            counted_send(&mut || to.send_copy(*w).is_ok(), counting)
                        }) {
                            sink.push(entry);
                        }
                        granted[r] = Some(next);
                        if !counted_send(&mut || grant_pub.send_copy(Grant { tick: next }).is_ok(), counting)
                        {
                            return Err(RuntimeError::Peer("cannot publish a grant".into()));
                        }
                        let _ = notify.notify();
                    }
                }
                let all_granted = granted.iter().all(|g| g.is_some_and(|g| g + 1 >= ticks));
                if all_granted && links.iter().all(Link::closed) {
                    break;
                }
                wake.wait_for(IDLE_WAIT);
            }
        }
    }
    let loop_allocations = allocs_at_warmup.map_or(0, |a| thread_allocations() - a);
    control_stop.store(true, AtomicOrdering::Relaxed);
    let _ = control_thread.join();
    for link in &links {
        sink.push(link.counts());
    }
    let released: u64 = links.iter().map(Link::released).sum();
    let end = RunEnd {
        count: released,
        missed: 0,
        dropped_entries: sink.dropped(),
        stopped_early,
        loop_allocations,
        transport_allocations,
        cpu_time_ns: process_cpu_ns(),
        wall_ns: monotonic_ns().saturating_sub(started_ns),
        stale_dropped: 0,
    };
    sink.finish(ChannelEntry::End(end))?;
    let _ = status.send_copy(Status {
        process: Process::Channel.code(),
        state: Status::DONE,
        pid: u64::from(std::process::id()),
    });
    tracing::info!(
        released,
        wakes,
        overflowed = links.iter().map(Link::overflowed).sum::<u64>(),
        loop_allocations,
        transport_allocations,
        seconds = started.elapsed().as_secs_f64(),
        stopped_early,
        "done"
    );
    Ok(())
}
