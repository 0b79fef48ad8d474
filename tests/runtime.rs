//! The three-process runtime as a user runs it: `teleop run` against the real
//! binaries. Every test has its own instance name and a watchdog; the realtime
//! runs are serialised so that they do not compete for the two cores.

mod support;

use std::path::Path;
use std::sync::Mutex;
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use support::{Background, instance, read_summary, run_with_watchdog, teleop};
use teleop_common::network::SegmentSource;
use teleop_common::vocab::{ClockMode, Direction, Process};
use teleop_record::summary::{EventKind, NetworkSegment, RunOutcome, Summary};

/// One realtime run at a time.
static REALTIME: Mutex<()> = Mutex::new(());

fn scenario(dir: &Path, name: &str, duration_s: f64) -> std::path::PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, format!("name = \"{name}\"\nduration_s = {duration_s}\n")).expect("write scenario");
    p
}

/// A realtime run of 30 s in the background, for the supervision tests; a fault
/// stops it (`--on-fault stop`).
fn long_run(dir: &Path, tag: &str) -> (Background, String, std::path::PathBuf) {
    let sc = scenario(dir, "long", 30.0);
    let inst = instance(tag);
    let out = dir.join("run");
    let run = Background::start(run_cmd(&[
        sc.to_str().expect("utf8"),
        "--on-fault",
        "stop",
        "--instance",
        &inst,
        "--out",
        out.to_str().expect("utf8"),
    ]));
    (run, inst, out)
}

/// A fault drill: a 30 s realtime run whose `process` gets `signal` `after_ms`
/// after the master is ready; the launcher's exit status, its stderr and the run
/// directory.
fn drill(
    dir: &Path,
    tag: &str,
    process: Process,
    signal: Signal,
    after_ms: u64,
) -> (std::process::ExitStatus, String, std::path::PathBuf) {
    let (mut run, _, out) = long_run(dir, tag);
    let pid = run.pid_of(process.name());
    run.wait_for_all(&["[master]", "ready ticks="], Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(after_ms));
    kill(Pid::from_raw(pid), signal).expect("signal");
    let (status, log, _) = run.wait(Duration::from_secs(10));
    (status, log, out)
}

/// `teleop run ARGS --instance INST --out OUT` under a watchdog.
fn run_into(args: &[&str], inst: &str, out: &Path, limit: Duration) -> std::process::Output {
    let mut c = run_cmd(args);
    c.arg("--instance").arg(inst).arg("--out").arg(out);
    run_with_watchdog(c, limit)
}

fn run_cmd(args: &[&str]) -> std::process::Command {
    let mut c = teleop();
    c.arg("run").args(args);
    c
}

