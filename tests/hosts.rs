//! A run across two hosts (issue 14) on one machine with real networking:
//! two Linux network namespaces joined by a veth pair (addresses of the
//! test's own, inside the namespaces only; made and removed by the test), the
//! master host in one, the slave host in the other, over Zenoh on that veth.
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

/// Two namespaces and the veth between them; removed on drop.
struct Hosts {
    master_ns: String,
    slave_ns: String,
    master_if: String,
    master_addr: &'static str,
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
            master_if: format!("tm{id}"),
            master_addr: "10.201.14.1",
        };
        let slave_if = format!("ts{id}");
        let made = (|| {
            ip(&["netns", "add", &h.master_ns])?;
            ip(&["netns", "add", &h.slave_ns])?;
            ip(&["link", "add", &h.master_if, "type", "veth", "peer", "name", &slave_if])?;
            ip(&["link", "set", &h.master_if, "netns", &h.master_ns])?;
            ip(&["link", "set", &slave_if, "netns", &h.slave_ns])?;
            ip(&["-n", &h.master_ns, "addr", "add", "10.201.14.1/24", "dev", &h.master_if])?;
            ip(&["-n", &h.slave_ns, "addr", "add", "10.201.14.2/24", "dev", &slave_if])?;
            for (ns, dev) in [(&h.master_ns, &h.master_if), (&h.slave_ns, &slave_if)] {
                ip(&["-n", ns, "link", "set", dev, "up"])?;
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
                "cannot make the two network namespaces this test needs ({e}); it needs root and iproute2 \
                 (CI runs as root); set TELEOP_SKIP_NETNS=1 to skip it knowingly"
            ),
        }
    }

    /// `teleop run` inside one namespace.
    fn teleop_in(&self, ns: &str, args: &[String]) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns, env!("CARGO_BIN_EXE_teleop")]).args(args);
        c
    }

    /// The veth of the master host down or up.
    fn link(&self, up: bool) {
        ip(&["-n", &self.master_ns, "link", "set", &self.master_if, if up { "up" } else { "down" }])
            .expect("veth");
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it, and so the pair.
        let _ = ip(&["netns", "del", &self.master_ns]);
        let _ = ip(&["netns", "del", &self.slave_ns]);
    }
}

struct Pair {
    master: (Option<i32>, String, PathBuf),
    slave: (Option<i32>, String, PathBuf),
}

/// Runs the master host and the slave host of `scenario`; `act` gets the
/// master host's run once tick 0 is near.
fn across(hosts: &Hosts, tag: &str, scenario: &[&str], act: impl FnOnce(&mut Background)) -> Pair {
    let tmp = tempfile::tempdir().expect("tmp").keep();
    let (dm, ds) = (tmp.join("master-host"), tmp.join("slave-host"));
    let link = format!("l{}{tag}", std::process::id());
    let listen = format!("tcp/{}:7447", hosts.master_addr);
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
        v.extend(["--out".into(), out.to_str().expect("utf8").into(), "--wait-s".into(), "60".into()]);
        v
    };
    let mut margs = common("master", &dm);
    margs.extend(["--listen".into(), listen.clone()]);
    let mut sargs = common("slave", &ds);
    sargs.extend(["--connect".into(), listen]);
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

    let p = across(&hosts, "p", &timeout, |_| {});
    assert_eq!(p.master.0, Some(0), "master host:\n{}", p.master.1);
    assert_eq!(p.slave.0, Some(0), "slave host:\n{}", p.slave.1);
    let s = merged(&p);
    assert_eq!(s.outcome, RunOutcome::Completed, "{:?}", s.faults);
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
    let p = across(&hosts, "c", &[sc.to_str().unwrap()], |_| {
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
    let cases: [(&[&str], &str); 6] = [
        (&["--role", "slave"], "--role slave: allowed with --listen ENDPOINT"),
        (&["--role", "operator", "--listen", "tcp/0.0.0.0:7447"], "\"operator\": allowed: master or slave"),
        (
            &["--role", "master", "--listen", "udp/0.0.0.0:7447"],
            "--listen = \"udp/0.0.0.0:7447\": allowed: a Zenoh TCP endpoint",
        ),
        (
            &["--role", "master", "--listen", "tcp/0.0.0.0:7447", "--clock", "virtual"],
            "--clock = virtual: allowed across hosts: realtime",
        ),
        (&["--role", "master", "--listen", "tcp/0.0.0.0:7447", "--wait-s", "0"], "--wait-s = 0: allowed"),
        (
            &["--role", "master", "--listen", "tcp/0.0.0.0:7447", "--zenoh-config", "/nonexistent.json5"],
            "--zenoh-config = /nonexistent.json5: no such file",
        ),
    ];
    for (args, message) in cases {
        let o = support::run_with_watchdog(
            {
                let mut c = teleop();
                c.args(["run", "--instance", &support::instance("bad"), "--out"]).arg(&out).args(args);
                c
            },
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!out.join("process.json").exists(), "{args:?}: something was started");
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
    let p = across(&hosts, "k", &[sc.to_str().unwrap()], |run| {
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
    let p = across(&hosts, "i", &[sc.to_str().unwrap()], |run| {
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
    let p = across(&hosts, "w", &[sc.to_str().unwrap()], |_| {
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
}
