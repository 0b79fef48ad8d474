//! A run across two hosts (issue 14) on one machine with real networking:
//! Linux network namespaces joined by a Linux bridge (addresses of the
//! test's own, inside the namespaces only; made and removed by the test), the
//! master host in one, the slave host in another, over Zenoh on that
//! network, with mutual TLS (QUIC) unless a test asks for `--insecure`; a
//! third namespace on the same bridge plays a host that must get nothing
//! through (issue 30).
//!
//! Needs root (CI runs as root). Without it the tests fail and say why; set
//! `TELEOP_SKIP_NETNS=1` to skip them knowingly.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

use support::{Background, csv_table, read_summary, teleop};
use teleop_record::summary::{RunOutcome, Summary};

static REALTIME: Mutex<()> = Mutex::new(());

/// The master host's, the slave host's and the third host's addresses.
const MASTER_ADDR: &str = "10.201.14.1";
const SLAVE_ADDR: &str = "10.201.14.2";
const THIRD_ADDR: &str = "10.201.14.3";

/// Three namespaces (master host, slave host, a third host) and a fourth
/// holding the bridge between them; removed on drop.
struct Hosts {
    master_ns: String,
    slave_ns: String,
    third_ns: String,
    switch_ns: String,
    master_if: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip").args(args).output().map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
    }
}

impl Hosts {
    /// Makes the namespaces, or `None` when skipping was asked for.
    fn make(tag: &str) -> Option<Self> {
        let id = format!("{}{tag}", std::process::id() % 100_000);
        let h = Self {
            master_ns: format!("teleop-m{id}"),
            slave_ns: format!("teleop-s{id}"),
            third_ns: format!("teleop-x{id}"),
            switch_ns: format!("teleop-b{id}"),
            master_if: format!("tm{id}"),
        };
        let made = (|| {
            ip(&["netns", "add", &h.switch_ns])?;
            let br = format!("br{id}");
            ip(&["-n", &h.switch_ns, "link", "add", &br, "type", "bridge"])?;
            ip(&["-n", &h.switch_ns, "link", "set", &br, "up"])?;
            for (ns, letter, addr) in [
                (&h.master_ns, "m", MASTER_ADDR),
                (&h.slave_ns, "s", SLAVE_ADDR),
                (&h.third_ns, "x", THIRD_ADDR),
            ] {
                let (dev, port) = (format!("t{letter}{id}"), format!("p{letter}{id}"));
                ip(&["netns", "add", ns])?;
                ip(&["link", "add", &dev, "type", "veth", "peer", "name", &port])?;
                ip(&["link", "set", &dev, "netns", ns])?;
                ip(&["link", "set", &port, "netns", &h.switch_ns])?;
                ip(&["-n", &h.switch_ns, "link", "set", &port, "master", &br])?;
                ip(&["-n", &h.switch_ns, "link", "set", &port, "up"])?;
                ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", &dev])?;
                ip(&["-n", ns, "link", "set", &dev, "up"])?;
                ip(&["-n", ns, "link", "set", "lo", "up"])?;
            }
            Ok::<(), String>(())
        })();
        match made {
            Ok(()) => Some(h),
            Err(e) if std::env::var_os("TELEOP_SKIP_NETNS").is_some() => {
                eprintln!("SKIPPED (TELEOP_SKIP_NETNS set): cannot make network namespaces: {e}");
                drop(h);
                None
            }
            Err(e) => panic!(
                "cannot make the network namespaces this test needs ({e}); it needs root and iproute2 \
                 (CI runs as root); set TELEOP_SKIP_NETNS=1 to skip it knowingly"
            ),
        }
    }