fn sim(out: &Path, extra: &[&str]) {
    let mut c = teleop();
    c.arg("sim").args(extra).arg("--out").arg(out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The numeric columns of a CSV's rows (all but the last, `state`).
fn csv_rows(path: &Path) -> Vec<Vec<f64>> {
    support::csv_table(path).0
}

fn assert_same_summary(sim: &Summary, run: &Summary) {
    assert_eq!(sim.controller, run.controller);
    assert_eq!(sim.ticks, run.ticks);
    assert_eq!(sim.max_abs_err, run.max_abs_err);
    assert_eq!(sim.iae, run.iae);
    assert_eq!(sim.max_abs_tau, run.max_abs_tau);
    assert_eq!(sim.final_q, run.final_q);
    assert_eq!(sim.settle_time_s, run.settle_time_s);
    assert_eq!(sim.theorem2, run.theorem2);
    assert_eq!(sim.theorem2_per_side, run.theorem2_per_side);
    assert_eq!(sim.network, run.network, "the network section");
}

#[test]
fn virtual_clock_is_bit_identical_to_sim() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    sim(&s, &[]);
    let inst = instance("virt");
    let o = run_with_watchdog(
        run_cmd(&["--clock", "virtual", "--instance", &inst, "--out", r.to_str().expect("utf8")]),
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["master.csv", "slave.csv"] {
        let (a, b) = (std::fs::read(s.join(f)).expect(f), std::fs::read(r.join(f)).expect(f));
        assert!(a == b, "{f}: the virtual-clock run differs from teleop sim");
    }
    let (js, jr) = (read_summary(&s.join("summary.json")), read_summary(&r.join("summary.json")));
    assert_same_summary(&js, &jr);
    assert_eq!(jr.clock, Some(ClockMode::Virtual));
    for (dir, c) in jr.channel.as_ref().expect("channel").iter() {
        assert_eq!((c.samples_in, c.lost_in_transport), (6000, 0), "{dir}");
    }
}

/// Runs scenario `sc` with `teleop sim` and with `teleop run --clock virtual`,
/// checks both exit with `code`, that their CSVs are byte-identical and their
/// summaries agree; returns both summaries and the sim's directory.
fn sim_and_virtual_agree(sc: &Path, tag: &str, code: i32) -> (Summary, Summary, std::path::PathBuf) {
    let dir = sc.parent().expect("scenario dir");
    let (s, r) = (dir.join("sim"), dir.join("run"));
    let mut c = teleop();
    c.arg("sim").arg(sc).arg("--out").arg(&s);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(code), "sim: {}", String::from_utf8_lossy(&o.stderr));
    let inst = instance(tag);
    let o = run_with_watchdog(
        run_cmd(&[
            sc.to_str().expect("utf8"),
            "--clock",
            "virtual",
            "--instance",
            &inst,
            "--out",
            r.to_str().expect("utf8"),
        ]),
        Duration::from_secs(120),
    );
    assert_eq!(o.status.code(), Some(code), "run --clock virtual: {}", String::from_utf8_lossy(&o.stderr));
    for f in ["master.csv", "slave.csv"] {
        let (a, b) = (std::fs::read(s.join(f)).expect(f), std::fs::read(r.join(f)).expect(f));
        assert!(a == b, "{tag}: {f}: the virtual-clock run differs from teleop sim");
    }
    let (js, jr) = (read_summary(&s.join("summary.json")), read_summary(&r.join("summary.json")));
    assert_same_summary(&js, &jr);
    (js, jr, s)
}

#[test]
fn a_mixed_pair_of_controllers_runs_alike_in_sim_and_virtual_time() {
    // The paper compares laws per side: master DFF, slave NFTSM.
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("mixed.toml");
    std::fs::write(&sc, "name = \"mixed\"\nduration_s = 2.0\n[master.controller]\nkind = \"dff\"\n[slave.controller]\nkind = \"nftsm\"\n")
        .expect("write");
    let (js, _, s) = sim_and_virtual_agree(&sc, "mixed", 0);
    assert_eq!((js.controller.master.as_str(), js.controller.slave.as_str()), ("dff", "nftsm"));
    // The slave's law has a sliding variable; the master's DFF has none.
    let (m, _) = support::csv_table(&s.join("master.csv"));
    let (sl, _) = support::csv_table(&s.join("slave.csv"));
    assert!(m.iter().all(|r| r[13].is_nan()) && sl.iter().all(|r| r[13].is_finite()), "s1 columns");
    // Theorem 2: not for the pair (one side runs a baseline), for the NFTSM
    // slave alone; the same in both runs (sim_and_virtual_agree compares it).
    assert!(js.theorem2.is_none() && js.theorem2_per_side.master.is_none());
    let t = js.theorem2_per_side.slave.as_ref().expect("the slave's NFTSM has a prediction");
    assert!(t.reaching_time_s > 0.0 && t.sliding_time_initial_s.len() == 2, "{t:?}");
}

#[test]
fn virtual_clock_drills_are_bit_identical_to_sim() {
    // The watchdog, the safe states, the resume and the guards in the three
    // processes on virtual time do exactly what the simulator does: a blackout
    // each way, a frozen channel (a backlog), a frozen side, a NaN.
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("drills.toml");
    std::fs::write(
        &sc,
        "name = \"drills\"\nduration_s = 8.0\n\
         [[faults]]\nat_s = 1.0\nkind = \"blackout\"\nduration_s = 0.4\ntarget = \"m2s\"\n\
         [[faults]]\nat_s = 2.5\nkind = \"blackout\"\nduration_s = 0.4\ntarget = \"s2m\"\n\
         [[faults]]\nat_s = 4.0\nkind = \"freeze\"\nduration_s = 0.5\ntarget = \"channel\"\n\
         [[faults]]\nat_s = 5.5\nkind = \"freeze\"\nduration_s = 0.3\ntarget = \"master\"\n\
         [[faults]]\nat_s = 7.0\nkind = \"nan\"\ntarget = \"slave\"\n",
    )
    .expect("write");
    // A faulted run (the NaN) exits 1 from both.
    let (js, jr, s) = sim_and_virtual_agree(&sc, "virtdrill", 1);
    assert_eq!(js.safety.master, jr.safety.master);
    assert_eq!(js.safety.slave, jr.safety.slave);
    assert_eq!((js.outcome, jr.outcome), (RunOutcome::Faulted, RunOutcome::Faulted));
    assert!(
        js.safety.slave.events.iter().any(|e| e.kind == EventKind::NonFinite),
        "{:?}",
        js.safety.slave.events
    );
    let (_, states) = support::csv_table(&s.join("slave.csv"));
    for want in ["tracking", "link_lost", "resuming", "faulted"] {
        assert!(states.iter().any(|s| s == want), "no {want} row in slave.csv");
    }
}

#[test]
fn closed_output_pipes_never_end_the_run_and_launch_log_keeps_what_it_said() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "nopipe", 1.0);
    let out = tmp.path().join("run");
    let mut c =
        run_cmd(&[sc.to_str().expect("utf8"), "--clock", "virtual", "--instance", &instance("nopipe")]);
    c.arg("--out").arg(&out);
    // As `teleop run 2>&1 | head -0`: both pipes are closed before the first line.
    c.stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let mut child = c.spawn().expect("spawn");
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = wait_timeout::ChildExt::wait_timeout(&mut child, Duration::from_secs(60)).expect("wait");
    let Some(status) = status else {
        let _ = child.kill();
        panic!("watchdog: the run did not end");
    };
    assert!(status.success(), "{status:?}");
    let j = read_summary(&out.join("summary.json"));
    assert_eq!((j.outcome, j.ticks), (RunOutcome::Completed, 1000));
    assert_eq!(csv_rows(&out.join("master.csv")).len(), 1000);
    let log = std::fs::read_to_string(out.join("launch.log")).expect("launch.log");
    assert!(log.contains("[master]") && log.contains("results in"), "{log}");
}

