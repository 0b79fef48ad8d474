//! Taps on a live run (issue 13, docs/WIRE.md): eight taps fit, a tap waiting
//! before the run does not block it (it is listed), taps that never read do not
//! slow or disturb it (safe overflow on their side only), a tap that reads sees
//! exactly what the run recorded, and a live Teleop node of another run still
//! blocks the instance.

mod support;

use std::path::Path;
use std::time::{Duration, Instant};

use support::{Background, instance, read_summary, teleop};
use teleop_runtime::ipc::{Ipc, MAX_TAPS};
use teleop_runtime::tap::{Seen, Stream, Tap};

fn scenario(dir: &Path, duration_s: f64) -> std::path::PathBuf {
    let p = dir.join("taps.toml");
    std::fs::write(&p, format!("name = \"taps\"\nduration_s = {duration_s}\n")).expect("write scenario");
    p
}

#[test]
fn eight_taps_fit_and_never_disturb_a_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), 3.0);
    let inst = instance("taps");
    let out = tmp.path().join("run");
    // The taps exist before the run: they wait for it.
    let mut taps: Vec<Tap> =
        (0..MAX_TAPS).map(|i| Tap::new(&inst, &format!("tap.test{i}")).expect("tap node")).collect();
    let run = Background::start({
        let mut c = teleop();
        c.arg("run").arg(&sc).arg("--instance").arg(&inst).arg("--out").arg(&out);
        c
    });
    // Tap 0 reads all along; taps 1..8 attach and never read.
    let mut master_out = Vec::new();
    let t0 = Instant::now();
    while !taps.iter_mut().all(|t| t.attach().expect("attach")) {
        assert!(t0.elapsed() < Duration::from_secs(30), "the taps never attached");
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut ended = false;
    while !ended {
        taps[0]
            .poll(|seen| match seen {
                Seen::Sample(Stream::MasterOut, s) => master_out.push(s),
                Seen::Status(s) if s.process == 1 && s.state != 1 => ended = true,
                _ => {}
            })
            .expect("poll");
        assert!(t0.elapsed() < Duration::from_secs(60), "the run never ended");
        std::thread::sleep(Duration::from_millis(2));
    }
    let (status, log, _) = run.wait(Duration::from_secs(60));
    assert!(status.success(), "{log}");
    assert!(
        log.contains("tap attached to instance") && log.contains("tap.test0"),
        "the taps are listed:\n{log}"
    );

    // The run is clean: nothing lost between the sides and the channel.
    let summary = read_summary(&out.join("summary.json"));
    for (dir, c) in summary.channel.as_ref().expect("channel").iter() {
        assert_eq!(c.lost_in_transport, 0, "{dir}");
        assert_eq!(c.delivery_failures, 0, "{dir}");
    }
    // The reading tap saw every master tick from when it attached (before the
    // start, unless this machine was slow), exactly as recorded.
    let (rows, _) = support::csv_table(&out.join("master.csv"));
    let first = master_out.first().expect("the reading tap saw samples").seq as usize;
    assert!(first < rows.len() / 2, "the tap attached only at tick {first}");
    // A held tick (a missed deadline) has a row but publishes nothing.
    let published: Vec<&Vec<f64>> = rows[first..].iter().filter(|r| r[r.len() - 1] == 0.0).collect();
    assert_eq!(master_out.len(), published.len(), "the reading tap missed samples");
    for (w, row) in master_out.iter().zip(published) {
        assert_eq!(w.seq, (row[0] * 1e3).round() as u64, "seq");
        assert_eq!([w.q[0], w.q[1]], [row[1], row[2]], "q at tick {}", w.seq);
        assert_eq!([w.tau[0], w.tau[1]], [row[7], row[8]], "tau at tick {}", w.seq);
    }
    // A stalled tap holds the newest 1024 samples of each stream: the run
    // overwrote its oldest ones, never waited for it.
    let mut stalled = Vec::new();
    taps[MAX_TAPS - 1]
        .poll(|seen| {
            if let Seen::Sample(Stream::MasterOut, s) = seen {
                stalled.push(s.seq);
            }
        })
        .expect("poll");
    assert_eq!(stalled.len(), 1024, "a stalled tap's queue");
    let newest: Vec<u64> = master_out[master_out.len() - 1024..].iter().map(|s| s.seq).collect();
    assert_eq!(stalled, newest, "it holds the newest 1024, in order");
}