    /// A program inside one namespace.
    fn exec_in(&self, ns: &str, program: &Path, args: &[String]) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(program).args(args);
        c
    }

    /// `teleop` inside one namespace.
    fn teleop_in(&self, ns: &str, args: &[String]) -> Command {
        self.exec_in(ns, Path::new(env!("CARGO_BIN_EXE_teleop")), args)
    }

    /// The veth of the master host down or up.
    fn link(&self, up: bool) {
        ip(&["-n", &self.master_ns, "link", "set", &self.master_if, if up { "up" } else { "down" }])
            .expect("veth");
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth ends in it, and so the pairs.
        for ns in [&self.master_ns, &self.slave_ns, &self.third_ns, &self.switch_ns] {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

/// How the two hosts secure their link.
#[derive(Clone)]
enum Security {
    /// Mutual TLS with the keys of this directory (`teleop keys init`), over
    /// Zenoh's link of this scheme (`tls`: TCP, `quic`: QUIC).
    Keys(PathBuf, &'static str),
    /// `--insecure`: plain TCP.
    Insecure,
}

/// `teleop keys init DIR --link LINK`.
fn keys_init(dir: &Path, link: &str) {
    let o = support::run_with_watchdog(
        {
            let mut c = teleop();
            c.args(["keys", "init"]).arg(dir).args(["--link", link, "--days", "2"]);
            c
        },
        Duration::from_secs(30),
    );
    assert!(o.status.success(), "keys init: {}", String::from_utf8_lossy(&o.stderr));
}

/// The link name of a test (as `across` names it).
fn link_of(tag: &str) -> String {
    format!("l{}{tag}", std::process::id())
}

/// A fresh link's keys for test `tag`, over `tls/` (the default).
fn fresh_keys(tag: &str) -> Security {
    fresh_keys_over(tag, "tls")
}

/// A fresh link's keys for test `tag`, over Zenoh's `scheme` link.
fn fresh_keys_over(tag: &str, scheme: &'static str) -> Security {
    let dir = tempfile::tempdir().expect("tmp").keep().join("keys");
    keys_init(&dir, &link_of(tag));
    Security::Keys(dir, scheme)
}

struct Pair {
    master: (Option<i32>, String, PathBuf),
    slave: (Option<i32>, String, PathBuf),
}

/// Runs the master host and the slave host of `scenario`; `act` gets the
/// master host's run once tick 0 is near. The master host listens; the slave
/// host connects to it and listens too (so that the third host can try it).
fn across(
    hosts: &Hosts,
    tag: &str,
    security: &Security,
    scenario: &[&str],
    act: impl FnOnce(&mut Background),
) -> Pair {
    let tmp = tempfile::tempdir().expect("tmp").keep();
    let (dm, ds) = (tmp.join("master-host"), tmp.join("slave-host"));
    let link = link_of(tag);
    let (scheme, how): (&str, Vec<String>) = match security {
        Security::Keys(dir, scheme) => (*scheme, vec!["--keys".into(), dir.to_str().expect("utf8").into()]),
        Security::Insecure => ("tcp", vec!["--insecure".into()]),
    };
    let common = |role: &str, out: &Path| -> Vec<String> {
        let mut v: Vec<String> = vec!["run".into()];
        v.extend(scenario.iter().map(|s| s.to_string()));
        v.extend(
            [
                "--role",
                role,
                "--link",
                &link,
                "--instance",
                &format!("{link}{}", &role[..1]),
                "--quiet",
                "--no-plots",
            ]
            .map(String::from),
        );
        v.extend(how.iter().cloned());
        v.extend(["--out".into(), out.to_str().expect("utf8").into(), "--wait-s".into(), "60".into()]);
        v
    };
    let mut margs = common("master", &dm);
    margs.extend(["--listen".into(), format!("{scheme}/{MASTER_ADDR}:7447")]);
    let mut sargs = common("slave", &ds);
    sargs.extend(["--connect".into(), format!("{scheme}/{MASTER_ADDR}:7447")]);
    sargs.extend(["--listen".into(), format!("{scheme}/{SLAVE_ADDR}:7447")]);
    let mut m = Background::start(hosts.teleop_in(&hosts.master_ns, &margs));
    let s = Background::start(hosts.teleop_in(&hosts.slave_ns, &sargs));
    let started = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        m.wait_for_line("[launch] start: tick 0", Duration::from_secs(60));
    }));
    if started.is_err() {
        // Show the slave host's side of it too (this panics with its stderr).
        let _ = s.wait(Duration::from_millis(100));
        panic!("the run did not start");
    }
    act(&mut m);
    let (ms, me, _) = m.wait(Duration::from_secs(120));
    let (ss, se, _) = s.wait(Duration::from_secs(120));
    Pair { master: (ms.code(), me, dm), slave: (ss.code(), se, ds) }
}

/// The third host's poison samples' first sequence number (beyond the run's
/// 6000 ticks).
const POISON_SEQ: u64 = 1_000_000;

/// The variable that makes this test binary the third host's program.
const THIRD_HOST_ENV: &str = "TELEOP_THIRD_HOST";

