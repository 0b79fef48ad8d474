//! MCAP recordings (issue 13): `teleop sim --mcap`, `teleop run --mcap` and
//! `teleop export DIR --mcap FILE`, read back with the `mcap` crate: every CSV
//! row is a tick message with the same values, every sample the channel took
//! in is a channel message with its fate and delay, the events are there, and
//! each topic has its JSON schema.

mod support;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use support::{instance, read_summary, run_with_watchdog, teleop};

/// Topic → (schema name, messages as JSON).
fn read_mcap(path: &Path) -> BTreeMap<String, (String, Vec<serde_json::Value>)> {
    let bytes = std::fs::read(path).expect("mcap file");
    let mut out: BTreeMap<String, (String, Vec<serde_json::Value>)> = BTreeMap::new();
    let mut last_time = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let schema_json: serde_json::Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        assert_eq!(schema_json["title"], schema.name.as_str());
        // Messages of a topic come in time order.
        let t = last_time.entry(m.channel.topic.clone()).or_insert(0u64);
        assert!(m.log_time >= *t, "{}: time went back", m.channel.topic);
        *t = m.log_time;
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        out.entry(m.channel.topic.clone()).or_insert_with(|| (schema.name.clone(), vec![])).1.push(v);
    }
    out
}

fn assert_ticks_match_csv(topics: &BTreeMap<String, (String, Vec<serde_json::Value>)>, dir: &Path) {
    for side in ["master", "slave"] {
        let (schema, msgs) = &topics[&format!("/{side}/tick")];
        assert_eq!(schema, "teleop.Tick");
        let (rows, states) = support::csv_table(&dir.join(format!("{side}.csv")));
        assert_eq!(msgs.len(), rows.len(), "{side}: one message a CSV row");
        for (i, (m, row)) in msgs.iter().zip(&rows).enumerate().step_by(97) {
            assert_eq!(m["t_s"].as_f64(), Some(row[0]), "{side} row {i}");
            assert_eq!(m["q"][0].as_f64(), Some(row[1]));
            assert_eq!(m["q"][1].as_f64(), Some(row[2]));
            assert_eq!(m["tau"][1].as_f64(), Some(row[8]));
            assert_eq!(m["theta"].as_array().map(Vec::len), Some(5), "five fuzzy rules");
            assert_eq!(m["state"].as_str(), Some(states[i].as_str()));
        }
    }
}

#[test]
fn sim_mcap_holds_every_tick_and_the_events() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("sim");
    let mut c = teleop();
    c.args(["sim", "--no-plots", "--mcap", "--profile", "wifi-lossy", "--out"]).arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let topics = read_mcap(&out.join("recording.mcap"));
    assert_ticks_match_csv(&topics, &out);
    // The simulator has no channel process: no channel topics.
    assert!(!topics.contains_key("/channel/m2s"));
    let (schema, events) = &topics["/events"];
    assert_eq!(schema, "teleop.Event");
    let kinds: Vec<&str> = events.iter().filter_map(|e| e["kind"].as_str()).collect();
    assert_eq!(kinds.iter().filter(|k| **k == "profile").count(), 2, "one segment per direction: {kinds:?}");
    assert_eq!(kinds.last(), Some(&"outcome"));
    assert!(events.iter().any(|e| e["detail"].as_str().is_some_and(|d| d.contains("wifi-lossy"))));
}

#[test]
fn export_of_a_run_holds_every_channel_sample_with_its_fate() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("short.toml");
    std::fs::write(&sc, "name = \"short\"\nduration_s = 2.0\n").expect("scenario");
    let out = tmp.path().join("run");
    let mut c = teleop();
    c.arg("run").arg(&sc).args(["--clock", "virtual", "--profile", "wifi-lossy", "--no-plots", "--mcap"]);
    c.arg("--instance").arg(instance("mcap")).arg("--out").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let beside = read_mcap(&out.join("recording.mcap"));
    // teleop export writes the same recording.
    let file = tmp.path().join("again.mcap");
    let mut c = teleop();
    c.arg("export").arg(&out).arg("--mcap").arg(&file);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("/master/tick"));
    let topics = read_mcap(&file);
    assert_eq!(beside, topics);
    assert_ticks_match_csv(&topics, &out);
    let summary = read_summary(&out.join("summary.json"));
    let channel = summary.channel.as_ref().expect("channel");
    for (dir, stats) in channel.iter() {
        let (schema, msgs) = &topics[&format!("/channel/{}", dir.name())];
        assert_eq!(schema, "teleop.ChannelSample");
        let count = |fate: &str| msgs.iter().filter(|m| m["fate"] == fate).count() as u64;
        assert_eq!(count("released"), stats.samples_out, "{dir}");
        assert_eq!(count("lost_by_profile"), stats.lost_by_profile, "{dir}");
        assert!(stats.lost_by_profile > 0, "wifi-lossy loses samples");
        assert_eq!(
            msgs.len() as u64,
            stats.samples_out + stats.lost_by_profile + stats.dropped_by_drill,
            "{dir}"
        );
        for m in msgs.iter().filter(|m| m["fate"] == "released") {
            let d = m["delay_ms"].as_f64().expect("delay");
            assert!(d > 0.0 && d < 2000.0, "{dir}: delay {d}");
        }
    }
    // A directory with several runs is refused with the way out.
    let all = tmp.path().join("all");
    let mut c = teleop();
    c.args(["sim", "--no-plots", "--controller", "all", "--mcap", "--out"]).arg(&all);
    assert!(run_with_watchdog(c, Duration::from_secs(60)).status.success());
    // --mcap on --controller all: a recording in each run's directory.
    for kind in ["nftsm", "ntsm", "ftsm", "pd", "pdd", "dff"] {
        let topics = read_mcap(&all.join(kind).join("recording.mcap"));
        assert_ticks_match_csv(&topics, &all.join(kind));
    }
    let mut c = teleop();
    c.arg("export").arg(&all).arg("--mcap").arg(tmp.path().join("x.mcap"));
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("holds several runs") && err.contains("nftsm"), "{err}");
}