#[test]
fn a_live_teleop_node_blocks_the_instance_and_a_ninth_tap_is_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let inst = instance("own");
    let own = Ipc::new(&inst, "master").expect("node");
    let mut c = teleop();
    c.arg("run")
        .arg(scenario(tmp.path(), 1.0))
        .arg("--instance")
        .arg(&inst)
        .arg("--out")
        .arg(tmp.path().join("r"));
    let o = support::run_with_watchdog(c, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("live Teleop node") && err.contains("teleop.master"), "{err}");
    drop(own);
    // A tap may not pose as Teleop.
    let e = Tap::new(&inst, "teleop.watch").expect_err("a teleop.* tap name");
    assert!(teleop_runtime::chain(&e).contains("must not start with"), "{}", teleop_runtime::chain(&e));
    // The ninth tap on a data service is refused with a message naming the limit.
    let ipc = Ipc::new(&inst, "channel").expect("node");
    let _publisher = ipc.publisher::<teleop_runtime::wire::WireSample>("master_to_channel").expect("service");
    let _receiver =
        ipc.subscriber::<teleop_runtime::wire::WireSample>("master_to_channel").expect("receiver");
    let _status =
        ipc.subscriber::<teleop_runtime::wire::WireSample>("master_to_channel").expect("status reader");
    let mut taps: Vec<Tap> =
        (0..MAX_TAPS).map(|i| Tap::new(&inst, &format!("tap.{i}")).expect("tap")).collect();
    for t in &mut taps {
        t.attach().expect("attach");
        assert!(t.attached(Stream::MasterOut));
    }
    let mut ninth = Tap::new(&inst, "tap.ninth").expect("tap");
    let e = ninth.attach().expect_err("a ninth tap");
    assert!(teleop_runtime::chain(&e).contains("taps attached already"), "{}", teleop_runtime::chain(&e));
}

/// `teleop watch --headless`, started before the run, waits for it, prints
/// frames while it goes and ends when it ended; `teleop run` on a terminal
/// (a pseudo-terminal from `script`) draws its one-line live status, and
/// `--quiet` does not.
#[test]
fn watch_follows_a_run_and_run_shows_a_live_status_on_a_terminal() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), 2.0);
    let inst = instance("watch");
    let watch = {
        let mut c = teleop();
        c.args(["watch", "--headless", "--every", "0.5", "--timeout-s", "60", "--instance", &inst]);
        c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        c.spawn().expect("teleop watch")
    };
    std::thread::sleep(Duration::from_millis(500));
    let out = tmp.path().join("run");
    let cmdline = format!(
        "{} run {} --instance {inst} --out {} --no-plots",
        env!("CARGO_BIN_EXE_teleop"),
        sc.display(),
        out.display()
    );
    let mut c = std::process::Command::new("script");
    c.args(["-qefc", &cmdline, "/dev/null"]);
    let o = support::run_with_watchdog(c, Duration::from_secs(60));
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{tty}");
    assert!(tty.contains("tap attached") && tty.contains("tap.watch"), "the watcher is listed:\n{tty}");
    assert!(
        tty.contains("\r\x1b[Kt ") && tty.contains("| master tracking max|e|"),
        "a live status line:\n{tty}"
    );
    let w = watch.wait_with_output().expect("watch output");
    let frames = String::from_utf8_lossy(&w.stdout);
    assert!(w.status.success(), "{}", String::from_utf8_lossy(&w.stderr));
    assert!(frames.matches("teleop watch — instance").count() >= 3, "frames while it ran:\n{frames}");
    assert!(frames.contains("running, t = ") && frames.contains("master tracking"), "{frames}");
    assert!(frames.contains("the run ended at t = 1.999 s (master done, slave done)"), "{frames}");
    assert!(frames.contains("m2s: delay 600."), "{frames}");
    assert!(frames.contains("profile constant (from tick 0)"), "the channel's announcement:\n{frames}");
    // --quiet: no status line.
    let cmdline = format!("{cmdline} --quiet --force");
    let mut c = std::process::Command::new("script");
    c.args(["-qefc", &cmdline, "/dev/null"]);
    let o = support::run_with_watchdog(c, Duration::from_secs(60));
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && !tty.contains("\r\x1b[Kt "), "{tty}");
}

