//! What the iceoryx2 operations of a tick allocate: receive, notify and draining
//! a listener allocate nothing; a publish allocates exactly one small `Rc` (the
//! shared state iceoryx2 0.10 creates in `SampleMutUninit::new` for every loan).
//! The runtime reports that count apart as `transport_allocations`; if iceoryx2
//! stops allocating there, or starts allocating more, this test says so.

use teleop_common::alloc_count::{CountingAllocator, count_allocations};
use teleop_runtime::ipc::Ipc;
use teleop_runtime::wire::{WireSample, services};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn per_tick_ipc_operations_do_not_allocate() {
    let instance = format!("alloc{}", std::process::id());
    let ipc = Ipc::new(&instance, "test").expect("node");
    let publisher = ipc.publisher::<WireSample>(services::MASTER_TO_CHANNEL).expect("pub");
    let subscriber = ipc.subscriber::<WireSample>(services::MASTER_TO_CHANNEL).expect("sub");
    let notifier = ipc.notifier(services::CHANNEL_WAKE).expect("notifier");
    let listener = ipc.listener(services::CHANNEL_WAKE).expect("listener");
    let w = WireSample::default();
    // Warm up every path once.
    for _ in 0..3 {
        publisher.send_copy(w).expect("send");
        notifier.notify().expect("notify");
        while let Ok(Some(_)) = subscriber.receive() {}
        let _ = listener.try_wait(|_| {});
    }
    let (_, send) = count_allocations(|| {
        for _ in 0..100 {
            publisher.loan_uninit().expect("loan").write_payload(w).send().expect("send");
        }
    });
    let (received, recv) = count_allocations(|| {
        let mut n = 0u64;
        while let Ok(Some(_)) = subscriber.receive() {
            n += 1;
        }
        n
    });
    assert_eq!(received, 100, "every sample sent is received (the buffer holds 1024)");
    let (_, notify) = count_allocations(|| {
        for _ in 0..100 {
            notifier.notify().expect("notify");
        }
    });
    let (_, drain) = count_allocations(|| {
        for _ in 0..100 {
            let _ = listener.try_wait(|_| {});
        }
    });
    assert_eq!((recv, notify, drain), (0, 0, 0), "allocations: receive, notify, drain");
    assert_eq!(send, 100, "iceoryx2 0.10 allocates one Rc per loaned sample; 100 sends made {send}");
}