/// Not a test of its own: the third host's program, which the paper test
/// runs as this test binary again inside the third namespace, with
/// [`THIRD_HOST_ENV`] saying whom to try with which keys (without it, it
/// returns at once). It opens a Zenoh session as the hosts do, and if one
/// opens: subscribes to both sample streams, puts poison samples on
/// `data/m2s` (the slave arm would follow them), puts both stops, asks for
/// the files; then prints what it got as `THIRD HOST {json}`.
#[test]
fn third_host_program() {
    use zenoh::Wait;
    let Ok(spec) = std::env::var(THIRD_HOST_ENV) else { return };
    let v: serde_json::Value = serde_json::from_str(&spec).expect("spec");
    let s = |k: &str| v[k].as_str().map(String::from);
    let link = s("link").expect("link");
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, val: String| c.insert_json5(k, &val).unwrap_or_else(|e| panic!("{k}: {e}"));
    set("mode", "\"peer\"".into());
    set("scouting/multicast/enabled", "false".into());
    set("connect/endpoints", serde_json::json!([s("endpoint").expect("endpoint")]).to_string());
    set("connect/timeout_ms", "5000".into());
    set("connect/exit_on_failure", "true".into());
    // The hosts' transport, so that only the keys can be what is refused.
    set("transport/unicast/lowlatency", "true".into());
    set("transport/unicast/qos/enabled", "false".into());
    let tls = match (s("cert"), s("key")) {
        (Some(cert), Some(key)) => serde_json::json!({
            "root_ca_certificate": s("ca"), "enable_mtls": true, "verify_name_on_connect": false,
            "connect_certificate": cert, "connect_private_key": key,
        }),
        _ => {
            serde_json::json!({ "root_ca_certificate": s("ca"), "enable_mtls": false, "verify_name_on_connect": false })
        }
    };
    set("transport/link/tls", tls.to_string());
    let session = match zenoh::open(c).wait() {
        Ok(session) => session,
        Err(e) => {
            println!("THIRD HOST {}", serde_json::json!({ "opened": false, "error": e.to_string() }));
            return;
        }
    };
    let received = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let counter = std::sync::Arc::clone(&received);
    let _sub = session
        .declare_subscriber(format!("teleop/{link}/data/*"))
        .callback(move |sample| {
            // Zenoh hands a peer its own puts too: those are not the run's.
            let own = matches!(
                teleop_bridge::message::DataMessage::decode(&sample.payload().to_bytes()),
                Ok(teleop_bridge::message::DataMessage::Sample(w)) if w.seq >= POISON_SEQ
            );
            if !own {
                counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        })
        .wait()
        .expect("subscriber");
    let mut buf = [0u8; teleop_bridge::message::SAMPLE_BYTES];
    for seq in 0..200u64 {
        let w =
            teleop_runtime::wire::WireSample { seq: POISON_SEQ + seq, q: [2.5, -2.5], ..Default::default() };
        let n = teleop_bridge::message::DataMessage::Sample(w).encode(&mut buf);
        let _ = session.put(format!("teleop/{link}/data/m2s"), buf[..n].to_vec()).wait();
        std::thread::sleep(Duration::from_millis(5));
    }
    for role in ["master", "slave"] {
        let _ = session.put(format!("teleop/{link}/stop/{role}"), vec![1u8]).wait();
    }
    let replies =
        session.get(format!("teleop/{link}/files")).timeout(Duration::from_secs(2)).wait().expect("get");
    let mut files_replies = 0u64;
    while replies.recv().is_ok() {
        files_replies += 1;
    }
    std::thread::sleep(Duration::from_millis(500));
    let received = received.load(std::sync::atomic::Ordering::Relaxed);
    println!(
        "THIRD HOST {}",
        serde_json::json!({ "opened": true, "received": received, "files_replies": files_replies })
    );
}

/// A scenario `name` of `duration_s` with 0.1 s each way, written into `dir`.
fn short_scenario(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!("name = \"{name}\"\nduration_s = {duration_s:?}\n[network]\ntm_s = 0.1\nts_s = 0.1\n");
    std::fs::write(&path, text).expect("scenario");
    path
}

/// `q1, q2` of a CSV by tick.
fn positions(path: &Path) -> Vec<[f64; 2]> {
    csv_table(path).0.iter().map(|r| [r[1], r[2]]).collect()
}

fn max_abs_dq(a: &Path, b: &Path) -> f64 {
    let (a, b) = (positions(a), positions(b));
    assert_eq!(a.len(), b.len(), "{} and {}: rows", a.len(), b.len());
    a.iter().zip(&b).flat_map(|(x, y)| [(x[0] - y[0]).abs(), (x[1] - y[1]).abs()]).fold(0.0, f64::max)
}

fn merged(p: &Pair) -> Summary {
    let (code, err, dir) = &p.master;
    assert!(dir.join("summary.json").exists(), "no merged summary.json:\n{err}");
    let s = read_summary(&dir.join("summary.json"));
    // Each test asserts the exit code it expects; here only that there is one
    // (the master host's launcher ended, not killed by a signal).
    assert!(code.is_some(), "the master host's teleop was killed by a signal:\n{err}");
    s
}

#[test]
fn the_paper_scenario_across_two_namespaces_tracks_as_on_one_host() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(hosts) = Hosts::make("p") else { return };
    // The same scenario on one host, for comparison. Both runs with a link
    // timeout of 300 ms: what is compared is the tracking under the enforced
    // delay, and a stall of the shared 2-core machine long enough for the
    // default 50 ms watchdog (a CI run: 60 ms, both sides of one run braked
    // for 0.12 s, max |dq| 0.069 rad) would compare a braked run with a free
    // one. The watchdog across hosts is the veth test's.
    let timeout = ["--link-timeout-ms", "300"];
    let tmp = tempfile::tempdir().expect("tmp");
    let same = tmp.path().join("same-host");
    let o = support::run_with_watchdog(
        {
            let mut c = teleop();
            c.args(["run", "--instance", &support::instance("same"), "--quiet", "--no-plots", "--out"])
                .arg(&same)
                .args(timeout);
            c
        },
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The third host's keys: another CA's (a `keys init` of its own for the
    // same link name), and the link's own, whose certificates name a role
    // that is not the one the host it tries expects.
    let keys = fresh_keys("p");
    let Security::Keys(link_keys, scheme) = &keys else { unreachable!() };
    let other_ca = tmp.path().join("other-ca");
    keys_init(&other_ca, &link_of("p"));
    let ca = link_keys.join("ca.pem");
    let attempts = [
        // (what, the host tried, its certificate and key)
        ("no certificate", MASTER_ADDR, None),
        (
            "another CA's certificate",
            SLAVE_ADDR,
            Some((other_ca.join("slave.pem"), other_ca.join("slave.key"))),
        ),
        (
            "the master's certificate at the master host",
            MASTER_ADDR,
            Some((link_keys.join("master.pem"), link_keys.join("master.key"))),
        ),
        (
            "the slave's certificate at the slave host",
            SLAVE_ADDR,
            Some((link_keys.join("slave.pem"), link_keys.join("slave.key"))),
        ),
    ];
    let mut reports = Vec::new();
    let p = across(&hosts, "p", &keys, &timeout, |_| {
        // All four at once, during the run.
        let running: Vec<_> = attempts
            .iter()
            .map(|(what, addr, cert)| {
                let spec = serde_json::json!({
                    "endpoint": format!("{scheme}/{addr}:7447"),
                    "link": link_of("p"),
                    "ca": ca,
                    "cert": cert.as_ref().map(|c| &c.0),
                    "key": cert.as_ref().map(|c| &c.1),
                });
                let exe = std::env::current_exe().expect("this test binary");
                let mut c = hosts.exec_in(
                    &hosts.third_ns,
                    &exe,
                    &["third_host_program", "--exact", "--nocapture", "--test-threads", "1"]
                        .map(String::from),
                );
                c.env(THIRD_HOST_ENV, spec.to_string());
                (*what, Background::start(c))
            })
            .collect();
        for (what, b) in running {
            let (status, err, out) = b.wait(Duration::from_secs(60));
            let line = out.lines().find_map(|l| l.split_once("THIRD HOST ").map(|(_, r)| r));
            let line = line.unwrap_or_else(|| panic!("{what}: no report ({status}):\n{out}\n{err}"));
            reports.push((what, serde_json::from_str::<serde_json::Value>(line).expect("its report")));
        }
    });
    assert_eq!(p.master.0, Some(0), "master host:\n{}", p.master.1);
    assert_eq!(p.slave.0, Some(0), "slave host:\n{}", p.slave.1);
    let s = merged(&p);
    assert_eq!(s.outcome, RunOutcome::Completed, "{:?}", s.faults);
    // Each attempt of the third host refused: without a certificate of the
    // link's CA no session opens; with one of the wrong role, a session opens
    // and gets nothing through either way (no sample read, no file, and its
    // poison samples, stops and questions reach nobody: the figures below).
    for (what, r) in &reports {
        println!("third host, {what}: {r}");
        if what.contains("certificate at") {
            assert_eq!(r["opened"], true, "{what}: {r}");
            assert_eq!(
                (r["received"].as_u64(), r["files_replies"].as_u64()),
                (Some(0), Some(0)),
                "{what}: {r}"
            );
        } else {
            assert_eq!(r["opened"], false, "{what}: {r}");
        }
    }
    let refused = |b: &Option<teleop_record::hosts::BridgeReport>| {
        b.as_ref().and_then(|b| b.refused.clone()).expect("bridge and its refusals")
    };
    let bridges = &s.hosts.as_ref().expect("hosts").bridges;
    let (rm, rs) = (refused(&bridges.master), refused(&bridges.slave));
    assert!(rm.tls_handshakes >= 1 && rm.no_role >= 1, "master host refused {rm:?}");
    assert!(rs.tls_handshakes >= 1 && rs.no_role >= 1, "slave host refused {rs:?}");
    assert!(p.master.1.contains("peer refused:") && p.slave.1.contains("peer refused:"), "{}", p.master.1);
    assert!(
        matches!(
            bridges.master.as_ref().and_then(|b| b.security.clone()),
            Some(teleop_record::hosts::LinkSecurity::MutualTls { .. })
        ),
        "{:?}",
        bridges.master
    );
    let (dm, ds) = (&p.master.2, &p.slave.2);
    // Each host wrote its own side; the master host the merged run.
    assert!(ds.join("slave.csv").exists() && !ds.join("master.csv").exists());
    // The slave host's directory of another run is refused by `teleop merge`
    // (a copy of this one under another run id), and nothing is copied.
    let other = tmp.path().join("other-slave");
    std::fs::create_dir_all(&other).expect("mkdir");
    for e in std::fs::read_dir(ds).expect("slave dir").flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), other.join(e.file_name())).expect("copy");
        }
    }
    let config = std::fs::read_to_string(other.join("process.json")).expect("process.json");
    let mut j: serde_json::Value = serde_json::from_str(&config).expect("json");
    j["run_id"] = serde_json::Value::String("20000101T000000Z-00000000".into());
    std::fs::write(other.join("process.json"), j.to_string()).expect("write");
    let before = std::fs::read(dm.join("summary.json")).expect("summary");
    let o = support::run_with_watchdog(
        {
            let mut c = teleop();
            c.arg("merge").arg(dm).arg(&other);
            c
        },
        Duration::from_secs(60),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("files of two runs are never mixed") && err.contains("20000101T000000Z-00000000"),
        "{err}"
    );
    assert_eq!(std::fs::read(dm.join("summary.json")).expect("summary"), before, "merge wrote something");
    assert_eq!(std::fs::read(dm.join("slave.csv")).unwrap(), std::fs::read(ds.join("slave.csv")).unwrap());
    // Tracking as on one host: the 0.6 s target delay enforced on top of the real one.
    let dq = max_abs_dq(&dm.join("master.csv"), &same.join("master.csv"))
        .max(max_abs_dq(&dm.join("slave.csv"), &same.join("slave.csv")));
    println!("max |q_across - q_same_host| = {dq:.5} rad");
    let events = |s: &Summary| [&s.safety.master, &s.safety.slave].map(|side| side.events.len());
    assert!(
        dq < 0.02,
        "max |dq| = {dq} rad (safety events master, slave: across {:?}, one host {:?})",
        events(&s),
        events(&read_summary(&same.join("summary.json")))
    );
    // Every sample's delay measured per direction, in one clock: each of the
    // 6000 ticks either sent a sample whose delay was measured or was held by
    // its sender (a missed deadline on a loaded machine: a CI run held 134),
    // and none was lost between the hosts.
    let channel = s.channel.as_ref().expect("channel");
    for (d, seg, ch) in [("m2s", &s.network.m2s, &channel.m2s), ("s2m", &s.network.s2m, &channel.s2m)] {
        let achieved = seg.segments[0].achieved.delay_ms.as_ref().expect("achieved");
        assert!((achieved.p50 - 600.0).abs() < 1.5, "{d}: p50 {} ms", achieved.p50);
        assert_eq!(ch.lost_in_transport, 0, "{d}: lost between the hosts");
        // Samples due after the run's end are still held when both sides are
        // done: undelivered, as in the simulator (600 ms of them here).
        assert_eq!(
            achieved.count + ch.held_by_sender + ch.undelivered_at_end,
            6000,
            "{d}: measured + held by the sender + undelivered at the end"
        );
        assert!(ch.undelivered_at_end <= 601, "{d}: {} undelivered", ch.undelivered_at_end);
        assert!(
            achieved.count > 4800,
            "{d}: only {} samples (the sender held {})",
            achieved.count,
            ch.held_by_sender
        );
    }
    // The clocks: both namespaces read one kernel clock, so the true offset
    // is 0, and it must lie within the estimate's own bound.
    let hosts_summary = s.hosts.as_ref().expect("hosts");
    let clock = hosts_summary.clock.expect("clock");
    println!("clock offset {} ns +/- {} ns", clock.master_minus_slave_ns, clock.uncertainty_ns);
    assert!(
        clock.master_minus_slave_ns.unsigned_abs() <= clock.uncertainty_ns,
        "offset {} ns outside its uncertainty {} ns",
        clock.master_minus_slave_ns,
        clock.uncertainty_ns
    );
    assert!(clock.uncertainty_ns < 1_000_000, "uncertainty {} ns", clock.uncertainty_ns);
    // What one bridge sent the other received, all of it.
    let (bm, bs) = (
        hosts_summary.bridges.master.as_ref().expect("master bridge"),
        hosts_summary.bridges.slave.as_ref().expect("slave bridge"),
    );
    assert_eq!((bm.received, bs.received), (bs.sent, bm.sent));
    assert!(bm.sent > 5400 && bs.sent > 5400, "sent {} and {}", bm.sent, bs.sent);
    assert_eq!((bm.remote_completed, bs.remote_completed), (Some(true), Some(true)));
    let lines = String::from_utf8_lossy(&std::fs::read(dm.join("launch.log")).unwrap()).into_owned();
    assert!(lines.contains("across hosts, link"), "{lines}");
}

