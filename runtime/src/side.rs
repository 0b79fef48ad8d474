//! The loop of a side process (master or slave): MODEL §7 on a real clock.
//!
//! Both sides run the very `Side::tick` that `teleop sim` runs. Per tick, in
//! realtime mode: sleep to the absolute deadline `epoch + k · period`; if the wake
//! is a whole period or more late, hold the plant over the missed periods with the
//! last torque (ZOH) and count them, never running catch-up control ticks; take
//! the freshest sample the channel released (MODEL §2's history before the
//! first); tick; publish; notify the channel; queue the telemetry entry. In virtual
//! mode the deadline is replaced by the channel's grant for tick `k`, so the run is
//! lockstep and bit-identical to the simulator.
//!
//! Staggered (`--stagger`), the slave's epoch is half a period after the
//! master's. In phase, master, slave and the channel's releases (due at the
//! sender's tick time plus a delay of whole ticks) all wake at the same instants,
//! contending for the cores, and whether a sample released at the receiver's
//! tick instant is taken at that tick or the next is a race: the delay a
//! receiver sees is `T` or `T + period`. Staggered, no two of them wake together
//! on two cores and every sample is taken exactly `T + period/2` after it was
//! sent.
//!
//! Nothing in a tick allocates, writes a file or takes a lock.

use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use teleop_common::alloc_count::thread_allocations;
use teleop_common::control::Role;
use teleop_common::telemetry::{LogHeader, RunEnd, SideEntry, SideTick, TickTiming};
use teleop_common::tick::Sample;
use teleop_common::wire::{Control, Grant, N, Process, Status, WireSample, services};

use crate::RuntimeError;
use crate::args::{ClockMode, ProcessArgs};
use crate::clock::{monotonic_ns, process_cpu_ns};
use crate::ipc::Ipc;
use crate::signals::StopFlag;
use crate::telemetry::TelemetrySink;
use crate::wake::EventWaiter;

/// Telemetry queue length: 65 536 ticks, over a minute at 1 kHz of writer stall.
pub const TELEMETRY_QUEUE: usize = 1 << 16;
/// How long a process waits for the launcher's start command.
pub const START_TIMEOUT: Duration = Duration::from_secs(30);
/// Virtual clock: how long a side waits for a grant before giving up.
pub const GRANT_TIMEOUT: Duration = Duration::from_secs(10);
/// Ticks after which the loop counts allocations (start-up may allocate).
pub const WARMUP_TICKS: u64 = 10;

/// The process of a role.
pub fn process_of(role: Role) -> Process {
    match role {
        Role::Master => Process::Master,
        Role::Slave => Process::Slave,
    }
}

