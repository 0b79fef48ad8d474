//! MCAP recordings (issues 13 and 28): `teleop sim --mcap`, `teleop run
//! --mcap` and `teleop export DIR --mcap FILE` write the live view's topics in
//! Foxglove's schemas (protobuf, schemas embedded), read back here with the
//! `mcap` crate and Foxglove's own decoders: one arm message and one
//! controller message a CSV row, the 3-D transforms of each arm at the CSV's
//! angles, every sample the channel took in with its fate, the events, and
//! log times from tick 0's wall-clock instant. `python/tests/test_foxglove.py`
//! decodes every message with the embedded schemas.

mod support;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use foxglove::Decode;
use foxglove::messages::{FrameTransforms, Log};
use support::{instance, read_summary, run_with_watchdog, teleop};

/// One message: its log time and bytes.
type Message = (u64, Vec<u8>);

/// Topic → (schema name, messages).
fn read_mcap(path: &Path) -> BTreeMap<String, (String, Vec<Message>)> {
    let bytes = std::fs::read(path).expect("mcap file");
    let mut out: BTreeMap<String, (String, Vec<Message>)> = BTreeMap::new();
    let mut last_time = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
        assert_eq!(m.channel.message_encoding, "protobuf");
        assert!(!schema.data.is_empty(), "{}: the schema is embedded", m.channel.topic);
        // Messages of a topic come in time order.
        let t = last_time.entry(m.channel.topic.clone()).or_insert(0u64);
        assert!(m.log_time >= *t, "{}: time went back", m.channel.topic);
        assert_eq!(m.log_time, m.publish_time);
        *t = m.log_time;
        out.entry(m.channel.topic.clone())
            .or_insert_with(|| (schema.name.clone(), vec![]))
            .1
            .push((m.log_time, m.data.to_vec()));
    }
    out
}

/// Composes a chain of transforms (parent first) to the last child's origin.
fn compose(chain: &[&foxglove::messages::FrameTransform]) -> [f64; 3] {
    let mut p = [0.0; 3];
    for f in chain.iter().rev() {
        let q = f.rotation.as_ref().expect("rotation");
        let (u, w) = ([q.x, q.y, q.z], q.w);
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let t1 = cross(u, p);
        let t2 = cross(u, t1);
        let r = [0, 1, 2].map(|i| p[i] + 2.0 * w * t1[i] + 2.0 * t2[i]);
        let t = f.translation.as_ref().expect("translation");
        p = [t.x + r[0], t.y + r[1], t.z + r[2]];
    }
    p
}