#[test]
fn the_veth_down_for_a_second_is_a_link_loss_on_both_sides_and_resumed() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(hosts) = Hosts::make("c") else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = short_scenario(tmp.path(), "cut", 5.0);
    let p = across(&hosts, "c", &fresh_keys("c"), &[sc.to_str().unwrap()], |_| {
        // START went out 1 s before tick 0; cut at about 1.5 s into the run.
        std::thread::sleep(Duration::from_millis(2500));
        hosts.link(false);
        std::thread::sleep(Duration::from_secs(1));
        hosts.link(true);
    });
    let s = merged(&p);
    assert_eq!(p.master.0, Some(0), "master host:\n{}", p.master.1);
    assert!(p.master.1.contains("link loss"), "{}", p.master.1);
    assert_eq!(s.outcome, RunOutcome::Completed, "{:?}", s.faults);
    for (name, side) in [("master", &s.safety.master), ("slave", &s.safety.slave)] {
        let kinds: Vec<&str> = side.events.iter().map(|e| e.kind.name()).collect();
        assert!(kinds.contains(&"link_lost") && kinds.contains(&"resumed"), "{name}: {kinds:?}");
        assert!(side.time_in_safe_state_s > 0.5, "{name}: safe {} s", side.time_in_safe_state_s);
    }
}

