//! A 30-second soak of the three processes, asserting only what cannot flake:
//! nothing lost or duplicated, every process alive to the end, RSS growth under
//! 1 MiB after warm-up, every histogram populated, the report files present and
//! parseable. Timing percentiles are printed, not asserted.

mod support;

use std::path::Path;
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use support::{Background, instance, read_json, run_with_watchdog, teleop};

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
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    c.args(["soak", "--duration", "30s", "--instance", &instance("soak"), "--out"]).arg(&out);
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
    let j = read_json(&out.join("soak.json"));
    for side in ["master", "slave"] {
        let s = &j["sides"][side];
        assert!(s["ended_in_order"].as_bool().expect("bool"), "{side} did not end in order");
        assert!(s["ticks"].as_u64().expect("ticks") > 25_000, "{side}: {}", s["ticks"]);
        for h in ["wake_latency", "period", "compute"] {
            assert!(s[h]["quantiles"]["count"].as_u64().unwrap_or(0) > 25_000, "{side} {h} histogram empty");
            assert!(s[h]["hdr_v2_deflate_base64"].as_str().is_some_and(|b| b.len() > 10), "{side} {h}");
        }
        let growth = s["resources"]["rss_growth_kib"].as_i64().expect("rss growth");
        assert!(growth < 1024, "{side}: RSS grew by {growth} KiB");
        // Zero allocations per tick over 30 000 ticks, timing telemetry included.
        assert_eq!(s["loop_allocations"], 0, "{side}");
        assert_eq!(s["dropped_telemetry"], 0, "{side}");
    }
    assert_eq!(j["channel"]["loop_allocations"], 0);
    assert_eq!(j["channel"]["dropped_telemetry"], 0);
    assert!(j["channel"]["ended_in_order"].as_bool().expect("bool"));
    let growth = j["channel"]["resources"]["rss_growth_kib"].as_i64().expect("rss growth");
    assert!(growth < 1024, "channel: RSS grew by {growth} KiB");
    for d in ["m2s", "s2m"] {
        let s = &j["directions"][d];
        assert_eq!(s["lost"], 0, "{d}: {s}");
        assert_eq!(s["duplicated"], 0, "{d}: {s}");
        assert_eq!(s["samples_in"], s["samples_out"], "{d}: {s}");
        assert!(
            s["delay_error"]["quantiles"]["count"].as_u64().unwrap_or(0) > 25_000,
            "{d} delay histogram empty"
        );
        let per: u64 = s["per_interval"]
            .as_array()
            .expect("series")
            .iter()
            .map(|i| i["count"].as_u64().expect("count"))
            .sum();
        assert_eq!(Some(per), s["samples_out"].as_u64(), "{d}: the interval series misses samples");
    }
    // 30 s in intervals of 3 s: every tick in exactly one interval.
    assert_eq!(j["interval_s"], 3.0);
    for side in ["master", "slave"] {
        let s = &j["sides"][side];
        let per = s["per_interval"].as_array().expect("series");
        assert!(per.len() >= 10, "{side}: {} intervals", per.len());
        let ticks: u64 = per.iter().map(|i| i["count"].as_u64().expect("count")).sum();
        let missed: u64 = per.iter().map(|i| i["missed"].as_u64().expect("missed")).sum();
        assert_eq!(Some(ticks), s["ticks"].as_u64(), "{side}");
        assert_eq!(Some(missed), s["missed_ticks"].as_u64(), "{side}");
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
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    c.args(["soak", "--duration", "10m", "--instance", &instance("soakint"), "--out"]).arg(&out);
    let mut run = Background::start(c);
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(4));
    kill(Pid::from_raw(run.child.id() as i32), Signal::SIGINT).expect("SIGINT");
    let (status, log, _) = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(130), "{log}");
    let j = read_json(&out.join("soak.json"));
    for side in ["master", "slave"] {
        let ticks = j["sides"][side]["ticks"].as_u64().expect("ticks");
        assert!(ticks > 2_000, "{side}: only {ticks} ticks kept");
        assert!(j["sides"][side]["ended_in_order"].as_bool().expect("bool"), "{side}");
    }
    assert_report_files(&out);
}

#[test]
fn a_baseline_without_cyclictest_says_how_to_install_it_and_goes_on() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    // No PATH: cyclictest cannot be found whether or not this machine has it.
    c.env("PATH", "/nonexistent")
        .args(["soak", "--duration", "2s", "--baseline", "--instance", &instance("nobase"), "--out"])
        .arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_json(&out.join("soak.json"));
    let why = j["baseline"]["skipped"].as_str().expect("skipped");
    assert!(why.contains("apt-get install rt-tests"), "{why}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("cyclictest not found"));
    assert!(
        std::fs::read_to_string(out.join("soak.html")).expect("html").contains("apt-get install rt-tests")
    );
}
