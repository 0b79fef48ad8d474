//! A 30-second soak of the three processes, asserting only what cannot flake:
//! nothing lost or duplicated, every process alive to the end, RSS growth under
//! 1 MiB after warm-up, every histogram populated, the report files present and
//! parseable. Timing percentiles are printed, not asserted.

mod support;

use std::path::Path;
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use support::{Background, instance, run_with_watchdog, teleop};
use teleop_launch::soak::{Baseline, SoakReport};
use teleop_record::soak::SOAK_SCHEMA_VERSION;

/// Reads a `soak.json` as the type `teleop soak` writes.
/// One soak at a time: each is three real-time processes, and two of them on
/// two cores would measure each other (the 30 s soak's on-time fraction fell
/// to 0.988 beside its siblings; alone, beside `stress-ng --cpu 2`, it holds).
static ONE_SOAK_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_soak_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_SOAK_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn read_soak(path: &Path) -> SoakReport {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The plots (SVG and PNG, non-trivial) and `soak.html` linking every one.
fn assert_report_files(out: &Path) {
    let html = std::fs::read_to_string(out.join("soak.html")).expect("soak.html");
    for stem in ["wake_latency", "delay_error", "p99", "misses", "rss"] {
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).expect("svg");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg is not an SVG");
        // Drawn lines, not an empty frame.
        assert!(svg.matches("<polyline").count() >= 2, "{stem}.svg has no series");
        let png = std::fs::read(out.join(format!("{stem}.png"))).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is not a PNG");
        assert!(png.len() > 10_000, "{stem}.png is {} bytes", png.len());
        assert!(
            html.contains(&format!("src=\"{stem}.svg\"")) && html.contains(&format!("href=\"{stem}.png\"")),
            "soak.html does not link {stem}"
        );
    }
}

#[test]
fn a_thirty_second_soak_loses_nothing_and_does_not_grow() {
    let _one = one_soak_at_a_time();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    // The verdict's limit is out of the way here (this test is about what is
    // kept; `a_soak_over_its_limit_fails_with_the_reason` judges).
    c.args([
        "soak",
        "--duration",
        "30s",
        "--max-missed-per-million",
        "1000000",
        "--instance",
        &instance("soak"),
    ]);
    c.arg("--out").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(120));
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    // Off a terminal the progress is a line every 10 s: per side p99, max and
    // misses, the channel's delay error, and lost samples (held ticks are not).
    let progress: Vec<&str> = stderr.lines().filter(|l| l.starts_with("[soak] ")).collect();
    assert!(progress.len() >= 2, "{stderr}");
    for l in &progress {
        assert!(l.contains("master p99") && l.contains("channel error p99"), "{l}");
        assert!(l.ends_with("lost 0"), "{l}");
    }
    let j = read_soak(&out.join("soak.json"));
    assert_eq!(j.schema_version, SOAK_SCHEMA_VERSION);
    let v = j.verdict.as_ref().expect("a verdict");
    assert!(v.pass && v.limit_from == "--max-missed-per-million", "{v:?}");
    assert!(stdout.contains("verdict PASS"), "{stdout}");
    let host = j.host.as_ref().expect("the host");
    assert!(host.cores >= 1 && !host.kernel.is_empty(), "{host:?}");
    // Every tick is judged against the virtual clock, and none used a sample early.
    let t = j.timeliness.as_ref().expect("timeliness");
    for (side, t) in [("master", &t.master), ("slave", &t.slave)] {
        assert_eq!(t.early_ticks, 0, "{side}: {t:?}");
        assert!(t.ticks > 25_000 && t.on_time_fraction >= 0.99, "{side}: {t:?}");
    }
    for (side, s) in j.sides.iter() {
        assert!(s.process.end.ended_in_order, "{side:?} did not end in order");
        assert!(s.ticks > 25_000, "{side:?}: {}", s.ticks);
        for (name, h) in [("wake_latency", &s.wake_latency), ("period", &s.period), ("compute", &s.compute)] {
            assert!(h.quantiles.as_ref().map_or(0, |q| q.count) > 25_000, "{side:?} {name} histogram empty");
            // The histogram read back from its base64 holds the same samples.
            assert_eq!(h.hdr.len(), h.quantiles.as_ref().map_or(0, |q| q.count), "{side:?} {name}");
        }
        let growth = s.process.resources.rss_growth_kib.expect("rss growth");
        assert!(growth < 1024, "{side:?}: RSS grew by {growth} KiB");
        // Zero allocations per tick over 30 000 ticks, timing telemetry included.
        assert_eq!(s.process.end.loop_allocations, Some(0), "{side:?}");
        assert_eq!(s.process.end.dropped_telemetry, Some(0), "{side:?}");
    }
    assert_eq!(j.channel.process.end.loop_allocations, Some(0));
    assert_eq!(j.channel.process.end.dropped_telemetry, Some(0));
    assert!(j.channel.process.end.ended_in_order);
    let growth = j.channel.process.resources.rss_growth_kib.expect("rss growth");
    assert!(growth < 1024, "channel: RSS grew by {growth} KiB");
    for (d, s) in j.directions.iter() {
        assert_eq!((s.lost, s.duplicated), (0, 0), "{d}");
        // Every sample taken in was released, or was due after both sides
        // had ended (at most the delay's worth: the paper's 600 ms).
        assert_eq!(s.samples_in, s.samples_out + s.undelivered_at_end, "{d}");
        assert!(s.undelivered_at_end <= 1000, "{d}: {} undelivered", s.undelivered_at_end);
        assert!(
            s.delay_error.quantiles.as_ref().map_or(0, |q| q.count) > 25_000,
            "{d} delay histogram empty"
        );
        let per: u64 = s.per_interval.iter().map(|i| i.count).sum();
        assert_eq!(per, s.samples_out, "{d}: the interval series misses samples");
    }
    // 30 s in intervals of 3 s: every tick in exactly one interval.
    assert_eq!(j.interval_s, 3.0);
    for (side, s) in j.sides.iter() {
        assert!(s.per_interval.len() >= 10, "{side:?}: {} intervals", s.per_interval.len());
        let ticks: u64 = s.per_interval.iter().map(|i| i.count).sum();
        let missed: u64 = s.per_interval.iter().map(|i| i.missed).sum();
        assert_eq!((ticks, missed), (s.ticks, s.missed_ticks), "{side:?}");
    }
    assert_report_files(&out);

    // `teleop report` rebuilds the same soak.json from the logs (the resource
    // samples are kept from the first one).
    let before = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    std::fs::remove_file(out.join("rss.png")).expect("rm");
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(before, std::fs::read_to_string(out.join("soak.json")).expect("soak.json"));
    assert_report_files(&out);
}

