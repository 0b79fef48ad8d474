//! The math core's speed (issue 2 targets): one tick of one side, and the whole
//! 6 s paper scenario of both sides without I/O.
//!
//! `cargo bench -p teleop-launch --bench tick`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use teleop_common::control::ControllerKind;
use teleop_common::scenario::Scenario;
use teleop_common::tick::Remote;

fn one_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("tick_one_side");
    for kind in ControllerKind::ALL {
        let sc = Scenario::paper().with_controller(kind);
        let mut side = teleop_master::side(&sc);
        // A realistic remote sample: the slave's first published one, always
        // fresh (due at the tick that takes it), so the watchdog and the
        // guards run and the side stays tracking.
        let remote = teleop_slave::side(&sc).tick(None).sample;
        let period_ns = sc.timing.period_ns();
        g.bench_function(BenchmarkId::from_parameter(kind), |b| {
            b.iter(|| {
                let due_ns = side.next_tick() * period_ns;
                black_box(side.tick(black_box(Some(Remote { sample: &remote, due_ns }))))
            });
        });
    }
    g.finish();
}

fn paper_scenario(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_scenario_6s_both_sides");
    g.sample_size(30);
    for kind in [ControllerKind::Nftsm, ControllerKind::PPlusD] {
        let sc = Scenario::paper().with_controller(kind);
        g.bench_function(BenchmarkId::from_parameter(kind), |b| {
            b.iter(|| {
                let mut sim = teleop_launch::simulate::simulation(&sc);
                let mut acc = 0.0;
                sim.run(sc.ticks(), |m, s| acc += m.record.e[0] + s.record.e[0]);
                black_box(acc)
            });
        });
    }
    g.finish();
}

criterion_group!(benches, one_tick, paper_scenario);
criterion_main!(benches);