/// Bad flags of a host are refused before anything starts, naming the flag,
/// the value and what is allowed (no root needed).
#[test]
fn a_host_s_bad_flags_are_refused_with_what_is_allowed() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("never");
    // A link's keys, one copy missing the master's key, one whose master
    // certificate expired.
    let keys = tmp.path().join("keys");
    keys_init(&keys, "lab");
    let copy = |name: &str| {
        let d = tmp.path().join(name);
        std::fs::create_dir_all(&d).expect("mkdir");
        for f in ["ca.pem", "master.pem", "master.key", "slave.pem", "slave.key"] {
            std::fs::copy(keys.join(f), d.join(f)).expect("copy");
        }
        d
    };
    let no_key = copy("no-key");
    std::fs::remove_file(no_key.join("master.key")).expect("rm");
    let expired = copy("expired");
    {
        let key = rcgen::KeyPair::generate().expect("key");
        let mut p = rcgen::CertificateParams::new(vec!["master.lab".to_string()]).expect("params");
        p.distinguished_name.push(rcgen::DnType::CommonName, "master.lab");
        (p.not_before, p.not_after) = (rcgen::date_time_ymd(2020, 1, 1), rcgen::date_time_ymd(2021, 1, 1));
        std::fs::write(expired.join("master.pem"), p.self_signed(&key).expect("cert").pem()).expect("write");
    }
    let (k, nk, ex) = (keys.to_str().unwrap(), no_key.to_str().unwrap(), expired.to_str().unwrap());
    let quic = "quic/0.0.0.0:7447";
    let tls = "tls/0.0.0.0:7447";
    let cases: Vec<(Vec<&str>, String)> = vec![
        (vec!["--role", "slave"], "--role slave: allowed with --listen ENDPOINT".into()),
        (
            vec!["--role", "operator", "--listen", "tcp/0.0.0.0:7447"],
            "\"operator\": allowed: master or slave".into(),
        ),
        (vec!["--role", "master", "--listen", quic], "--role master: allowed with --keys DIR".into()),
        (
            vec!["--role", "master", "--insecure", "--listen", "udp/0.0.0.0:7447"],
            "--listen = \"udp/0.0.0.0:7447\": allowed: a Zenoh TCP endpoint".into(),
        ),
        (
            vec!["--role", "master", "--link", "lab", "--keys", k, "--listen", "tcp/0.0.0.0:7447"],
            "--listen = \"tcp/0.0.0.0:7447\": plain TCP has no authentication: allowed: tls/HOST:PORT or quic/HOST:PORT"
                .into(),
        ),
        (
            vec!["--role", "master", "--link", "lab", "--keys", k, "--listen", "udp/0.0.0.0:7447"],
            "--listen = \"udp/0.0.0.0:7447\": allowed: a Zenoh mutual-TLS endpoint tls/HOST:PORT".into(),
        ),
        (
            vec!["--role", "master", "--insecure", "--listen", tls],
            "--listen = \"tls/0.0.0.0:7447\": allowed with --insecure: a Zenoh TCP endpoint".into(),
        ),
        (vec!["--role", "master", "--keys", k, "--insecure", "--listen", tls], "cannot be used with".into()),
        (
            vec!["--role", "master", "--link", "lab", "--keys", "/nonexistent", "--listen", quic],
            "--keys: /nonexistent: no such directory".into(),
        ),
        (
            vec!["--role", "master", "--link", "lab", "--keys", nk, "--listen", tls],
            format!("--keys: {nk}/master.key: missing"),
        ),
        (
            vec!["--role", "master", "--link", "lab", "--keys", ex, "--listen", quic],
            format!("--keys: {ex}/master.pem: expired on 2021-01-01"),
        ),
        (
            vec!["--role", "master", "--link", "other", "--keys", k, "--listen", quic],
            "ca.pem: is \"teleop link lab CA\": allowed: the CA of link \"other\"".into(),
        ),
        (
            vec!["--role", "master", "--insecure", "--listen", "tcp/0.0.0.0:7447", "--clock", "virtual"],
            "--clock = virtual: allowed across hosts: realtime".into(),
        ),
        (
            vec!["--role", "master", "--insecure", "--listen", "tcp/0.0.0.0:7447", "--wait-s", "0"],
            "--wait-s = 0: allowed".into(),
        ),
        (
            vec![
                "--role",
                "master",
                "--insecure",
                "--listen",
                "tcp/0.0.0.0:7447",
                "--zenoh-config",
                "/nonexistent.json5",
            ],
            "--zenoh-config = /nonexistent.json5: no such file".into(),
        ),
    ];
    for (args, message) in cases {
        let o = support::run_with_watchdog(
            {
                let mut c = teleop();
                c.args(["run", "--instance", &support::instance("bad"), "--out"]).arg(&out).args(&args);
                c
            },
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&message), "{args:?}: {err}");
        assert!(!out.join("process.json").exists(), "{args:?}: something was started");
    }
    // `teleop keys`: what `show` says of the keys made above, and bad
    // arguments refused naming them.
    let o = support::run_with_watchdog(
        {
            let mut c = teleop();
            c.args(["keys", "show"]).arg(&keys);
            c
        },
        Duration::from_secs(30),
    );
    let shown = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for want in [
        "ca.pem: \"teleop link lab CA\" (CA)",
        "master.pem: \"master.lab\" issued by \"teleop link lab CA\"",
        "(2 days left)",
        "master.key: private key, mode 0600",
        "a slave host can run with --keys",
    ] {
        assert!(shown.contains(want), "{want}: {shown}");
    }
    let keys_cases: [(&[&str], &str); 4] = [
        (&["init", "--link", "bad name"], "--link"),
        (&["init", "--link", "lab", "--days", "0"], "--days = 0: allowed: 1 to 3650"),
        (&["init", "--link", "lab"], "ca.pem: exists (allowed: a directory without keys, or --force"),
        (&["show"], "ca.pem: missing"),
    ];
    for (args, message) in keys_cases {
        let dir = if args[0] == "show" { tmp.path().join("empty") } else { keys.clone() };
        let o = support::run_with_watchdog(
            {
                let mut c = teleop();
                c.args(["keys", args[0]]).arg(&dir).args(&args[1..]);
                c
            },
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
    }
    // `teleop merge` of directories that are not a run across two hosts.
    let o = support::run_with_watchdog(
        {
            let mut c = teleop();
            c.arg("merge").arg(tmp.path()).arg(tmp.path());
            c
        },
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("process.json"), "{err}");
}

