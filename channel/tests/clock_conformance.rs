//! One conformance suite for the channel's clocks (`ChannelClock`): real time
//! (`RealtimeRelease`) and the virtual clock (`VirtualRelease`, here with its
//! grants kept in memory, `MemGrants`), both over the in-memory transport, fed
//! as the channel loop feeds them (arrivals into each direction's `Link`, then
//! what is due first, then release, until the clock says the run is over).
//!
//! The contract: every sample of each direction due within the run (by its
//! receiver's last tick) reaches that direction's receiver exactly once and
//! in order, and its sender's samples only; one due after the last tick stays
//! undelivered (no tick can use it: the channel counts it, as the simulator
//! does); the run ends once both senders are done; real time releases
//! nothing before its due time less the lead; the virtual clock grants each
//! side every tick once, in order.

use std::time::{Duration, Instant};

use teleop_channel::{ChannelClock, Link, MemGrants, Outlet, RealtimeRelease, VirtualRelease};
use teleop_common::network::Profile;
use teleop_common::scenario::FaultPlan;
use teleop_common::telemetry::{ChannelEntry, LogHeader};
use teleop_common::vocab::{ClockMode, Direction, PerDirection, Process};
use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::counters::LoopCounters;
use teleop_runtime::telemetry::TelemetrySink;
use teleop_runtime::transport::{ChannelTransport, SideTransport, mem};
use teleop_runtime::wire::WireSample;

const TICKS: u64 = 60;
const PERIOD_NS: u64 = 1_000_000;
const DELAY_S: f64 = 0.003;
const LEAD_NS: u64 = 3 * PERIOD_NS / 2;

fn header(clock: ClockMode) -> LogHeader {
    LogHeader {
        process: Process::Channel,
        instance: "conformance".into(),
        rate_hz: 1000.0,
        clock,
        controller: String::new(),
        scenario: "conformance".into(),
        realtime: String::new(),
        run_id: String::new(),
        release_lead_ns: 0,
    }
}

/// The samples due by the last tick: those sent up to `TICKS - 1 - delay`.
const DELIVERED: u64 = TICKS - (DELAY_S * 1e3) as u64;

/// Runs `clock` over a run of `TICKS` ticks each way with tick 0 at
/// `epoch_ns`, the senders' DONE (each direction closed) at `done_at_ns`
/// (real time: when their last tick has passed) or at once; returns what each
/// direction's receiver got.
fn run(
    clock: &mut impl ChannelClock,
    epoch_ns: u64,
    done_at_ns: Option<u64>,
    clock_mode: ClockMode,
) -> PerDirection<Vec<WireSample>> {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut sink = TelemetrySink::<ChannelEntry>::spawn(
        &dir.path().join("channel.tlog"),
        header(clock_mode),
        1 << 14,
        None,
    )
    .expect("sink");
    let mut counters = LoopCounters::start();
    let (mut master, mut slave, mut channel) = mem::link(4 * TICKS as usize);
    let mut links =
        PerDirection::from_fn(|d| Link::new(d, Profile::constant("c", DELAY_S), 1000.0, 4 * TICKS as usize));
    // The sides publish every tick; the channel takes them in.
    for k in 0..TICKS {
        let s = |tag| WireSample {
            seq: k,
            tick_mono_ns: epoch_ns + k * PERIOD_NS,
            state: tag,
            ..WireSample::default()
        };
        assert!(master.publish(&s(1)) && slave.publish(&s(2)));
    }
    for (d, link) in links.iter_mut() {
        while let Some(s) = channel.receive(d) {
            for entry in link.arrive(s, monotonic_ns(), false).into_iter().flatten() {
                sink.push(entry);
            }
        }
    }
    let t0 = Instant::now();
    loop {
        if done_at_ns.is_none_or(|t| monotonic_ns() >= t) {
            links.iter_mut().for_each(|(_, l)| l.close());
        }
        // As the loop does: what is due first, then (arrivals and) release.
        let mut out = Outlet::new(&mut channel, &mut sink, &mut counters);
        clock.release_first(&mut links, &mut out);
        if clock.release(&mut links, &mut out).expect("release") {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "the run did not end");
        std::thread::sleep(Duration::from_micros(100));
    }
    let mut got = PerDirection::<Vec<WireSample>>::default();
    slave.receive_all(|w| got.m2s.push(w));
    master.receive_all(|w| got.s2m.push(w));
    drop(sink);
    got
}

fn conforms(got: &PerDirection<Vec<WireSample>>) {
    for (d, tag) in [(Direction::MasterToSlave, 1), (Direction::SlaveToMaster, 2)] {
        let seqs: Vec<u64> = got[d].iter().map(|w| w.seq).collect();
        // A prefix of the run's samples, each once, in order, holding every
        // sample due by the last tick (real time may also hand over, within
        // its lead, one due after it, which no tick uses).
        let n = seqs.len() as u64;
        assert!((DELIVERED..=TICKS).contains(&n), "{}: {n} delivered", d.name());
        assert_eq!(
            seqs,
            (0..n).collect::<Vec<_>>(),
            "{}: every sample due in the run once, in order",
            d.name()
        );
        assert!(got[d].iter().all(|w| w.state == tag), "{}: its own sender's samples only", d.name());
    }
}

/// The real-time clock of a run with tick 0 at `epoch_ns`, with the default
/// lead (MODEL §7 "Real time"): 1.5 periods ahead of due.
fn realtime(epoch_ns: u64) -> RealtimeRelease {
    RealtimeRelease {
        spin_ns: 0,
        epoch_ns,
        lead_ns: LEAD_NS,
        period_ns: PERIOD_NS,
        link_timeout_ns: u64::MAX / 4,
        faults: FaultPlan::default(),
    }
}