#[test]
fn report_rebuilds_a_run_from_its_logs_exactly() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "rebuild", 1.0);
    let out = tmp.path().join("run");
    let o = run_into(
        &[sc.to_str().expect("utf8"), "--clock", "virtual", "--profile", "wifi-lossy"],
        &instance("rebuild"),
        &out,
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = ["master.csv", "slave.csv", "summary.json"];
    let before: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(out.join(f)).expect(f)).collect();
    for f in files {
        std::fs::remove_file(out.join(f)).expect("rm");
    }
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (f, b) in files.iter().zip(&before) {
        assert!(std::fs::read(out.join(f)).expect(f) == *b, "{f} rebuilt differently");
    }
    assert!(!out.join("soak.json").exists(), "a run is not reported as a soak");
    // A log cut in the middle (a process killed mid-write) is named with the
    // tick it ends at, and the run is a fault.
    let log = out.join("slave.tlog");
    let len = std::fs::metadata(&log).expect("log").len();
    std::fs::OpenOptions::new().write(true).open(&log).expect("open").set_len(len / 2).expect("cut");
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    let line = stdout.lines().find(|l| l.starts_with("slave.tlog ends at tick ")).expect("the cut log named");
    let k: u64 =
        line["slave.tlog ends at tick ".len()..].split(' ').next().expect("k").parse().expect("tick");
    assert!((300..700).contains(&k) && line.contains(" of 1000: truncated"), "{line}");
    assert!(!stdout.lines().any(|l| l.starts_with("master.tlog ends")), "the master's log is whole");
}

#[test]
fn report_runs_a_simulation_again_and_says_what_reproduced() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "again", 1.0);
    let out = tmp.path().join("sim");
    sim(&out, &[sc.to_str().expect("utf8"), "--tm", "200ms"]);
    let before = std::fs::read(out.join("master.csv")).expect("csv");
    let report = || {
        let mut c = teleop();
        c.arg("report").arg(&out);
        run_with_watchdog(c, Duration::from_secs(60))
    };
    let o = report();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["master.csv", "slave.csv", "summary.json"] {
        assert!(stdout.contains(&format!("{f}: identical")), "{f}: {stdout}");
    }
    assert!(stdout.contains("every result reproduced"), "{stdout}");
    assert!(std::fs::read(out.join("master.csv")).expect("csv") == before);
    // A result edited by hand is rebuilt and said to have changed.
    let mut edited = before.clone();
    edited.extend_from_slice(b"0\n");
    std::fs::write(out.join("master.csv"), edited).expect("write");
    let o = report();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(stdout.contains("master.csv: changed") && stdout.contains("slave.csv: identical"), "{stdout}");
    assert!(std::fs::read(out.join("master.csv")).expect("csv") == before, "rebuilt");
}

#[test]
fn the_torque_limit_clamps_alike_in_sim_and_runtime() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    let sc = tmp.path().join("limited.toml");
    std::fs::write(&sc, "name = \"limited\"\nduration_s = 1.0\n[safety]\nmax_torque_nm = 5.0\n")
        .expect("write");
    let sc = sc.to_str().expect("utf8");
    sim(&s, &[sc]);
    let o = run_into(&[sc, "--clock", "virtual"], &instance("limit"), &r, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["master.csv", "slave.csv"] {
        assert!(std::fs::read(s.join(f)).expect(f) == std::fs::read(r.join(f)).expect(f), "{f} differs");
        // Columns 7 and 8 are tau1, tau2: never beyond the limit.
        let worst = csv_rows(&r.join(f)).iter().map(|row| row[7].abs().max(row[8].abs())).fold(0.0, f64::max);
        assert!(worst <= 5.0, "{f}: |tau| reached {worst}");
    }
    let (js, jr) = (read_summary(&s.join("summary.json")), read_summary(&r.join("summary.json")));
    assert_eq!(js.safety, jr.safety);
    assert_eq!(jr.safety.max_torque_nm, 5.0);
    assert!(jr.safety.master.torque_limited_ticks > 0, "{:?}", jr.safety);
    assert!(jr.max_abs_tau.iter().all(|t| *t <= 5.0), "{:?}", jr.max_abs_tau);
}

#[test]
fn the_controller_and_delays_reach_all_three_processes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    let sc = scenario(tmp.path(), "dff-short", 1.5);
    let sc = sc.to_str().expect("utf8");
    sim(&s, &[sc, "--controller", "dff", "--tm", "0.05", "--ts", "0.2"]);
    let inst = instance("dff");
    let o = run_into(
        &[sc, "--controller", "dff", "--tm", "0.05", "--ts", "0.2", "--clock", "virtual"],
        &inst,
        &r,
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(s.join("slave.csv")).expect("sim") == std::fs::read(r.join("slave.csv")).expect("run")
    );
    assert_eq!(read_summary(&r.join("summary.json")).controller.master, "dff");
}

