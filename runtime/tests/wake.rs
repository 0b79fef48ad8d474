//! `EventWaiter` wakes on every notification burst and honours its deadline.
//! The lost wake-up it guards against is a race: this test makes it likely
//! (two notifiers at 10 kHz for 2 s) but cannot force it, so a pass without the
//! drain-before-ppoll fix is possible; a fail is always a real lost wake-up.
//!
//! two notifiers in other threads notifying at 10 kHz must never leave the waiter
//! asleep for long (a lost wake-up shows as a long gap), and a wait with no
//! notification must last until its deadline.

use std::time::{Duration, Instant};

use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::wake::EventWaiter;
use teleop_runtime::wire::services;

#[test]
fn notifications_at_10_khz_always_wake_the_waiter() {
    let instance = format!("wake{}", std::process::id());
    let ipc = Ipc::new(&instance, "waiter").expect("node");
    let waiter = EventWaiter::new(ipc.listener(services::CHANNEL_WAKE).expect("listener"));
    let inst = instance.clone();
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let done_n = done.clone();
    // Two notifiers, as the channel has (master and slave): the case in which
    // iceoryx2's notified state can outlive the datagrams.
    let notifiers: Vec<_> = (0..2)
        .map(|i| {
            let (inst, done) = (inst.clone(), done_n.clone());
            std::thread::spawn(move || {
                let ipc = Ipc::new(&inst, &format!("notifier{i}")).expect("node");
                let n = ipc.notifier(services::CHANNEL_WAKE).expect("notifier");
                let t0 = Instant::now();
                while t0.elapsed() < Duration::from_secs(2) {
                    n.notify().expect("notify");
                    std::thread::sleep(Duration::from_micros(100));
                }
                done.store(true, std::sync::atomic::Ordering::SeqCst);
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(50));
    let mut worst = Duration::ZERO;
    let mut wakes = 0;
    while !done.load(std::sync::atomic::Ordering::SeqCst) {
        let t = Instant::now();
        waiter.wait_until(monotonic_ns() + 500_000_000);
        // The last wait may outlast the notifier; it does not count.
        if !done.load(std::sync::atomic::Ordering::SeqCst) {
            worst = worst.max(t.elapsed());
        }
        wakes += 1;
    }
    for n in notifiers {
        n.join().expect("notifier");
    }
    println!("{wakes} wakes, longest wait {worst:?}");
    assert!(wakes > 100, "only {wakes} wakes in 2 s of notifications");
    // A lost wake-up sleeps until the 500 ms deadline.
    assert!(worst < Duration::from_millis(250), "a wait lasted {worst:?} although notifications kept coming");
}

#[test]
fn without_notifications_the_wait_lasts_until_the_deadline() {
    let instance = format!("wakeq{}", std::process::id());
    let ipc = Ipc::new(&instance, "waiter").expect("node");
    let waiter = EventWaiter::new(ipc.listener(services::CHANNEL_WAKE).expect("listener"));
    let deadline = monotonic_ns() + 20_000_000;
    let notified = waiter.wait_until(deadline);
    assert!(!notified);
    assert!(monotonic_ns() >= deadline, "woke before the deadline");
}

/// On one host a side's publish wakes the channel; across two hosts it wakes
/// the bridge's sending thread instead (`bridge_wake`), since this host's
/// channel does not hold the outgoing direction, and the bridge's own
/// publishes into the channel no longer wake the sending thread. The side's
/// last wake after its DONE reaches both.
#[test]
fn a_side_wakes_the_channel_on_one_host_and_the_bridge_across_hosts() {
    use teleop_common::control::Role;
    use teleop_runtime::transport::{ShmSideTransport, SideTransport};
    use teleop_runtime::wire::WireSample;
    for across_hosts in [false, true] {
        let instance = format!("wakeside{}{}", std::process::id(), u8::from(across_hosts));
        let ipc = Ipc::new(&instance, "test").expect("node");
        let channel = EventWaiter::new(ipc.listener(services::CHANNEL_WAKE).expect("listener"));
        let bridge = EventWaiter::new(ipc.listener(services::BRIDGE_WAKE).expect("listener"));
        let mut side = ShmSideTransport::open(&ipc, Role::Master, across_hosts).expect("side ports");
        assert!(side.publish(&WireSample::default()), "publish refused");
        let wait = Duration::from_millis(50);
        assert_eq!(bridge.wait_for(wait), across_hosts, "bridge woken (across hosts: {across_hosts})");
        assert_eq!(channel.wait_for(wait), !across_hosts, "channel woken (across hosts: {across_hosts})");
        side.wake_channel();
        assert!(channel.wait_for(wait), "the last wake missed the channel (across hosts: {across_hosts})");
        assert_eq!(
            bridge.wait_for(wait),
            across_hosts,
            "the last wake and the bridge (across hosts: {across_hosts})"
        );
    }
}
