//! One conformance suite for every pacer (MODEL §7 step 7): real time
//! (`RealtimePacer`), the virtual clock's grants (`VirtualPacer`, over
//! iceoryx2) and the in-memory `SteppedPacer`, driven as the side loop drives
//! them: tick `k`, then `k + 1 + missed`.
//!
//! The contract: every tick asked for is paced, in order (`woke_ns` never goes
//! back); `missed` never reaches past the last tick; the wake-up latency is
//! never negative; and a pacer that must wait gives up on a stop request
//! (`None`) instead of pacing.

use std::time::Duration;

use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::pacing::{Pacer, RealtimePacer, SteppedPacer, VirtualPacer};
use teleop_runtime::wake::EventWaiter;
use teleop_runtime::wire::{Grant, services};

const TICKS: u64 = 40;

/// Drives `pacer` through a run of `TICKS` as the side loop does; returns the
/// ticks that ran and the periods held.
fn drive(pacer: &mut dyn Pacer, before_each: &mut dyn FnMut(u64)) -> (Vec<u64>, u64) {
    let (mut k, mut ran, mut held, mut last_woke) = (0, Vec::new(), 0, 0);
    while k < TICKS {
        before_each(k);
        let p = pacer.pace(k, TICKS, &|| false).expect("pace").expect("not stopped");
        assert!(p.woke_ns >= last_woke, "tick {k}: woke at {} after {last_woke}", p.woke_ns);
        assert!(p.wake_latency_ns >= 0, "tick {k}: latency {}", p.wake_latency_ns);
        assert!(k + p.missed < TICKS, "tick {k}: {} missed reaches past the end", p.missed);
        last_woke = p.woke_ns;
        held += p.missed;
        k += p.missed;
        ran.push(k);
        k += 1;
    }
    (ran, held)
}

fn conforms(pacer: &mut dyn Pacer, before_each: &mut dyn FnMut(u64)) {
    let (ran, held) = drive(pacer, before_each);
    assert_eq!(ran.len() as u64 + held, TICKS, "every tick ran or was held");
    assert!(ran.windows(2).all(|w| w[0] < w[1]), "in order: {ran:?}");
}

#[test]
fn the_stepped_pacer_conforms_and_holds_what_a_late_wake_spans() {
    let period = 1_000_000;
    // Tick 10's wake-up is 3.5 periods late; the last tick's too.
    let mut p = SteppedPacer::new(5_000, period, |k| match k {
        10 | 39 => 3 * period + period / 2,
        _ => 1_000,
    });
    conforms(&mut p, &mut |_| {});
    let mut p = SteppedPacer::new(5_000, period, |k| if k == 10 { 3 * period + period / 2 } else { 0 });
    let (ran, held) = drive(&mut p, &mut |_| {});
    assert_eq!(held, 3);
    assert!(ran.contains(&13) && !ran.contains(&11), "tick 10's wake ran tick 13: {ran:?}");
    assert!(p.pace(0, TICKS, &|| true).expect("pace").is_none(), "a stop request is honoured");
}

#[test]
fn the_realtime_pacer_conforms() {
    let period = 200_000;
    // Tick 0 a little ahead: a few real sleeps, any lateness the machine gives.
    let mut p = RealtimePacer { epoch_ns: monotonic_ns() + 1_000_000, period_ns: period, spin_ns: 0 };
    conforms(&mut p, &mut |_| {});
    // Begun 10.5 periods late, the first wake-up holds ten ticks.
    let mut p =
        RealtimePacer { epoch_ns: monotonic_ns() - 10 * period - period / 2, period_ns: period, spin_ns: 0 };
    let first = p.pace(0, TICKS, &|| false).expect("pace").expect("paced");
    assert!(first.missed >= 10, "{first:?}");
}

#[test]
fn the_virtual_pacer_conforms_and_gives_up_on_a_stop() {
    let instance = format!("pacer{}", std::process::id());
    let side = Ipc::new(&instance, "master").expect("node");
    let channel = Ipc::new(&instance, "channel").expect("node");
    let mut p = VirtualPacer::new(
        side.subscriber::<Grant>(services::GRANT_TO_MASTER).expect("grants"),
        EventWaiter::new(side.listener(services::MASTER_WAKE).expect("wake")),
    );
    let grants = channel.publisher::<Grant>(services::GRANT_TO_MASTER).expect("grant port");
    let wake = channel.notifier(services::MASTER_WAKE).expect("notifier");
    // The channel grants each tick just before it is asked for.
    conforms(&mut p, &mut |k| {
        grants.send_copy(Grant { tick: k }).expect("grant");
        let _ = wake.notify();
    });
    // No grant for tick TICKS: a stop request ends the wait.
    let t0 = std::time::Instant::now();
    assert!(p.pace(TICKS, TICKS + 1, &|| t0.elapsed() > Duration::from_millis(50)).expect("pace").is_none());
}
