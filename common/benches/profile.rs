//! Delay-profile evaluation per sample (issue 4 target: ≤ 200 ns).
//!
//! `cargo bench -p teleop-common --bench profile`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use teleop_common::network::{LinkModel, Profile, release_tick};

fn fate_per_sample(c: &mut Criterion) {
    let mut g = c.benchmark_group("profile_fate");
    for name in ["paper", "wan-jitter", "wifi-lossy", "congested-ramp", "trace-replay"] {
        let mut m = LinkModel::new(Profile::load(name).expect("library profile"));
        let mut seq = 0u64;
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                let t = seq as f64 * 1e-3;
                let f = m.fate(seq, t);
                seq += 1;
                black_box(release_tick(seq, t, &f, 1000.0))
            });
        });
    }
    g.finish();
}

criterion_group!(benches, fate_per_sample);
criterion_main!(benches);