/// Every CSV row of both sides is an arm message and a controller message at
/// tick 0's instant plus its `t_s`, and a transform of its arm whose tool is
/// where MODEL §1's kinematics put it at the row's angles.
fn assert_ticks_match_csv(topics: &BTreeMap<String, (String, Vec<Message>)>, dir: &Path) {
    let summary = read_summary(&dir.join("summary.json"));
    let start = summary.started_unix_ns.expect("summary.json keeps tick 0's wall-clock instant");
    // Not 1970: within a day of now.
    let now =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).expect("clock").as_nanos() as u64;
    assert!(now.abs_diff(start) < 86_400 * 1_000_000_000, "started_unix_ns {start}, now {now}");
    let tf: Vec<FrameTransforms> = topics["/tf"]
        .1
        .iter()
        .map(|(_, b)| FrameTransforms::decode(b.as_slice()).expect("FrameTransforms"))
        .collect();
    for side in ["master", "slave"] {
        let (schema, msgs) = &topics[&format!("/{side}/arm")];
        assert_eq!(schema, "armstate.ArmState");
        let (cschema, controller) = &topics[&format!("/{side}/controller")];
        assert_eq!(cschema, "controllerstate.ControllerState");
        let (rows, _) = support::csv_table(&dir.join(format!("{side}.csv")));
        assert_eq!(msgs.len(), rows.len(), "{side}: one arm message a CSV row");
        assert_eq!(controller.len(), rows.len(), "{side}: one controller message a CSV row");
        for ((t, _), row) in msgs.iter().zip(&rows) {
            assert_eq!(*t, start + (row[0] * 1e9).round() as u64, "{side}: log time of t = {}", row[0]);
        }
        // The side's own arm: one chain a row, world → base → link1 → link2 → tool.
        let own: Vec<&FrameTransforms> = tf
            .iter()
            .filter(|m| m.transforms.first().is_some_and(|f| f.child_frame_id == format!("{side}/base")))
            .collect();
        assert_eq!(own.len(), rows.len(), "{side}: one transform a CSV row");
        for (m, row) in own.iter().zip(&rows).step_by(97) {
            let names: Vec<(&str, &str)> = m
                .transforms
                .iter()
                .map(|f| (f.parent_frame_id.as_str(), f.child_frame_id.as_str()))
                .collect();
            let b = format!("{side}/base");
            let (l1, l2, tool) = (format!("{side}/link1"), format!("{side}/link2"), format!("{side}/tool"));
            assert_eq!(names, vec![("world", b.as_str()), (&b, &l1), (&l1, &l2), (&l2, &tool)]);
            let p = compose(&m.transforms.iter().collect::<Vec<_>>());
            let (q1, q2) = (row[1], row[2]);
            let y = if side == "master" { -1.0 } else { 1.0 };
            let want = [q1.cos() + 0.8 * (q1 + q2).cos(), y, q1.sin() + 0.8 * (q1 + q2).sin()];
            for i in 0..3 {
                assert!((p[i] - want[i]).abs() < 1e-9, "{side} t {}: tool {p:?}, want {want:?}", row[0]);
            }
        }
        // The remote arm as the side has it.
        assert!(
            tf.iter().any(|m| m.transforms.iter().any(|f| f.child_frame_id == format!("{side}/remote/tool"))),
            "{side}: the remote arm"
        );
    }
}

fn events(topics: &BTreeMap<String, (String, Vec<Message>)>) -> Vec<Log> {
    let (schema, msgs) = &topics["/events"];
    assert_eq!(schema, "foxglove.Log");
    msgs.iter().map(|(_, b)| Log::decode(b.as_slice()).expect("Log")).collect()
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
    assert!(!topics.contains_key("/m2s/delay"));
    let events = events(&topics);
    let profiles = events.iter().filter(|e| e.message.starts_with("profile: ")).count();
    assert_eq!(profiles, 2, "one segment per direction: {events:?}");
    assert_eq!(events.last().map(|e| e.message.as_str()), Some("outcome: completed"));
    assert!(events.iter().any(|e| e.message.contains("wifi-lossy")));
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
    assert!(String::from_utf8_lossy(&o.stdout).contains("/master/arm"));
    let topics = read_mcap(&file);
    assert_eq!(beside, topics);
    assert_ticks_match_csv(&topics, &out);
    let summary = read_summary(&out.join("summary.json"));
    let channel = summary.channel.as_ref().expect("channel");
    for (dir, stats) in channel.iter() {
        let (schema, msgs) = &topics[&format!("/{}/delay", dir.name())];
        assert_eq!(schema, "delaysample.DelaySample");
        // Each message's fate is its own string field; count by its bytes.
        let count = |fate: &str| msgs.iter().filter(|(_, b)| contains(b, fate.as_bytes())).count() as u64;
        assert_eq!(count("released"), stats.samples_out, "{dir}");
        assert_eq!(count("lost_by_profile"), stats.lost_by_profile, "{dir}");
        assert!(stats.lost_by_profile > 0, "wifi-lossy loses samples");
        assert_eq!(
            msgs.len() as u64,
            stats.samples_out + stats.lost_by_profile + stats.dropped_by_drill,
            "{dir}"
        );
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

fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}
