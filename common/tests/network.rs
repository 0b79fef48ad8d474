//! The delay-profile engine, statistically, with fixed seeds over at least
//! 10 000 samples: jitter mean and deviation, correlation, loss rate and burst
//! length, FIFO order, trace replay, determinism. A wrong scale factor, a
//! mis-wired Markov chain or an RNG drawn in a different order breaks one of them.

use std::path::Path;

use teleop_common::network::{
    BaseDelay, Jitter, JitterDistribution, LinkModel, Loss, Ordering, Profile, Trace, TraceRow, library_names,
};

const N: u64 = 50_000;

fn base(delay_s: f64) -> Profile {
    Profile { ordering: Ordering::Free, seed: 7, ..Profile::constant("test", delay_s) }
}

fn delays(p: Profile) -> Vec<f64> {
    let mut m = LinkModel::new(p);
    (0..N).map(|k| m.fate(k, k as f64 * 1e-3).delay_s).collect()
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

fn lag1(x: &[f64]) -> f64 {
    let (m, sd) = mean_sd(x);
    let c: f64 = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (x.len() - 1) as f64;
    c / (sd * sd)
}

#[test]
fn every_jitter_distribution_has_the_configured_mean_and_deviation() {
    for distribution in [
        JitterDistribution::Uniform,
        JitterDistribution::Normal,
        JitterDistribution::Pareto,
        JitterDistribution::Paretonormal,
    ] {
        for correlation in [0.0, 0.5] {
            let j = Jitter { distribution, jitter_s: 0.010, correlation };
            let d = delays(Profile { jitter: Some(j), ..base(0.100) });
            let (mean, sd) = mean_sd(&d);
            let want_sd = j.std_dev_s();
            assert!((mean - 0.100).abs() < 0.05 * 0.100, "{distribution:?} ρ={correlation}: mean {mean}");
            assert!(
                (sd - want_sd).abs() < 0.05 * want_sd,
                "{distribution:?} ρ={correlation}: sd {sd} vs {want_sd}"
            );
        }
    }
}

#[test]
fn the_correlation_shows_in_the_lag_one_autocorrelation() {
    for rho in [0.0, 0.25, 0.75] {
        let j = Jitter { distribution: JitterDistribution::Normal, jitter_s: 0.005, correlation: rho };
        let r = lag1(&delays(Profile { jitter: Some(j), ..base(0.050) }));
        assert!((r - rho).abs() < 0.03, "ρ = {rho}: lag-1 autocorrelation {r}");
    }
}

fn losses(loss: Loss) -> Vec<bool> {
    let mut m = LinkModel::new(Profile { loss, ..base(0.01) });
    (0..200_000).map(|k| m.fate(k, 0.0).lost).collect()
}

fn rate_and_burst(l: &[bool]) -> (f64, f64) {
    let lost = l.iter().filter(|x| **x).count() as f64;
    let bursts = l.windows(2).filter(|w| w[1] && !w[0]).count() as f64 + f64::from(u8::from(l[0]));
    (lost / l.len() as f64, lost / bursts)
}

#[test]
fn bernoulli_loss_rate_and_burst_length() {
    let loss = Loss::Bernoulli { p: 0.05 };
    let (rate, burst) = rate_and_burst(&losses(loss));
    assert!((rate - 0.05).abs() < 0.1 * 0.05, "rate {rate}");
    let want = loss.expected_burst().expect("closed form");
    assert!((burst - want).abs() < 0.1 * want, "burst {burst} vs {want}");
}

#[test]
fn gilbert_elliott_loss_rate_and_burst_length() {
    let loss = Loss::GilbertElliott { p: 0.01, r: 0.25, one_minus_h: 1.0, one_minus_k: 0.0 };
    let (rate, burst) = rate_and_burst(&losses(loss));
    let want_rate = loss.expected_rate();
    assert!((want_rate - 0.01 / 0.26).abs() < 1e-12);
    assert!((rate - want_rate).abs() < 0.1 * want_rate, "rate {rate} vs {want_rate}");
    assert!((burst - 4.0).abs() < 0.4, "burst {burst} vs 1/r = 4");
    // With loss in the good state too, the stationary rate still holds.
    let loss = Loss::GilbertElliott { p: 0.02, r: 0.2, one_minus_h: 0.7, one_minus_k: 0.01 };
    let (rate, _) = rate_and_burst(&losses(loss));
    assert!((rate - loss.expected_rate()).abs() < 0.1 * loss.expected_rate(), "rate {rate}");
}

#[test]
fn fifo_never_reorders_and_free_does() {
    let j = Jitter { distribution: JitterDistribution::Pareto, jitter_s: 0.020, correlation: 0.0 };
    for (ordering, may_reorder) in [(Ordering::Fifo, false), (Ordering::Free, true)] {
        let mut m = LinkModel::new(Profile { jitter: Some(j), ordering, ..base(0.030) });
        let releases: Vec<f64> = (0..20_000).map(|k| m.fate(k, k as f64 * 1e-3).release_s).collect();
        let reordered = releases.windows(2).filter(|w| w[1] < w[0]).count();
        if may_reorder {
            assert!(reordered > 100, "free ordering with 20 ms jitter at 1 kHz must reorder");
        } else {
            assert_eq!(reordered, 0, "fifo reordered {reordered} samples");
        }
    }
}

#[test]
fn a_trace_is_replayed_in_time_not_per_sample_and_loops() {
    // One row a second: at 1 kHz a thousand samples share each row's interval.
    let rows: Vec<TraceRow> = (0..7)
        .map(|i| TraceRow { t_s: f64::from(i), delay_s: 0.01 * f64::from(i + 1), lost: i == 3 })
        .collect();
    for looped in [true, false] {
        let trace = Trace::new(rows.clone(), looped).expect("valid");
        let mut m = LinkModel::new(Profile { trace: Some(trace), ..base(0.0) });
        for k in (0..20_000u64).step_by(250) {
            let t = k as f64 * 1e-3;
            let f = m.fate(k, t);
            // The rule of MODEL §2: the delay interpolated, the loss held.
            let tau = if looped { t % 7.0 } else { t.min(6.0) };
            let i = (tau.floor() as usize).min(6);
            let next = if i < 6 {
                rows[i + 1].delay_s
            } else if looped {
                rows[0].delay_s
            } else {
                rows[6].delay_s
            };
            let want = rows[i].delay_s + (next - rows[i].delay_s) * (tau - i as f64);
            assert!((f.delay_s - want).abs() < 1e-12, "sample {k}, loop = {looped}: {} vs {want}", f.delay_s);
            assert_eq!(f.lost, rows[i].lost, "sample {k}, loop = {looped}");
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_sequence_and_skips_keep_step() {
    let p = Profile {
        jitter: Some(Jitter {
            distribution: JitterDistribution::Paretonormal,
            jitter_s: 0.004,
            correlation: 0.3,
        }),
        loss: Loss::GilbertElliott { p: 0.05, r: 0.3, one_minus_h: 0.9, one_minus_k: 0.001 },
        duplicate: 0.01,
        delay: BaseDelay::Sinusoid { mean_s: 0.05, amplitude_s: 0.02, period_s: 2.0, phase_rad: 0.0 },
        ..base(0.0)
    };
    let run = |p: &Profile| -> Vec<(u64, bool, bool)> {
        let mut m = LinkModel::new(p.clone());
        (0..10_000)
            .map(|k| {
                let f = m.fate(k, k as f64 * 1e-3);
                (f.delay_s.to_bits(), f.lost, f.duplicate)
            })
            .collect()
    };
    assert_eq!(run(&p), run(&p));
    assert_ne!(run(&p), run(&Profile { seed: 8, ..p.clone() }));
    // A sender that skipped 3..=5 (held ticks) sees the same fate for 6 onwards.
    let (mut a, mut b) = (LinkModel::new(p.clone()), LinkModel::new(p));
    let all: Vec<_> = (0..10).map(|k| a.fate(k, 0.1).delay_s).collect();
    for k in [0, 1, 2] {
        b.fate(k, 0.1);
    }
    assert_eq!(b.fate(6, 0.1).delay_s, all[6]);
}

#[test]
fn schedules_and_sinusoids_follow_the_send_time() {
    let sched = BaseDelay::Schedule(vec![(0.0, 0.02), (10.0, 0.42)]);
    assert_eq!(sched.at(-1.0), 0.02);
    assert!((sched.at(5.0) - 0.22).abs() < 1e-12);
    assert_eq!(sched.at(99.0), 0.42);
    let s = BaseDelay::Sinusoid { mean_s: 0.1, amplitude_s: 0.05, period_s: 4.0, phase_rad: 0.0 };
    assert!((s.at(1.0) - 0.15).abs() < 1e-12);
}

#[test]
fn the_library_loads_and_describes_itself() {
    let names = library_names();
    for want in [
        "paper",
        "lan",
        "wan-jitter",
        "wifi-lossy",
        "geo-satellite",
        "congested-ramp",
        "trace-replay",
        "as-is",
    ] {
        assert!(names.iter().any(|n| n == want), "profiles/{want}.toml missing; have {names:?}");
    }
    for n in &names {
        let p = Profile::load(n).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert!(!p.description.is_empty(), "{n} has no description");
    }
    assert_eq!(Profile::load("paper").expect("paper").is_constant(), Some(0.6));
}

#[test]
fn invalid_profiles_are_refused_with_the_field_named() {
    for (text, field) in [
        ("[delay]\nkind = \"constant\"\nms = -5", "delay.ms"),
        ("[jitter]\ndistribution = \"normal\"\njitter_ms = 1\ncorrelation = 1.5", "jitter.correlation"),
        ("[loss]\nmodel = \"bernoulli\"\np = 2", "loss.p"),
        ("[loss]\nmodel = \"gilbert-elliott\"\np = 0.1\nr = -1", "loss.r"),
        ("duplicate = 1.2", "duplicate"),
        ("[delay]\nkind = \"schedule\"\npoints = [[1.0, 5.0], [0.5, 6.0]]", "delay.points[1]"),
        ("[trace]\npath = \"nope.csv\"", "trace.path"),
        ("[jitter]\ndistribution = \"cauchy\"\njitter_ms = 1", "jitter.distribution"),
        ("colour = 3", "colour"),
    ] {
        let err = Profile::from_toml_str(text, "bad", Path::new(".")).expect_err(text).to_string();
        assert!(err.contains(field), "{text}: {err}");
    }
}

#[test]
fn the_built_in_library_is_the_profiles_directory() {
    // Every shipped profile is built into the binary (an installed teleop has
    // no profiles directory), byte for byte, and nothing else is.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../profiles");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .expect("profiles/")
        .flatten()
        .filter_map(|e| e.path().extension().is_some_and(|x| x == "toml").then(|| e.path()))
        .map(|p| p.file_stem().and_then(|s| s.to_str()).expect("utf8").to_string())
        .collect();
    on_disk.sort();
    let built_in: Vec<String> = teleop_common::network::BUILT_IN.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(on_disk, built_in);
    for (name, text) in teleop_common::network::BUILT_IN {
        let file = std::fs::read_to_string(dir.join(format!("{name}.toml"))).expect("profile");
        assert_eq!(&file, text, "{name}: the built-in copy differs from profiles/{name}.toml");
    }
}