#[test]
fn a_killed_bridge_is_a_link_loss_and_its_restart_rejoins_without_restarting_the_sides() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(hosts) = Hosts::make("k") else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = short_scenario(tmp.path(), "kill", 5.0);
    // Over QUIC: its dead peer sends no reset (the bridge's 1 s lease ends it).
    let p = across(&hosts, "k", &fresh_keys_over("k", "quic"), &[sc.to_str().unwrap()], |run| {
        let pid = run.pid_of("bridge");
        std::thread::sleep(Duration::from_millis(2500));
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL)
            .expect("kill");
    });
    let s = merged(&p);
    // A process died: a fault, recovered from by a restart (exit 1, as on one host).
    assert_eq!(p.master.0, Some(1), "master host:\n{}", p.master.1);
    assert_eq!(p.slave.0, Some(0), "slave host:\n{}", p.slave.1);
    assert!(
        p.master.1.contains("the bridge process ended with signal SIGKILL: restarting it"),
        "{}",
        p.master.1
    );
    assert_eq!(s.outcome, RunOutcome::Faulted);
    assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
    assert!(
        s.faults[0].cause.contains("bridge") && s.faults[0].cause.contains("restarted (1 of"),
        "{:?}",
        s.faults
    );
    // The sides were not restarted: one log each, every tick a row.
    for dir in [&p.master.2, &p.slave.2] {
        assert!(!dir.join("master.r1.tlog").exists() && !dir.join("slave.r1.tlog").exists());
    }
    for (name, side) in [("master", &s.safety.master), ("slave", &s.safety.slave)] {
        let kinds: Vec<&str> = side.events.iter().map(|e| e.kind.name()).collect();
        assert!(kinds.contains(&"link_lost") && kinds.contains(&"resumed"), "{name}: {kinds:?}");
        assert_eq!(csv_table(&p.master.2.join(format!("{name}.csv"))).0.len(), 5000, "{name}.csv rows");
    }
    let bm = s.hosts.as_ref().and_then(|h| h.bridges.master.clone()).expect("master bridge");
    assert_eq!(bm.restarts, 1);
    assert_eq!(bm.remote_completed, Some(true));
}