#[test]
fn no_loop_allocates_over_ten_thousand_ticks() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "ten-k", 10.0);
    let inst = instance("alloc");
    let out = tmp.path().join("run");
    let o =
        run_into(&[sc.to_str().expect("utf8"), "--clock", "virtual"], &inst, &out, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&out.join("summary.json"));
    let timing = j.timing.clone().expect("timing");
    for (p, t) in timing.iter() {
        let ran = t.ticks_run.or(t.samples_released).expect("a side's ticks or the channel's releases");
        assert!(ran >= 10_000, "{p}: {t:?}");
        assert_eq!(t.end.loop_allocations, Some(0), "{p}: Teleop's own loop code allocated: {t:?}");
        // iceoryx2 0.10 allocates at most one Rc per published sample: a side
        // publishes once a tick; the channel publishes every release and, in
        // virtual time, one grant per side tick.
        let published = match p {
            Process::Channel => {
                timing.channel.samples_released.expect("released")
                    + timing.master.ticks_run.expect("run")
                    + timing.slave.ticks_run.expect("run")
            }
            _ => ran,
        };
        assert!(t.end.transport_allocations.expect("n") <= published, "{p}: {t:?}");
        assert_eq!(t.publish_failures, 0, "{p}: the transport refused samples");
    }
    for (d, c) in j.channel.as_ref().expect("channel").iter() {
        assert_eq!(c.delivery_failures, 0, "{d}: the channel could not deliver");
    }
}

#[test]
fn two_instances_run_side_by_side() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "two", 2.0);
    let sc = sc.to_str().expect("utf8");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let (ia, ib) = (instance("pair-a"), instance("pair-b"));
    let ra = Background::start(run_cmd(&[
        sc,
        "--clock",
        "virtual",
        "--instance",
        &ia,
        "--out",
        a.to_str().expect("utf8"),
    ]));
    let rb = Background::start(run_cmd(&[
        sc,
        "--clock",
        "virtual",
        "--instance",
        &ib,
        "--out",
        b.to_str().expect("utf8"),
    ]));
    let (sa, ea, _) = ra.wait(Duration::from_secs(120));
    let (sb, eb, _) = rb.wait(Duration::from_secs(120));
    assert!(sa.success(), "{ea}");
    assert!(sb.success(), "{eb}");
    assert!(
        std::fs::read(a.join("master.csv")).expect("a") == std::fs::read(b.join("master.csv")).expect("b")
    );
}

/// One real-time run of `sc` into `r` for the bit-identity test: checks its
/// summary and that its CSV rows before the first held or late tick (either
/// side) are the simulation's in `s`, bit for bit; returns how many there were.
fn identical_rows_before_the_first_held_or_late_tick(sc: &str, s: &Path, r: &Path, inst: &str) -> usize {
    let o = run_with_watchdog(
        run_cmd(&[
            sc,
            "--instance",
            inst,
            "--rt-priority",
            "50",
            "--release-lead-us",
            "9000",
            "--force",
            "--out",
            r.to_str().expect("utf8"),
        ]),
        Duration::from_secs(60),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&r.join("summary.json"));
    let timing = j.timing.as_ref().expect("timing");
    for (p, t) in timing.iter() {
        let latency = if p == Process::Channel { &t.release_latency_us } else { &t.wake_latency_us };
        assert!(latency.as_ref().map_or(0, |q| q.count) > 0, "{p} timing missing");
    }
    assert!(j.channel.as_ref().expect("channel").m2s.delay_error_us.is_some());
    // The first tick, on either side, that held or was not on time.
    let mut first = u64::MAX;
    for t in [&timing.master, &timing.slave] {
        let on = t.timeliness.as_ref().expect("timeliness in a real-time summary");
        assert_eq!(on.early_ticks, 0, "a sample used before its due tick: {on:?}");
        assert!(on.on_time_fraction >= 0.99, "on time {:.4}: {on:?}\n{stdout}", on.on_time_fraction);
        first = first.min(on.first_late_tick.unwrap_or(u64::MAX));
    }
    let stalls = j.stalls.as_ref().expect("stalls in a real-time summary");
    if let Some(e) = stalls.episodes.first() {
        first = first.min((e.start_s * j.rate_hz).round() as u64);
    }
    support::identical_rows_before(s, r, first)
}

/// MODEL §7 "Real time": a real-time run whose sides held no tick and were
/// always on time is the virtual clock's experiment, so its CSVs are `teleop
/// sim`'s bit for bit (they hold no timing column) up to the first tick that
/// held or acted on a late sample, on either side (one such tick changes the
/// other side a delay later). The rows compared are the text as written.
///
/// So that a loaded machine keeps up (this 2-core VM stalls a loop for 3-8 ms
/// now and then under `stress-ng --cpu 2`, even at SCHED_FIFO), the loops run
/// SCHED_FIFO (CI runs as root; elsewhere the request falls back with a
/// warning) at 100 Hz with a 9 ms release lead: 1 400 ticks over 14 s, where
/// such a stall neither holds a tick nor makes a sample late. A longer stall
/// early in a run leaves fewer than 1 000 rows to compare: the run is then
/// checked as far as it goes and done again, at most three times.
#[test]
fn a_realtime_run_is_the_simulation_bit_for_bit_until_its_first_held_or_late_tick() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    let sc = tmp.path().join("r100.toml");
    std::fs::write(&sc, "name = \"r100\"\nduration_s = 14.0\nrate_hz = 100.0\n").expect("scenario");
    let sc = sc.to_str().expect("utf8");
    sim(&s, &[sc]);
    let inst = instance("rt");
    let mut compared = Vec::new();
    for _ in 0..3 {
        let n = identical_rows_before_the_first_held_or_late_tick(sc, &s, &r, &inst);
        compared.push(n);
        if n >= 1000 {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    println!("rows identical to teleop sim's, per attempt: {compared:?}");
    assert!(
        compared.iter().any(|&n| n >= 1000),
        "no run of three kept up for 1 000 ticks (rows before the first held or late tick: {compared:?})"
    );
}

#[test]
fn a_live_instance_name_is_refused() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut first, inst, _) = long_run(tmp.path(), "live");
    first.wait_for_line("[master]", Duration::from_secs(20));
    let o = run_with_watchdog(
        run_cmd(&["--instance", &inst, "--out", tmp.path().join("b").to_str().expect("utf8")]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains(&inst) && err.contains("in use"), "{err}");
    kill(Pid::from_raw(first.child.id() as i32), Signal::SIGINT).expect("SIGINT");
    let (status, log, _) = first.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(130), "{log}");
}

