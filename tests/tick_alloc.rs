//! No heap allocation inside a tick: after start-up, ticks of every controller and
//! of the whole two-sided simulation allocate nothing (counted per thread by the
//! counting global allocator). A `Vec`, `format!` or boxed closure slipped into
//! the tick path breaks this.

use teleop_common::alloc_count::{CountingAllocator, count_allocations};
use teleop_common::control::ControllerKind;
use teleop_common::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn the_allocator_counts() {
    let (_, n) = count_allocations(|| std::hint::black_box(vec![1u8; 16]));
    assert_eq!(n, 1, "the counting allocator must see an allocation");
}

#[test]
fn ten_thousand_ticks_of_every_controller_allocate_nothing() {
    for kind in ControllerKind::ALL {
        let sc = Scenario::paper().with_controller(kind);
        let mut sim = teleop_launch::simulate::simulation(&sc);
        // Start-up: the first ticks may touch lazily initialised state.
        for _ in 0..10 {
            sim.step();
        }
        let (checksum, n) = count_allocations(|| {
            let mut acc = 0.0;
            for _ in 0..10_000 {
                let (m, s) = sim.step();
                acc += m.record.tau[0] + s.record.tau[1];
            }
            acc
        });
        assert!(checksum.is_finite());
        assert_eq!(n, 0, "{kind}: {n} allocations in 10 000 ticks");
    }
}

#[test]
fn the_watchdog_safe_states_and_guards_allocate_nothing() {
    // Every safety path in 10 000 ticks: a blackout each way (loss, safe
    // states, resume), a frozen channel (backlog), a frozen side, a NaN.
    let toml = "duration_s = 11.0\n\
        [[faults]]\nat_s = 1.0\nkind = \"blackout\"\nduration_s = 0.5\ntarget = \"m2s\"\n\
        [[faults]]\nat_s = 3.0\nkind = \"blackout\"\nduration_s = 0.5\ntarget = \"s2m\"\n\
        [[faults]]\nat_s = 5.0\nkind = \"freeze\"\nduration_s = 0.5\ntarget = \"channel\"\n\
        [[faults]]\nat_s = 7.0\nkind = \"freeze\"\nduration_s = 0.3\ntarget = \"slave\"\n\
        [[faults]]\nat_s = 9.0\nkind = \"nan\"\ntarget = \"master\"\n";
    let sc = Scenario::from_toml_str(toml, "<test>", std::path::Path::new(".")).expect("scenario");
    let mut sim = teleop_launch::simulate::simulation(&sc);
    for _ in 0..10 {
        sim.step();
    }
    let (modes, n) = count_allocations(|| {
        let mut left_tracking = 0u64;
        for _ in 0..10_000 {
            let (m, s) = sim.step();
            left_tracking += u64::from(m.record.mode != teleop_common::safety::Mode::Tracking);
            left_tracking += u64::from(s.record.mode != teleop_common::safety::Mode::Tracking);
        }
        left_tracking
    });
    assert!(modes > 1000, "the drills must drive the sides out of tracking ({modes} ticks)");
    assert_eq!(n, 0, "{n} allocations in 10 000 ticks with the safety paths");
}