/// Ctrl-C on one host stops the run on both: the master host's launcher is
/// interrupted (exit 130, as on one host), its bridge relays the stop, the
/// slave host's sides stop at once and its launcher ends interrupted too
/// (exit 130), and the master host still fetches the slave host's logs for
/// the merged results, whose outcome is the interruption without faults.
#[test]
fn a_stop_on_the_master_host_stops_the_slave_host_too() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(hosts) = Hosts::make("i") else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = short_scenario(tmp.path(), "stop", 6.0);
    let p = across(&hosts, "i", &fresh_keys("i"), &[sc.to_str().unwrap()], |run| {
        // START went out 1 s before tick 0: Ctrl-C at about 1.5 s into the run.
        std::thread::sleep(Duration::from_millis(2500));
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(run.child.id() as i32),
            nix::sys::signal::Signal::SIGINT,
        )
        .expect("SIGINT");
    });
    assert_eq!(p.master.0, Some(130), "master host:\n{}", p.master.1);
    // Interrupted there too: no process of the slave host restarted as if it
    // had failed (found by this test: they were, and ran on to the end).
    assert_eq!(p.slave.0, Some(130), "slave host:\n{}", p.slave.1);
    assert!(p.slave.1.contains("the master host stopped the run"), "slave host:\n{}", p.slave.1);
    assert!(p.slave.1.contains("[launch] the other host stopped the run"), "slave host:\n{}", p.slave.1);
    assert!(!p.slave.1.contains("restarting"), "slave host:\n{}", p.slave.1);
    // The slave host's side stopped soon after the stop, far from the 6000th tick.
    let rows = csv_table(&p.slave.2.join("slave.csv")).0.len();
    assert!((1000..4000).contains(&rows), "the slave host's side ran {rows} ticks of 6000");
    let s = merged(&p);
    assert_eq!(s.outcome, RunOutcome::Interrupted, "{:?}", s.faults);
    // The relayed stop is the interruption, not faults of the slave host's processes.
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    // The merged slave.csv is the slave host's (its logs were fetched).
    assert_eq!(csv_table(&p.master.2.join("slave.csv")).0.len(), rows);
}