#[test]
fn sigint_stops_all_three_within_a_second_and_keeps_the_data() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut run, _, out) = long_run(tmp.path(), "sigint");
    let pids: Vec<i32> = Process::ALL.iter().map(|p| run.pid_of(p.name())).collect();
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(1500));
    let t0 = std::time::Instant::now();
    kill(Pid::from_raw(run.child.id() as i32), Signal::SIGINT).expect("SIGINT");
    // All three are gone within a second (the launcher reaps them; a reaped pid
    // no longer exists). They stop at their next tick, so the margin is wide.
    while pids.iter().any(|p| kill(Pid::from_raw(*p), None).is_ok()) && t0.elapsed() < Duration::from_secs(5)
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    let stopped_after = t0.elapsed();
    let (status, log, _) = run.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(130), "{log}");
    assert!(stopped_after < Duration::from_secs(1), "the processes took {stopped_after:?} to stop:\n{log}");
    assert!(log.contains("interrupted"), "{log}");
    let rows = csv_rows(&out.join("master.csv"));
    assert!(rows.len() > 1000, "only {} ticks kept", rows.len());
    let j = read_summary(&out.join("summary.json"));
    assert!(j.timing.expect("timing").master.end.ended_in_order);
}

#[test]
fn a_killed_channel_ends_the_run_with_a_clear_error() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let (status, log, out) = drill(tmp.path(), "killch", Process::Channel, Signal::SIGKILL, 1000);
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("channel process ended with signal SIGKILL"), "{log}");
    // What the sides recorded until then is readable, and the summary says the
    // run faulted, when and why, with no settle time.
    assert!(csv_rows(&out.join("slave.csv")).len() > 200);
    let j = read_summary(&out.join("summary.json"));
    assert_eq!(j.outcome, RunOutcome::Faulted);
    assert_eq!(j.faults.len(), 1, "{:?}", j.faults);
    assert_eq!(j.faults[0].process, Some(Process::Channel));
    assert!(j.faults[0].cause.contains("SIGKILL"), "{:?}", j.faults);
    assert!(j.settle_time_s.is_none());
}

#[test]
fn a_side_stopped_by_sigterm_is_a_fault_not_a_finish() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    // The slave ends in order (it logs its end and exits 0), but before the
    // scenario's end: the run must not count that as finished.
    let (status, log, out) = drill(tmp.path(), "termsl", Process::Slave, Signal::SIGTERM, 1500);
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("slave process stopped before the end of the run"), "{log}");
    let j = read_summary(&out.join("summary.json"));
    assert_eq!(j.outcome, RunOutcome::Faulted);
    let fault = &j.faults[0];
    assert_eq!(fault.process, Some(Process::Slave));
    // The fault came after the start and long before the 30 s end; the tracking
    // figures stop there.
    let t = fault.t_s.expect("fault time");
    assert!(t > 0.5 && t < 25.0, "fault at {t} s");
    // The tracking figures stop at the fault, or where the stopped side's log
    // ends if that is earlier (the supervisor notices a stop a little later).
    let (slave, _) = support::csv_table(&out.join("slave.csv"));
    let logged_s = slave.len() as f64 / 1000.0;
    assert!(
        j.valid_until_s <= t && j.valid_until_s > t - 0.5,
        "valid until {} s, fault at {t} s",
        j.valid_until_s
    );
    assert!((j.valid_until_s - t.min(logged_s)).abs() < 1e-9, "{} vs {t} / {logged_s}", j.valid_until_s);
    assert!(j.settle_time_s.is_none());
    assert!(j.timing.expect("timing").slave.end.ended_in_order, "the slave's log is complete to its stop");
}

#[test]
fn a_run_after_sigkill_of_everything_works() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut run, inst, _) = long_run(tmp.path(), "sigkill");
    let pids: Vec<i32> = Process::ALL.iter().map(|p| run.pid_of(p.name())).collect();
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(500));
    kill(Pid::from_raw(run.child.id() as i32), Signal::SIGKILL).expect("kill launcher");
    for pid in &pids {
        let _ = kill(Pid::from_raw(*pid), Signal::SIGKILL);
    }
    let _ = run.wait(Duration::from_secs(10));
    // The launcher died before converting anything: `teleop report` rebuilds
    // the run's outputs from the logs and says the run faulted.
    let out = tmp.path().join("run");
    assert!(!out.join("summary.json").exists());
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&out.join("summary.json"));
    assert_eq!(j.outcome, RunOutcome::Faulted);
    assert!(j.faults[0].cause.contains("killed"), "{:?}", j.faults);
    assert!(csv_rows(&out.join("master.csv")).len() > 100);
    std::thread::sleep(Duration::from_millis(200));
    let short = scenario(tmp.path(), "short", 1.0);
    let o = run_into(
        &[short.to_str().expect("utf8"), "--clock", "virtual"],
        &inst,
        &tmp.path().join("b"),
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "relaunch after SIGKILL failed:\n{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(csv_rows(&tmp.path().join("b").join("master.csv")).len(), 1000);
}

