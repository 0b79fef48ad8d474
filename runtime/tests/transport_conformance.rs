//! One conformance suite for every implementation of the transport seam
//! (`SideTransport`, `ChannelTransport`), written once generic over how a
//! run's three ends are made, as iceoryx2's `conformance-tests` are generic
//! over the service: iceoryx2 shared memory (the processes') and the
//! in-memory transport (`transport::mem`) must behave alike.
//!
//! The contract: each side's samples reach the channel in its own direction
//! only, in publish order, each once; each released sample reaches the
//! direction's receiver only, in delivery order, each once; nothing arrives
//! that was not sent; a side's receive hands over everything delivered since
//! its last one; both ends keep working after the other end has drained.

use teleop_common::vocab::Direction;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::transport::{
    ChannelTransport, ShmChannelTransport, ShmSideTransport, SideTransport, mem,
};
use teleop_runtime::wire::WireSample;

/// Samples in flight per direction at most (within every implementation's
/// queue: iceoryx2's sample services hold 1024, the in-memory one is made
/// with this).
const IN_FLIGHT: usize = 200;

fn sample(seq: u64, tag: u64) -> WireSample {
    WireSample { seq, tick_mono_ns: tag, publish_ns: seq * 10 + tag, ..WireSample::default() }
}

fn drain_channel(c: &mut impl ChannelTransport, d: Direction) -> Vec<WireSample> {
    std::iter::from_fn(|| c.receive(d)).collect()
}

fn drain_side(s: &mut impl SideTransport) -> Vec<WireSample> {
    let mut out = Vec::new();
    s.receive_all(|w| out.push(w));
    out
}

/// The contract on the three ends of one fresh run.
fn conformance<M: SideTransport, S: SideTransport, C: ChannelTransport>(
    mut master: M,
    mut slave: S,
    mut channel: C,
) {
    // Nothing arrives that was not sent.
    assert!(channel.receive(Direction::MasterToSlave).is_none());
    assert!(channel.receive(Direction::SlaveToMaster).is_none());
    assert!(drain_side(&mut master).is_empty() && drain_side(&mut slave).is_empty());
    // Each side's samples reach its own direction, in order, each once.
    for k in 0..IN_FLIGHT as u64 {
        assert!(master.publish(&sample(k, 1)), "master publish {k}");
        if k % 2 == 0 {
            assert!(slave.publish(&sample(k, 2)), "slave publish {k}");
        }
    }
    let m2s = drain_channel(&mut channel, Direction::MasterToSlave);
    let s2m = drain_channel(&mut channel, Direction::SlaveToMaster);
    assert_eq!(m2s, (0..IN_FLIGHT as u64).map(|k| sample(k, 1)).collect::<Vec<_>>());
    assert_eq!(s2m, (0..IN_FLIGHT as u64).step_by(2).map(|k| sample(k, 2)).collect::<Vec<_>>());
    assert!(channel.receive(Direction::MasterToSlave).is_none(), "each once");
    // Released samples reach the direction's receiver only, in order, each once.
    for w in m2s.iter().rev().take(50) {
        assert!(channel.deliver(Direction::MasterToSlave, &WireSample { release_ns: 7, ..*w }));
    }
    for w in &s2m[..10] {
        assert!(channel.deliver(Direction::SlaveToMaster, w));
    }
    let at_slave = drain_side(&mut slave);
    let want: Vec<WireSample> =
        m2s.iter().rev().take(50).map(|w| WireSample { release_ns: 7, ..*w }).collect();
    assert_eq!(at_slave, want, "delivery order, not sequence order");
    assert_eq!(drain_side(&mut master), s2m[..10].to_vec());
    assert!(drain_side(&mut slave).is_empty() && drain_side(&mut master).is_empty(), "each once");
    // Both ends go on after draining; a wake after DONE is harmless.
    master.wake_channel();
    slave.wake_channel();
    assert!(master.publish(&sample(IN_FLIGHT as u64, 1)));
    assert_eq!(drain_channel(&mut channel, Direction::MasterToSlave), vec![sample(IN_FLIGHT as u64, 1)]);
    assert!(channel.deliver(Direction::SlaveToMaster, &sample(1, 9)));
    assert_eq!(drain_side(&mut master), vec![sample(1, 9)]);
}

#[test]
fn the_in_memory_transport_conforms() {
    let (master, slave, channel) = mem::link(IN_FLIGHT);
    let wakes_before = channel.wakes();
    conformance(master, slave, channel.clone());
    assert!(channel.wakes() > wakes_before, "publishes wake the channel");
}

#[test]
fn the_in_memory_transport_refuses_beyond_its_capacity() {
    let (mut master, _, mut channel) = mem::link(2);
    assert!(master.publish(&sample(0, 1)) && master.publish(&sample(1, 1)));
    assert!(!master.publish(&sample(2, 1)), "a full queue refuses");
    assert_eq!(drain_channel(&mut channel, Direction::MasterToSlave).len(), 2);
    assert!(master.publish(&sample(3, 1)), "room again once drained");
}

#[test]
fn iceoryx2_shared_memory_conforms() {
    let instance = format!("conform{}", std::process::id());
    // One node each, as the three processes have.
    let (mi, si, ci) = (
        Ipc::new(&instance, "master").expect("node"),
        Ipc::new(&instance, "slave").expect("node"),
        Ipc::new(&instance, "channel").expect("node"),
    );
    // The channel's subscribers first: a sample published before a subscriber
    // connects is not kept (history 0), in the processes as here.
    let channel = ShmChannelTransport::open(&ci).expect("channel ports");
    let master =
        ShmSideTransport::open(&mi, teleop_common::control::Role::Master, false).expect("master ports");
    let slave = ShmSideTransport::open(&si, teleop_common::control::Role::Slave, false).expect("slave ports");
    conformance(master, slave, channel);
}