/// `teleop iox2-config`: the file it writes is an iceoryx2 config under which
/// the instance's services are listed (what `iox2 service list` does); it
/// refuses to replace a file without --force, prints with `--out -`, and
/// names a bad instance.
#[test]
fn iox2_config_lists_the_instance() {
    use iceoryx2::prelude::*;
    let tmp = tempfile::tempdir().expect("tmp");
    let inst = instance("iox2cfg");
    let file = tmp.path().join("config/iceoryx2.toml");
    let run = |args: &[&str]| {
        let mut c = teleop();
        c.arg("iox2-config").arg("--instance").arg(&inst).args(args);
        support::run_with_watchdog(c, Duration::from_secs(20))
    };
    let o = run(&["--out", file.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&["--out", file.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    let o = run(&["--out", "-"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("prefix = \"teleop_{inst}_\"")));
    let mut c = teleop();
    c.args(["iox2-config", "--instance", "no/slash", "--out", "-"]);
    let o = support::run_with_watchdog(c, Duration::from_secs(20));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--instance \"no/slash\""));

    // A service of the instance, then the listing under the written config.
    let ipc = Ipc::new(&inst, "channel").expect("node");
    let _control = ipc.publisher::<teleop_runtime::wire::Control>("control").expect("service");
    let path = FilePath::new(file.to_str().expect("utf8").as_bytes()).expect("path");
    let cfg = iceoryx2::config::Config::from_file(&path).expect("a valid iceoryx2 config");
    let mut names = Vec::new();
    ipc::Service::list(&cfg, |s| {
        names.push(s.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .expect("list");
    assert!(names.contains(&format!("teleop/{inst}/control")), "{names:?}");
    // The default config does not show it.
    let mut default_names = Vec::new();
    ipc::Service::list(&iceoryx2::config::Config::default(), |s| {
        default_names.push(s.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .expect("list");
    assert!(!default_names.iter().any(|n| n.contains(&inst)));
}

/// A tap that stays attached across runs (the issue's complaint: it used to
/// block the next run of the instance) keeps the services alive; the next run
/// opens them again, is not blocked, lists the tap, and the tap receives the
/// new run's samples from its tick 0 on.
#[test]
fn a_tap_attached_across_two_runs_sees_both() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), 1.0);
    let inst = instance("across");
    let mut tap = Tap::new(&inst, "tap.across").expect("tap");
    let mut starts = Vec::new();
    for round in 0..2 {
        let out = tmp.path().join(format!("run{round}"));
        let run = Background::start({
            let mut c = teleop();
            c.arg("run").arg(&sc).arg("--instance").arg(&inst).arg("--out").arg(&out).arg("--no-plots");
            c
        });
        let t0 = Instant::now();
        let (mut first, mut ended) = (None, false);
        while !ended {
            tap.attach().expect("attach");
            tap.poll(|seen| match seen {
                Seen::Sample(Stream::MasterOut, s) if first.is_none() => first = Some(s.seq),
                Seen::Status(s) if s.process == 1 && s.state != 1 => ended = true,
                _ => {}
            })
            .expect("poll");
            assert!(t0.elapsed() < Duration::from_secs(60), "round {round}: the run never ended");
            std::thread::sleep(Duration::from_millis(2));
        }
        let (status, log, _) = run.wait(Duration::from_secs(60));
        assert!(status.success(), "round {round}: {log}");
        if round == 1 {
            assert!(log.contains("tap.across"), "the second run lists the tap:\n{log}");
        }
        starts.push(first.expect("samples"));
    }
    assert!(starts[1] < 100, "the second run's samples from its start: {starts:?}");
}