#[test]
fn real_time_releases_every_sample_once_in_order_and_never_early() {
    let epoch_ns = monotonic_ns() + 2 * PERIOD_NS;
    let mut clock = realtime(epoch_ns);
    let done_at = epoch_ns + (TICKS - 1) * PERIOD_NS;
    let got = run(&mut clock, epoch_ns, Some(done_at), ClockMode::Realtime);
    conforms(&got);
    for w in got.m2s.iter().chain(&got.s2m) {
        assert!(
            w.release_ns + LEAD_NS >= w.due_ns,
            "sample {} released at {} before its due time {} less the lead",
            w.seq,
            w.release_ns,
            w.due_ns
        );
        assert!(w.due_ns >= w.tick_mono_ns + (DELAY_S * 1e9) as u64, "due no earlier than its delay");
    }
}

#[test]
fn the_virtual_clock_releases_every_sample_once_and_grants_every_tick_in_order() {
    let mut clock = VirtualRelease::with_ports(MemGrants::default(), TICKS, 1000.0, FaultPlan::default());
    let got = run(&mut clock, 0, None, ClockMode::Virtual);
    conforms(&got);
    assert_eq!(got.m2s.len() as u64, DELIVERED, "lockstep: exactly the samples due by the last tick");
    for (role, g) in clock.ports.granted.iter() {
        assert_eq!(g, &(0..TICKS).collect::<Vec<_>>(), "{}: every tick once, in order", role.name());
    }
}

/// A channel's link of `n` samples each way, sent a period apart from
/// `epoch_ns`, all arrived; the in-memory transport's three ends.
fn arrived(n: u64, epoch_ns: u64) -> (PerDirection<Link>, mem::MemSide, mem::MemSide, mem::MemChannel) {
    let (mut master, mut slave, mut channel) = mem::link(4 * n as usize);
    let mut links =
        PerDirection::from_fn(|d| Link::new(d, Profile::constant("c", DELAY_S), 1000.0, 4 * n as usize));
    for k in 0..n {
        let s = WireSample { seq: k, tick_mono_ns: epoch_ns + k * PERIOD_NS, ..WireSample::default() };
        assert!(master.publish(&s) && slave.publish(&s));
    }
    for (d, link) in links.iter_mut() {
        while let Some(s) = channel.receive(d) {
            let _ = link.arrive(s, monotonic_ns(), false);
        }
    }
    (links, master, slave, channel)
}

/// One wake-up's `release_first`, with a log and counters of its own.
fn release_first_once(
    clock: &mut impl ChannelClock,
    links: &mut PerDirection<Link>,
    channel: &mut mem::MemChannel,
    mode: ClockMode,
) {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut sink =
        TelemetrySink::<ChannelEntry>::spawn(&dir.path().join("c.tlog"), header(mode), 1 << 10, None)
            .expect("sink");
    let mut counters = LoopCounters::start();
    clock.release_first(links, &mut Outlet::new(channel, &mut sink, &mut counters));
}

#[test]
fn real_time_releases_what_is_due_first_and_nothing_that_is_not() {
    // Samples 0-9 sent from 10-11 ms ago on, tick 0 on the receiver's grid (a
    // link's grid starts at 0 unless told its receiver's epoch): with a 3 ms
    // delay and a 1.5 ms lead, those sent up to 8.5 ms before now are due for
    // release.
    let now = monotonic_ns();
    let epoch_ns = (now / PERIOD_NS - 10) * PERIOD_NS;
    let (mut links, mut master, mut slave, mut channel) = arrived(10, epoch_ns);
    let mut clock = realtime(epoch_ns);
    release_first_once(&mut clock, &mut links, &mut channel, ClockMode::Realtime);
    let after = monotonic_ns();
    let mut got = PerDirection::<Vec<WireSample>>::default();
    slave.receive_all(|w| got.m2s.push(w));
    master.receive_all(|w| got.s2m.push(w));
    for (d, got) in got.iter() {
        // Due by `now`, at least 10 ms after tick 0: 0..=8 (sample k is due at
        // epoch + (k + 3) ms, released 1.5 ms before); up to 11 ms, or by
        // `after`, perhaps one more.
        let n = got.len() as u64;
        assert!((9..=10).contains(&n), "{}: {n} released", d.name());
        assert_eq!(got.iter().map(|w| w.seq).collect::<Vec<_>>(), (0..n).collect::<Vec<_>>());
        for w in got {
            assert!(w.due_ns - LEAD_NS <= w.release_ns && w.release_ns <= after, "{}: {w:?}", d.name());
        }
        assert!(
            links[d].next_due_ns().is_none_or(|due| due - LEAD_NS > now),
            "{}: something due stayed",
            d.name()
        );
    }
}

#[test]
fn the_virtual_clock_releases_nothing_first() {
    // Its grants follow the arrivals: release_first neither releases nor grants.
    let (mut links, mut master, mut slave, mut channel) = arrived(10, 0);
    let mut clock = VirtualRelease::with_ports(MemGrants::default(), 10, 1000.0, FaultPlan::default());
    release_first_once(&mut clock, &mut links, &mut channel, ClockMode::Virtual);
    let mut n = 0;
    slave.receive_all(|_| n += 1);
    master.receive_all(|_| n += 1);
    assert_eq!(n, 0, "nothing released");
    assert!(clock.ports.granted.iter().all(|(_, g)| g.is_empty()), "nothing granted");
}