#[test]
fn an_interrupted_soak_still_writes_its_report() {
    let _one = one_soak_at_a_time();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    c.args(["soak", "--duration", "10m", "--instance", &instance("soakint"), "--out"]).arg(&out);
    let mut run = Background::start(c);
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(4));
    kill(Pid::from_raw(run.child.id() as i32), Signal::SIGINT).expect("SIGINT");
    let (status, log, stdout) = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(130), "{log}");
    let j = read_soak(&out.join("soak.json"));
    // It says it stopped early, and how far it ran.
    assert!(
        j.stopped_early && j.ran_s > 2.0 && j.ran_s < 60.0,
        "ran {} s, stopped early {}",
        j.ran_s,
        j.stopped_early
    );
    assert!(stdout.contains("STOPPED EARLY after"), "{stdout}");
    for (side, s) in j.sides.iter() {
        assert!(s.ticks > 2_000, "{side:?}: only {} ticks kept", s.ticks);
        assert!(s.process.end.ended_in_order, "{side:?}");
    }
    assert_report_files(&out);
}

#[test]
fn a_baseline_without_cyclictest_says_how_to_install_it_and_goes_on() {
    let _one = one_soak_at_a_time();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    // No PATH: cyclictest cannot be found whether or not this machine has it.
    // The verdict is not this test's subject (a 2 s soak on a loaded machine
    // may hold ticks past the default limit): the widest limit keeps the exit
    // code about the baseline alone.
    c.env("PATH", "/nonexistent")
        .args(["soak", "--duration", "2s", "--baseline", "--max-missed-per-million", "1000000"])
        .args(["--instance", &instance("nobase"), "--out"])
        .arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_soak(&out.join("soak.json"));
    let Some(Baseline::Skipped { skipped: why }) = j.baseline else { panic!("no skipped baseline") };
    assert!(why.contains("apt-get install rt-tests"), "{why}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("cyclictest not found"));
    assert!(
        std::fs::read_to_string(out.join("soak.html")).expect("html").contains("apt-get install rt-tests")
    );
}

/// A soak whose master is stopped for 150 ms holds ~150 ticks, over 10 000 per
/// million in 5 s: over a limit of 1 000 it fails, exit 1, naming the side and
/// the limit; the stall shows as an episode of the master.
#[test]
fn a_soak_over_its_limit_fails_with_the_reason() {
    let _one = one_soak_at_a_time();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    c.args([
        "soak",
        "--duration",
        "5s",
        "--max-missed-per-million",
        "1000",
        "--instance",
        &instance("verdict"),
    ]);
    c.arg("--out").arg(&out);
    let mut run = Background::start(c);
    run.wait_for_all(&["[launch] start:"], Duration::from_secs(30));
    let master = run.pid_of("master");
    std::thread::sleep(Duration::from_secs(2));
    kill(Pid::from_raw(master), Signal::SIGSTOP).expect("SIGSTOP");
    std::thread::sleep(Duration::from_millis(150));
    kill(Pid::from_raw(master), Signal::SIGCONT).expect("SIGCONT");
    let (status, log, stdout) = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{log}\n{stdout}");
    let j = read_soak(&out.join("soak.json"));
    let v = j.verdict.as_ref().expect("a verdict");
    assert!(!v.pass && v.max_missed_per_million == 1000.0, "{v:?}");
    assert!(v.reasons.iter().any(|r| r.starts_with("master held") && r.contains("1000.0")), "{v:?}");
    assert!(stdout.contains("verdict FAIL: master held"), "{stdout}");
    let longest = j.stalls.episodes.iter().map(|e| e.held.master).max().unwrap_or(0);
    assert!(longest >= 100, "the stop is one episode of ~150 held master ticks: {:?}", j.stalls);
}

#[test]
fn a_limit_that_is_no_rate_is_refused() {
    for bad in ["-1", "NaN", "2000000"] {
        let o = run_with_watchdog(
            {
                let mut c = teleop();
                c.args(["soak", "--duration", "1s", &format!("--max-missed-per-million={bad}")]);
                c
            },
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains("--max-missed-per-million") && err.contains("from 0 to 1000000"),
            "{bad}: {err}"
        );
    }
}
