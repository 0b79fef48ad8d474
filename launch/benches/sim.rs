//! `teleop sim`'s work in-process, with its CSV and JSON output (issue 2 target
//! for `--controller all`; the wall time of the real command is measured by
//! `scripts/bench-sim-cli.sh`), and the simulation core alone (the paper's
//! scenario, no output), the floor any output is measured against (issue 12),
//! and with its CSVs on one thread or the sides on two.
//!
//! `cargo bench -p teleop-launch --bench sim`

use criterion::{Criterion, criterion_group, criterion_main};
use teleop_launch::cli::SimArgs;

fn sim_with_output(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut g = c.benchmark_group("sim_with_output");
    g.sample_size(20);
    for (controller, plots) in [("nftsm", false), ("nftsm", true), ("all", false), ("all", true)] {
        let name = format!("{controller}{}", if plots { "+figures" } else { "" });
        g.bench_function(&name, |b| {
            let args = SimArgs {
                scenario: Default::default(),
                controller: controller.into(),
                out: Some(tmp.path().join(&name)),
                // Every iteration rewrites the same outputs.
                force: true,
                no_plots: !plots,
                mcap: false,
            };
            b.iter(|| teleop_launch::simulate::run_quiet(&args).expect("sim"));
        });
    }
    g.finish();
}

/// The paper's scenario simulated and summarised, nothing written: what a sweep
/// point costs, and the part of `teleop sim` no output format can speed up.
fn sim_core(c: &mut Criterion) {
    let sc = teleop_common::scenario::Scenario::paper();
    let mut g = c.benchmark_group("sim_core");
    g.sample_size(20);
    g.bench_function("nftsm", |b| {
        b.iter(|| teleop_launch::simulate::simulate(&sc, None, None, false, false).expect("sim"));
    });
    // The same on two threads (the master side on the second), nothing
    // written: the floor of `teleop sim` of one controller before its CSVs.
    g.bench_function("nftsm/two_threads", |b| {
        b.iter(|| {
            let mut sim = teleop_launch::simulate::simulation(&sc);
            sim.run_on_two_threads(sc.ticks(), |_| {}, |_, _| {});
            sim
        });
    });
    // With both CSVs: the rows formatted on a second thread while one thread
    // simulates both sides, against each side on its own thread writing its
    // own rows (what `teleop sim` of one controller does).
    let tmp = tempfile::tempdir().expect("tmp");
    for (name, two_threads) in [("nftsm+csv/one_thread", false), ("nftsm+csv/two_threads", true)] {
        let dir = tmp.path().join(name.replace('/', "-"));
        g.bench_function(name, |b| {
            b.iter(|| {
                teleop_launch::simulate::simulate(&sc, None, Some(&dir), false, two_threads).expect("sim")
            });
        });
    }
    g.finish();
}

criterion_group!(benches, sim_core, sim_with_output);
criterion_main!(benches);