/// Publishes READY and waits for START (or STOP / a signal). Returns the epoch,
/// or `None` if told to stop first.
pub fn wait_for_start(
    control: &Subscriber<ipc::Service, Control, ()>,
    status: &iceoryx2::port::publisher::Publisher<ipc::Service, Status, ()>,
    process: Process,
    stop: &StopFlag,
) -> Result<Option<u64>, RuntimeError> {
    status
        .send_copy(Status {
            process: process.code(),
            state: Status::READY,
            pid: u64::from(std::process::id()),
        })
        .map_err(|e| RuntimeError::ipc("publishing READY", e))?;
    let t0 = Instant::now();
    while t0.elapsed() < START_TIMEOUT {
        if stop.is_set() {
            return Ok(None);
        }
        while let Ok(Some(c)) = control.receive() {
            match c.payload().command {
                Control::START => return Ok(Some(c.payload().epoch_ns)),
                Control::STOP => return Ok(None),
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err(RuntimeError::StartTimeout(START_TIMEOUT.as_secs()))
}

/// True if the launcher sent STOP (checked once a tick; no allocation).
#[inline]
pub fn stop_requested(control: &Subscriber<ipc::Service, Control, ()>, stop: &StopFlag) -> bool {
    if stop.is_set() {
        return true;
    }
    while let Ok(Some(c)) = control.receive() {
        if c.payload().command == Control::STOP {
            stop.set();
        }
    }
    stop.is_set()
}

/// Drains `sub`, keeping the freshest sample (highest sequence number). Returns
/// how many arrived older than the one already held (possible only if the
/// channel reorders).
#[inline]
fn drain_freshest(sub: &Subscriber<ipc::Service, WireSample, ()>, latest: &mut Option<Sample<N>>) -> u64 {
    let mut stale = 0;
    while let Ok(Some(s)) = sub.receive() {
        let w = *s.payload();
        match latest {
            Some(l) if w.seq <= l.seq => stale += 1,
            _ => *latest = Some(w.sample()),
        }
    }
    stale
}

/// Virtual clock: waits until the channel has granted tick `k`.
fn wait_for_grant(
    grants: &Subscriber<ipc::Service, Grant, ()>,
    wake: &EventWaiter,
    granted: &mut Option<u64>,
    k: u64,
    stop: &StopFlag,
) -> Result<bool, RuntimeError> {
    let t0 = Instant::now();
    loop {
        while let Ok(Some(g)) = grants.receive() {
            *granted = Some(granted.map_or(g.payload().tick, |x| x.max(g.payload().tick)));
        }
        if granted.is_some_and(|g| g >= k) {
            return Ok(true);
        }
        if stop.is_set() {
            return Ok(false);
        }
        if t0.elapsed() > GRANT_TIMEOUT {
            return Err(RuntimeError::Peer(format!(
                "no grant for tick {k} from the channel within {} s",
                GRANT_TIMEOUT.as_secs()
            )));
        }
        wake.wait_for(Duration::from_millis(20));
    }
}

/// Runs one side process to the end of the scenario (or a stop).
pub fn run(role: Role, args: &ProcessArgs, stop: &StopFlag) -> Result<(), RuntimeError> {
    let sc = args.scenario()?;
    let process = process_of(role);
    let (out_leaf, in_leaf, grant_leaf, wake_leaf) = match role {
        Role::Master => (
            services::MASTER_TO_CHANNEL,
            services::CHANNEL_TO_MASTER,
            services::GRANT_TO_MASTER,
            services::MASTER_WAKE,
        ),
        Role::Slave => (
            services::SLAVE_TO_CHANNEL,
            services::CHANNEL_TO_SLAVE,
            services::GRANT_TO_SLAVE,
            services::SLAVE_WAKE,
        ),
    };
    let ipc = Ipc::new(&args.instance, role.name())?;
    let publisher = ipc.publisher::<WireSample>(out_leaf)?;
    let inbox = ipc.subscriber::<WireSample>(in_leaf)?;
    let channel_wake = ipc.notifier(services::CHANNEL_WAKE)?;
    let control = ipc.subscriber::<Control>(services::CONTROL)?;
    let status = ipc.publisher::<Status>(services::STATUS)?;
    let virtual_ports = match args.clock {
        ClockMode::Virtual => {
            Some((ipc.subscriber::<Grant>(grant_leaf)?, EventWaiter::new(ipc.listener(wake_leaf)?)))
        }
        ClockMode::Realtime => None,
    };

    let controller = match role {
        Role::Master => sc.master.controller.kind,
        Role::Slave => sc.slave.controller.kind,
    };
    let rt = crate::rt::apply(&args.rt_request(&sc, if role == Role::Master { 0 } else { 1 }));
    let spin_ns = rt.spin_us * 1000;
    let header = LogHeader {
        realtime: rt.describe(),
        process: role.name().into(),
        instance: args.instance.clone(),
        rate_hz: sc.timing.rate_hz,
        clock: args.clock.name().into(),
        controller: controller.name().into(),
        scenario: sc.name.clone(),
    };
    let log_path = args.out.join(format!("{}.tlog", role.name()));
    let mut sink = TelemetrySink::<SideEntry>::spawn(
        &log_path,
        header,
        TELEMETRY_QUEUE,
        Some(SideEntry::End { end: RunEnd::not_started(0), final_q: [0.0; N] }),
    )?;
    let mut side = sc.side(role);
    let ticks = sc.ticks();
    let period_ns = sc.timing.period_ns();
    tracing::info!(ticks, period_ns, realtime = rt.describe().as_str(), clock = args.clock.name(), "ready");

    let Some(epoch_ns) = wait_for_start(&control, &status, process, stop)? else {
        let end = RunEnd::not_started(process_cpu_ns());
        sink.finish(SideEntry::End { end, final_q: side.state().q.into() })?;
        return Ok(());
    };
    let epoch_ns = if rt.stagger && role == Role::Slave && virtual_ports.is_none() {
        epoch_ns + period_ns / 2
    } else {
        epoch_ns
    };

    let started_ns = monotonic_ns();
    let timing_only = args.soak_s.is_some();
    let mut latest: Option<Sample<N>> = None;
    let mut granted: Option<u64> = None;
    let mut missed_total = 0u64;
    let mut stale_total = 0u64;
    let mut send_errors = 0u64;
    let mut allocs_at_warmup = None;
    let mut transport_allocations = 0u64;
    let mut stopped_early = false;
    let mut k = 0u64;
    while k < ticks {
        if k == WARMUP_TICKS {
            allocs_at_warmup = Some(thread_allocations());
        }
        // Pace the tick.
        let (woke, wake_latency_ns, missed) = match &virtual_ports {
            None => {
                let deadline = epoch_ns + k * period_ns;
                crate::rt::wait_until(deadline, spin_ns);
                let now = monotonic_ns();
                let late = now.saturating_sub(deadline);
                let missed = (late / period_ns).min(ticks - 1 - k);
                if missed > 0 {
                    side.hold(missed);
                    k += missed;
                    missed_total += missed;
                }
                // The lateness against the deadline this wake was for, however
                // many periods it spans (what cyclictest reports too).
                (now, late as i64, missed)
            }
            Some((grants, wake)) => {
                if !wait_for_grant(grants, wake, &mut granted, k, stop)? {
                    stopped_early = true;
                    break;
                }
                (monotonic_ns(), 0, 0)
            }
        };
        if stop_requested(&control, stop) {
            stopped_early = true;
            break;
        }
        stale_total += drain_freshest(&inbox, &mut latest);
        let out = side.tick(latest.as_ref());
        let t_ns = epoch_ns + k * period_ns;
        let wire = WireSample::from_sample(&out.sample, t_ns, monotonic_ns());
        let before = thread_allocations();
        if publisher.send_copy(wire).is_err() {
            send_errors += 1;
        }
        if allocs_at_warmup.is_some() {
            transport_allocations += thread_allocations() - before;
        }
        let _ = channel_wake.notify();
        let compute_ns = monotonic_ns() - woke;
        sink.push(if timing_only {
            SideEntry::Timing(TickTiming {
                k: out.record.k,
                wake_latency_ns,
                compute_ns,
                missed_before: missed,
            })
        } else {
            SideEntry::Tick(SideTick::new(
                &out.record,
                latest.map(|s| s.seq),
                wake_latency_ns,
                compute_ns,
                missed,
            ))
        });
        k += 1;
    }
    let loop_allocations = allocs_at_warmup.map_or(0, |a| thread_allocations() - a);
    let end = RunEnd {
        count: side.next_tick(),
        missed: missed_total,
        dropped_entries: sink.dropped(),
        stopped_early,
        loop_allocations,
        transport_allocations,
        cpu_time_ns: process_cpu_ns(),
        wall_ns: monotonic_ns().saturating_sub(started_ns),
        stale_dropped: stale_total,
    };
    sink.finish(SideEntry::End { end, final_q: side.state().q.into() })?;
    let _ = status.send_copy(Status {
        process: process.code(),
        state: Status::DONE,
        pid: u64::from(std::process::id()),
    });
    let _ = channel_wake.notify();
    tracing::info!(
        ticks = side.next_tick(),
        missed = missed_total,
        stale = stale_total,
        send_errors,
        loop_allocations,
        transport_allocations,
        stopped_early,
        "done"
    );
    Ok(())
}