#[test]
fn the_same_profile_seed_gives_the_same_network_in_sim_and_runtime() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    let sc = scenario(tmp.path(), "lossy", 3.0);
    let sc = sc.to_str().expect("utf8");
    sim(&s, &[sc, "--profile", "wifi-lossy"]);
    let inst = instance("profile");
    let o =
        run_into(&[sc, "--profile", "wifi-lossy", "--clock", "virtual"], &inst, &r, Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["master.csv", "slave.csv"] {
        assert!(std::fs::read(s.join(f)).expect(f) == std::fs::read(r.join(f)).expect(f), "{f} differs");
    }
    let j = read_summary(&r.join("summary.json"));
    for (d, c) in j.channel.as_ref().expect("channel").iter() {
        // ~3.8% of 3000 samples, in bursts of about 4.
        assert!((50..250).contains(&c.lost_by_profile), "{d}: {c:?}");
        assert!(c.mean_loss_burst.expect("burst") > 1.5, "{d}: {c:?}");
    }
    // The network section is the same in sim and in virtual time: the same
    // segments, counts and achieved delays (whole ticks).
    let js = read_summary(&s.join("summary.json"));
    assert_eq!(js.network, j.network, "network differs between sim and virtual time");
    for d in [&j.network.m2s, &j.network.s2m] {
        assert_eq!(d.segments.len(), 1, "{d:?}");
        let g = &d.segments[0];
        assert_eq!((g.profile.as_str(), g.source.name()), ("wifi-lossy", "scenario"));
        assert!(g.achieved.lost_by_profile > 0 && g.achieved.samples_in >= 2990, "{g:?}");
    }
    assert_eq!(
        j.network.m2s.segments[0].achieved.lost_by_profile,
        j.channel.as_ref().expect("c").m2s.lost_by_profile
    );
    // In virtual time every tick acts on the sample the virtual clock gives.
    let timing = j.timing.as_ref().expect("timing");
    for t in [&timing.master, &timing.slave] {
        let on = t.timeliness.as_ref().expect("timeliness");
        assert_eq!((on.on_time, on.early_ticks, on.late_samples.count), (on.ticks, 0, 0), "{on:?}");
    }
}

/// MODEL §7 "Real time" under jitter, loss and reordering in real time: the
/// channel hands samples over early and out of order, and no tick of either
/// side ever acts on a sample before its due tick.
#[test]
fn under_jitter_and_loss_no_sample_is_used_before_its_due_tick() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "jitter", 3.0);
    // 80 ms, 10 ms of normal jitter free to reorder, 2 % loss, 2 % duplicates.
    let profile = tmp.path().join("reorder.toml");
    std::fs::write(
        &profile,
        "name = \"reorder\"\nseed = 5\nordering = \"free\"\nduplicate = 0.02\n[delay]\nkind = \"constant\"\nms = 80.0\n\
         [jitter]\ndistribution = \"normal\"\njitter_ms = 10.0\n[loss]\nmodel = \"bernoulli\"\np = 0.02\n",
    )
    .expect("profile");
    let r = tmp.path().join("run");
    let inst = instance("jitter");
    let o = run_into(
        &[sc.to_str().expect("utf8"), "--profile", profile.to_str().expect("utf8")],
        &inst,
        &r,
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&r.join("summary.json"));
    let timing = j.timing.as_ref().expect("timing");
    for t in [&timing.master, &timing.slave] {
        let on = t.timeliness.as_ref().expect("timeliness");
        assert_eq!(on.early_ticks, 0, "a sample used before its due tick: {on:?}");
        assert!(on.ticks > 2_500 && on.on_time_fraction >= 0.99, "{on:?}");
    }
    let c = j.channel.as_ref().expect("channel");
    assert!(
        c.m2s.reordered > 0 && c.m2s.duplicated > 0,
        "the profile reordered and duplicated nothing: {:?}",
        c.m2s
    );
}

