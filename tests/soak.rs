//! A 30-second soak of the three processes, asserting only what cannot flake:
//! nothing lost or duplicated, every process alive to the end, RSS growth under
//! 1 MiB after warm-up, every histogram populated, the report parseable. Timing
//! percentiles are printed, not asserted.

mod support;

use std::time::Duration;

use support::{instance, read_json, run_with_watchdog, teleop};

#[test]
fn a_thirty_second_soak_loses_nothing_and_does_not_grow() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("soak");
    let mut c = teleop();
    c.args(["soak", "--duration", "30s", "--instance", &instance("soak"), "--out"]).arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(120));
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("{stdout}");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
    }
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
    }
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
}