/// (On plain TCP, `--insecure`: that it runs and is recorded as such.)
/// `teleop profile set` on one host changes the direction that host receives
/// (its channel delays it) and says where the other is: a request for the
/// other direction alone is refused, naming the other host's channel, and
/// is on record in the merged summary; `--direction both` changes the held
/// one and says so.
#[test]
fn a_host_swaps_the_profile_of_the_direction_it_receives_and_refuses_the_other() {
    use teleop_common::network::SegmentSource;
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(hosts) = Hosts::make("w") else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = short_scenario(tmp.path(), "swap", 4.0);
    let slower = tmp.path().join("slower.toml");
    std::fs::write(
        &slower,
        "description = \"0.2 s each way\"\nseed = 0\n[delay]\nkind = \"constant\"\nms = 200.0\n",
    )
    .expect("profile");
    // The slave host's instance, as `across` names it.
    let slave_instance = format!("l{}ws", std::process::id());
    let (mut refused, mut both) = (None, None);
    let p = across(&hosts, "w", &Security::Insecure, &[sc.to_str().unwrap()], |_| {
        // START went out 1 s before tick 0: swaps at about 1 s into the run.
        std::thread::sleep(Duration::from_millis(2000));
        let set = |direction: &str| {
            let mut c = teleop();
            c.args(["profile", "set", "--instance", &slave_instance, "--direction", direction]).arg(&slower);
            support::run_with_watchdog(c, Duration::from_secs(20))
        };
        refused = Some(set("s2m"));
        both = Some(set("both"));
    });
    let (refused, both) = (refused.expect("asked"), both.expect("asked"));
    let text = |o: &std::process::Output| {
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
    };
    assert!(!refused.status.success(), "s2m on the slave host was accepted: {}", text(&refused));
    assert!(text(&refused).contains("s2m is delayed by the other host's channel"), "{}", text(&refused));
    assert!(both.status.success(), "{}", text(&both));
    assert!(
        text(&both).contains("in force on m2s") && text(&both).contains("delays m2s only"),
        "{}",
        text(&both)
    );
    assert_eq!(p.master.0, Some(0), "master host:\n{}", p.master.1);
    let s = merged(&p);
    let m2s = &s.network.m2s.segments;
    assert_eq!(m2s.len(), 2, "{m2s:?}");
    assert_eq!((m2s[1].profile.as_str(), m2s[1].source), ("slower", SegmentSource::LiveSwap));
    let p50 = |i: usize| m2s[i].achieved.delay_ms.as_ref().expect("p50").p50;
    assert!(p50(0) > 95.0 && p50(0) < 150.0 && p50(1) > 195.0, "{m2s:?}");
    assert_eq!(s.network.s2m.segments.len(), 1, "s2m must keep its profile: {:?}", s.network.s2m.segments);
    assert_eq!(s.network.refused_swaps.len(), 1, "{:?}", s.network.refused_swaps);
    let r = &s.network.refused_swaps[0];
    assert!(r.error.contains("delayed by the other host") && (0.5..3.5).contains(&r.t_s), "{r:?}");
    // This run was --insecure (plain TCP), and says so: in the table, in
    // summary.json (each bridge) and in launch.log.
    let bridges = &s.hosts.as_ref().expect("hosts").bridges;
    for b in [&bridges.master, &bridges.slave] {
        assert_eq!(
            b.as_ref().and_then(|b| b.security.clone()),
            Some(teleop_record::hosts::LinkSecurity::Insecure)
        );
    }
    let log = std::fs::read_to_string(p.master.2.join("launch.log")).expect("launch.log");
    assert!(log.contains("; INSECURE: plain TCP, no authentication (--insecure); waiting"), "{log}");
    assert!(log.contains("link security: INSECURE: plain TCP, no authentication (--insecure)"), "{log}");
}