#[test]
fn a_live_swap_changes_the_delay_from_the_next_sample_and_a_bad_one_changes_nothing() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("swap.toml");
    std::fs::write(&sc, "name = \"swap\"\nduration_s = 4.0\n[network]\ntm_s = 0.1\nts_s = 0.1\n")
        .expect("write");
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[jitter]\ndistribution = \"normal\"\njitter_ms = -3\n").expect("write");
    let inst = instance("swap");
    let out = tmp.path().join("run");
    let mut run = Background::start(run_cmd(&[
        sc.to_str().expect("utf8"),
        "--instance",
        &inst,
        "--out",
        out.to_str().expect("utf8"),
    ]));
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(20));
    // A tap hears the channel announce the profile in force, before and after.
    let mut tap = teleop_runtime::tap::Tap::new(&inst, "tap.swap").expect("tap");
    let mut announced = Vec::new();
    let mut listen = |tap: &mut teleop_runtime::tap::Tap, for_ms: u64| {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < Duration::from_millis(for_ms) {
            tap.attach().expect("attach");
            tap.poll(|seen| {
                if let teleop_runtime::tap::Seen::Profiles(p) = seen {
                    announced.push(p.get(Direction::MasterToSlave));
                }
            })
            .expect("poll");
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    listen(&mut tap, 1500);
    let set = |args: &[&str]| {
        let mut c = teleop();
        c.args(["profile", "set", "--instance", &inst]).args(args);
        run_with_watchdog(c, Duration::from_secs(20))
    };
    let ok = set(&["--direction", "m2s", "lan"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    listen(&mut tap, 300);
    let refused = set(&[bad.to_str().expect("utf8")]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("jitter.jitter_ms") && err.contains("old one stays"), "{err}");
    let (status, log, _) = run.wait(Duration::from_secs(30));
    assert!(status.success(), "{log}");
    let j = read_summary(&out.join("summary.json"));
    let m2s = &j.network.m2s.segments;
    assert_eq!(m2s.len(), 2, "{m2s:?}");
    assert_eq!((m2s[0].profile.as_str(), m2s[0].source), ("constant", SegmentSource::Scenario));
    assert_eq!((m2s[1].profile.as_str(), m2s[1].source), ("lan", SegmentSource::LiveSwap));
    // The configured figures are the swapped profile's, not the first one's.
    let lan = m2s[1].configured.as_ref().expect("a format-7 log records the swap's figures");
    assert!(
        lan.base_delay_max_ms < 10.0 && m2s[0].configured.as_ref().expect("c").base_delay_min_ms == 100.0
    );
    assert!(!m2s[1].description.is_empty());
    let p50 = |s: &NetworkSegment| s.achieved.delay_ms.as_ref().expect("p50").p50;
    assert!(p50(&m2s[0]) > 95.0 && p50(&m2s[1]) < 10.0, "{m2s:?}");
    // The switch came in the first ~1.5-2 s; the bad profile changed nothing.
    let from = m2s[1].from_seq;
    assert!((500..3500).contains(&from), "switched at {from}");
    assert!((m2s[1].from_t_s - from as f64 / 1000.0).abs() < 1e-12);
    assert_eq!(j.network.s2m.segments.len(), 1, "s2m must keep its profile");
    assert_eq!(
        announced,
        vec![(0, "constant".to_string()), (from, "lan".to_string())],
        "the channel's announcements: the start, then the swap"
    );
    // The refused swap is on record with its error.
    assert_eq!(j.network.refused_swaps.len(), 1, "{:?}", j.network.refused_swaps);
    assert!(j.network.refused_swaps[0].error.contains("jitter.jitter_ms"), "{:?}", j.network.refused_swaps);
    let t = j.network.refused_swaps[0].t_s;
    assert!((0.5..4.0).contains(&t), "refused at {t} s");
}

#[test]
fn a_scheduled_switch_happens_at_its_time_in_sim_and_runtime() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("timeline.toml");
    std::fs::write(
        &sc,
        "name = \"timeline\"\nduration_s = 2.0\n[network]\ntm_s = 0.2\nts_s = 0.2\n\
         [[channel.schedule]]\nat_s = 1.0\nm2s = \"wifi-lossy\"\n",
    )
    .expect("write");
    let sc = sc.to_str().expect("utf8");
    let (s, r) = (tmp.path().join("sim"), tmp.path().join("run"));
    sim(&s, &[sc]);
    let inst = instance("sched");
    let o = run_with_watchdog(
        run_cmd(&[sc, "--clock", "virtual", "--instance", &inst, "--out", r.to_str().expect("utf8")]),
        Duration::from_secs(120),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(s.join("slave.csv")).expect("sim") == std::fs::read(r.join("slave.csv")).expect("run")
    );
    let j = read_summary(&r.join("summary.json"));
    let m2s = &j.network.m2s.segments;
    assert_eq!(m2s.len(), 2);
    assert_eq!(
        (m2s[1].profile.as_str(), m2s[1].from_seq, m2s[1].source),
        ("wifi-lossy", 1000, SegmentSource::Schedule)
    );
    assert_eq!(m2s[1].from_t_s, 1.0);
    assert_eq!(m2s[0].achieved.lost_by_profile, 0, "the constant segment loses nothing");
    assert!(m2s[1].achieved.lost_by_profile > 0, "wifi-lossy loses samples");
    let c = m2s[1].configured.as_ref().expect("configured");
    assert!((c.loss_rate - 0.0385).abs() < 0.001, "{c:?}");
    // The achieved delay of the constant segment is exactly its 200 ms.
    let q = m2s[0].achieved.delay_ms.as_ref().expect("delay");
    assert_eq!((q.p50, q.max), (200.0, 200.0));
    assert_eq!(read_summary(&s.join("summary.json")).network, j.network, "sim and virtual time differ");
}

#[test]
fn real_time_settings_are_applied_or_refused_and_recorded() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "rt", 0.5);
    let sc = sc.to_str().expect("utf8");
    let out = tmp.path().join("run");
    let inst = instance("rtflags");
    // Priority 1 and a spin window: applied where permitted, else one warning and
    // SCHED_OTHER; either way the summary says what was in force.
    let o = run_into(
        &[
            sc,
            "--clock",
            "virtual",
            "--rt-priority",
            "1",
            "--spin-us",
            "20",
            "--cpu",
            "0",
            "--cpu-dma-latency",
            "10",
        ],
        &inst,
        &out,
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&out.join("summary.json"));
    // What this machine permits, asked the same way the processes ask.
    let fifo = teleop_runtime::rt::fifo_permitted(1);
    let dma = std::fs::OpenOptions::new().write(true).open("/dev/cpu_dma_latency").is_ok();
    for (p, t) in j.timing.as_ref().expect("timing").iter() {
        let rt = t.end.realtime.as_deref().expect("realtime");
        assert!(rt.contains("spin_us=20") && rt.contains("cpu=0"), "{p}: {rt}");
        let policy = if fifo { "SCHED_FIFO:1" } else { "SCHED_OTHER" };
        assert!(rt.contains(policy), "{p}: FIFO permitted here: {fifo}; in force: {rt}");
        let bound = if dma { "cpu_dma_latency=10us" } else { "cpu_dma_latency=off" };
        assert!(rt.contains(bound), "{p}: /dev/cpu_dma_latency writable: {dma}; in force: {rt}");
    }
    // Out-of-range values are refused before anything starts.
    for (args, needle) in [
        (vec!["--rt-priority", "150"], "--rt-priority = 150"),
        (vec!["--cpu", "64"], "--cpu = 64: allowed"),
        (vec!["--cpu-dma-latency", "soon"], "--cpu-dma-latency = \"soon\""),
    ] {
        let mut a = vec![sc, "--instance", &inst];
        a.extend(args);
        let o = run_with_watchdog(run_cmd(&a), Duration::from_secs(30));
        assert!(!o.status.success());
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(needle),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[realtime]\nrt_priority = 0\n").expect("write");
    let o = run_with_watchdog(
        run_cmd(&[bad.to_str().expect("utf8"), "--instance", &inst]),
        Duration::from_secs(30),
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("realtime.rt_priority = 0"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn staggered_the_slave_ticks_half_a_period_after_the_master() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario(tmp.path(), "stagger", 1.0);
    let out = tmp.path().join("run");
    let inst = instance("stagger");
    let o = run_into(
        &[sc.to_str().expect("utf8"), "--stagger", "--tm", "0.01", "--ts", "0.01"],
        &inst,
        &out,
        Duration::from_secs(60),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_summary(&out.join("summary.json"));
    let timing = j.timing.as_ref().expect("timing");
    for side in [&timing.master, &timing.slave] {
        let rt = side.end.realtime.as_deref().expect("realtime");
        assert!(rt.contains("stagger=half-period"), "{rt}");
    }
    // The tick times the sides stamped on their samples: epoch + k·period for the
    // master, epoch + k·period + period/2 for the slave.
    let ch = teleop_record::logs::read_channel_log(&out.join("channel.tlog")).expect("channel log");
    let epoch = |dir: Direction| {
        let s = ch.samples.iter().find(|s| s.direction == dir).expect("a sample");
        s.tick_mono_ns - s.seq * 1_000_000
    };
    assert_eq!(epoch(Direction::SlaveToMaster) - epoch(Direction::MasterToSlave), 500_000);
    // Every sample a side published reached the channel, and each was released
    // or still held at the end (misses under load change how many, not this).
    for dir in Direction::ALL {
        let released = ch.samples.iter().filter(|s| s.direction == dir).count() as u64;
        let c = ch.counts[dir].expect("counts");
        let sender = &timing[Process::from(dir.sender())];
        assert_eq!(Some(c.received), sender.ticks_run, "{dir}");
        assert_eq!(released + c.undelivered, c.received, "{dir}");
        assert!(released > 500, "{dir}: {released} released");
    }
    assert!(j.max_abs_err.iter().all(|e| *e < 0.5), "{:?}", j.max_abs_err);
}

#[test]
fn a_delay_that_grows_loses_nothing_and_stays_bit_identical_to_sim() {
    // Issue 22: the channel's queue used to be sized for the first profile
    // only; a switch from 0.1 s to 2 s dropped ~2 400 samples no counter showed.
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::write(tmp.path().join("slow.toml"), "[delay]\nkind = \"constant\"\nms = 2000\n").expect("write");
    let sc = tmp.path().join("grow.toml");
    std::fs::write(
        &sc,
        "name = \"grow\"\nduration_s = 4.0\n[network]\ntm_s = 0.1\nts_s = 0.1\n\
         [[channel.schedule]]\nat_s = 1.0\nm2s = \"slow.toml\"\n",
    )
    .expect("write");
    let (_, jr, _) = sim_and_virtual_agree(&sc, "grow", 0);
    let c = jr.channel.as_ref().expect("channel");
    let m2s = &c.m2s;
    assert_eq!(m2s.dropped_queue_full, 0, "a full queue dropped samples");
    // Every sample taken in was released, or was due after the run's end.
    assert_eq!(m2s.samples_in, 4000);
    assert_eq!(m2s.samples_out + m2s.undelivered_at_end, 4000, "{m2s:?}");
    assert!(m2s.undelivered_at_end >= 1990, "2 s of samples due after the end: {}", m2s.undelivered_at_end);
}
