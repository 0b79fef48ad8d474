//! Outside plants (issue 27): the mirror plant (`teleop plant`, the built-in
//! arm as its own process) gives the built-in plant's run bit for bit in
//! virtual time, on either side; a silent plant fails the run naming it, with
//! every tick so far recorded. In real time the mirror's run is the
//! simulation's up to its first irregular tick, and the drills: a plant that
//! stalls 1 s (late, lost, the side safe, resumed), one that dies (lost, never
//! resumed, every tick recorded), one that returns NaN (faulted, nothing
//! non-finite recorded). A mirror the launcher starts (`launch = "mirror"`)
//! gives the built-in run bit for bit in virtual time, and in real time is
//! restarted under `hold` when it dies, rejoining where its side saw the arm.

mod support;

use std::path::Path;
use std::time::Duration;

use support::{Background, instance, read_summary, run_with_watchdog, teleop};
use teleop_record::summary::RunOutcome;

/// 3 s of the paper's push against a wall on the slave's second joint (an
/// outside torque of the state as well as of time on each side).
const BASE: &str = "name = \"plant\"\nduration_s = 3.0\n\
    [slave.environment]\nkind = \"wall\"\njoint = 2\nposition_rad = 0.35\nstiffness_nm_per_rad = 200.0\n\
    damping_nms_per_rad = 2.0\n";

fn external(role: &str) -> String {
    format!("[{role}.plant]\nkind = \"external\"\nwait_ms = 20000.0\n")
}

fn run_virtual(dir: &Path, scenario: &str, out: &str, inst: &str) -> std::process::Output {
    let mut cmd = teleop();
    cmd.current_dir(dir).args([
        "run",
        scenario,
        "--clock",
        "virtual",
        "--out",
        out,
        "--instance",
        inst,
        "--quiet",
        "--no-plots",
        "--on-fault",
        "stop",
    ]);
    run_with_watchdog(cmd, Duration::from_secs(120))
}

fn plant(dir: &Path, scenario: &str, role: &str, inst: &str) -> Background {
    let mut cmd = teleop();
    cmd.current_dir(dir).args(["plant", scenario, "--role", role, "--instance", inst]);
    Background::start(cmd)
}

#[test]
fn the_mirror_plant_gives_the_built_in_run_bit_for_bit_on_either_side() {
    let d = tempfile::tempdir().expect("tmp");
    std::fs::write(d.path().join("built-in.toml"), BASE).expect("write");
    let out = run_virtual(d.path(), "built-in.toml", "ref", &instance("plant-ref"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = read_summary(&d.path().join("ref").join("summary.json"));
    assert_eq!(s.plant, None, "a run of the built-in plants writes no `plant`, as before issue 27");
    let reference = |f: &str| std::fs::read(d.path().join("ref").join(f)).expect("reference csv");
    // The wall pushes back: the slave's outside torque is the state's as well as time's.
    let text = String::from_utf8(reference("slave.csv")).expect("utf-8");
    let col = text.lines().next().and_then(|h| h.split(',').position(|c| c == "f_ext2")).expect("f_ext2");
    assert!(
        text.lines()
            .skip(1)
            .any(|l| l.split(',').nth(col).is_some_and(|v| v.parse::<f64>().is_ok_and(|f| f != 0.0))),
        "the wall must act for the test to mean something"
    );
    for (name, roles) in [("slave", &["slave"][..]), ("master", &["master"]), ("both", &["master", "slave"])]
    {
        let file = format!("{name}.toml");
        let text = roles.iter().fold(BASE.to_string(), |t, r| t + &external(r));
        std::fs::write(d.path().join(&file), text).expect("write");
        let inst = instance(&format!("plant-{name}"));
        let plants: Vec<Background> = roles.iter().map(|r| plant(d.path(), &file, r, &inst)).collect();
        let out = run_virtual(d.path(), &file, name, &inst);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        for p in plants {
            let (status, err, stdout) = p.wait(Duration::from_secs(30));
            assert!(status.success(), "{name}: the plant: {err}\n{stdout}");
            assert!(stdout.contains("moved through 3000 of 3000 ticks (0 held"), "{name}: {stdout}");
        }
        for csv in ["master.csv", "slave.csv"] {
            let got = std::fs::read(d.path().join(name).join(csv)).expect("csv");
            assert!(got == reference(csv), "{name}: {csv} differs from the built-in plant's");
        }
        let s = read_summary(&d.path().join(name).join("summary.json"));
        assert_eq!(s.outcome, RunOutcome::Completed, "{name}");
        assert_eq!(s.ticks, 3000, "{name}");
        let plant = s.plant.expect("the summary says which plant each side drove");
        for (role, kind) in [("master", &plant.master), ("slave", &plant.slave)] {
            let want = if roles.contains(&role) { "external" } else { "built-in" };
            assert_eq!(kind, want, "{name}: {role}");
        }
    }
}

/// `[slave.plant] launch = "mirror"`: the launcher starts the mirror as a part
/// of the run (before its side, READY, DONE); in virtual time the run is the
/// built-in plant's bit for bit, and the summary says the plant was the mirror.
#[test]
fn a_mirror_the_launcher_starts_gives_the_built_in_run_bit_for_bit() {
    let d = tempfile::tempdir().expect("tmp");
    std::fs::write(d.path().join("built-in.toml"), BASE).expect("write");
    let out = run_virtual(d.path(), "built-in.toml", "ref", &instance("plant-lref"));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let launched = BASE.to_string() + &external("slave") + "launch = \"mirror\"\n";
    std::fs::write(d.path().join("launched.toml"), launched).expect("write");
    let out = run_virtual(d.path(), "launched.toml", "launched", &instance("plant-launched"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("[launch] slave-plant pid "), "{err}");
    assert!(err.contains("plant: moved through 3000 of 3000 ticks (0 held"), "{err}");
    for csv in ["master.csv", "slave.csv"] {
        let got = std::fs::read(d.path().join("launched").join(csv)).expect("csv");
        let want = std::fs::read(d.path().join("ref").join(csv)).expect("csv");
        assert!(got == want, "{csv} differs from the built-in plant's");
    }
    let s = read_summary(&d.path().join("launched").join("summary.json"));
    assert_eq!(s.outcome, RunOutcome::Completed);
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    let plant = s.plant.expect("plant");
    assert_eq!((plant.master.as_str(), plant.slave.as_str()), ("built-in", "mirror"));
    // A user's mirror for it would be a second plant on the same services.
    let mut cmd = teleop();
    cmd.current_dir(d.path()).args(["plant", "launched.toml", "--role", "slave"]);
    let o = run_with_watchdog(cmd, Duration::from_secs(30));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("slave.plant.launch = \"mirror\""), "{e}");
}

#[test]
fn a_silent_plant_fails_the_run_naming_it_and_keeps_every_tick() {
    let d = tempfile::tempdir().expect("tmp");
    let text = BASE.to_string() + "[slave.plant]\nkind = \"external\"\nwait_ms = 300.0\n";
    std::fs::write(d.path().join("silent.toml"), text).expect("write");
    let out = run_virtual(d.path(), "silent.toml", "o", &instance("plant-silent"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("slave's plant: no state for tick 0 from the outside plant within 300 ms"),
        "the error names the side, the tick and the wait: {err}"
    );
    let s = read_summary(&d.path().join("o").join("summary.json"));
    assert_eq!(s.outcome, RunOutcome::Faulted, "{:?}", s.faults);
    assert!(s.faults[0].cause.contains("slave's plant"), "{:?}", s.faults);
    assert_eq!(s.faults[0].t_s, None, "a virtual clock has no wall time of the fault");
    // The master's ticks up to the stop are all in its CSV.
    let (rows, _) = support::csv_table(&d.path().join("o").join("master.csv"));
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r.iter().all(|x| x.is_finite())));
}

#[test]
fn a_plant_that_holds_the_clock_past_the_grant_timeout_is_the_error_named() {
    // The slave waits 10.5 s for its plant, longer than a side waits for a
    // grant (10 s): the master must not fail first with "no grant".
    let d = tempfile::tempdir().expect("tmp");
    let text = BASE.to_string() + "[slave.plant]\nkind = \"external\"\nwait_ms = 10500.0\n";
    std::fs::write(d.path().join("long.toml"), text).expect("write");
    let out = run_virtual(d.path(), "long.toml", "o", &instance("plant-long"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("slave's plant: no state for tick 0 from the outside plant within 10500 ms"),
        "{err}"
    );
    assert!(!err.contains("no grant"), "{err}");
}

#[test]
fn a_mirror_for_a_side_that_drives_its_own_arm_is_refused() {
    let d = tempfile::tempdir().expect("tmp");
    std::fs::write(d.path().join("b.toml"), BASE).expect("write");
    let mut cmd = teleop();
    cmd.current_dir(d.path()).args([
        "plant",
        "b.toml",
        "--role",
        "slave",
        "--instance",
        &instance("plant-bi"),
    ]);
    let out = run_with_watchdog(cmd, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("slave.plant.kind = \"built-in\" in the scenario: allowed: \"external\""), "{err}");
}

/// The real-time tests run one at a time (two runs of three processes and a
/// plant on two cores would measure each other).
static REALTIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// 100 Hz (a 10 ms period: a loaded two-core machine's 3-8 ms stalls neither
/// hold a tick nor make a plant's state late) with the slave's plant outside.
fn rt_scenario(dir: &Path, name: &str, duration_s: f64) -> String {
    let text =
        format!("name = \"{name}\"\nduration_s = {duration_s}\nrate_hz = 100.0\n") + &external("slave");
    std::fs::write(dir.join(format!("{name}.toml")), text).expect("write");
    format!("{name}.toml")
}

/// `teleop run` of `scenario` in real time (SCHED_FIFO 50 where allowed, a
/// 9 ms release lead) into `out`.
fn realtime_run(dir: &Path, scenario: &str, out: &str, inst: &str) -> std::process::Command {
    let mut run = teleop();
    run.current_dir(dir).args(["run", scenario, "--out", out, "--instance", inst, "--no-plots", "--force"]);
    run.args(["--rt-priority", "50", "--release-lead-us", "9000"]);
    run
}

/// A real-time run of `scenario` (SCHED_FIFO 50 where allowed, a 9 ms release
/// lead) beside a mirror plant with `drill` flags; the run's output and the
/// plant's (status, stderr, stdout).
fn run_realtime(
    dir: &Path,
    scenario: &str,
    out: &str,
    drill: &[&str],
    kill_plant_after: Option<Duration>,
) -> (std::process::Output, Option<(std::process::ExitStatus, String, String)>) {
    let inst = instance(&format!("plant-rt-{out}"));
    let mut cmd = teleop();
    cmd.current_dir(dir).args([
        "plant",
        scenario,
        "--role",
        "slave",
        "--instance",
        &inst,
        "--rt-priority",
        "50",
    ]);
    cmd.args(drill);
    let mut mirror = Background::start(cmd);
    let run = realtime_run(dir, scenario, out, &inst);
    match kill_plant_after {
        None => {
            let o = run_with_watchdog(run, Duration::from_secs(90));
            (o, Some(mirror.wait(Duration::from_secs(30))))
        }
        Some(after) => {
            let r = Background::start(run);
            std::thread::sleep(after);
            mirror.child.kill().expect("kill the plant");
            let (status, err, stdout) = r.wait(Duration::from_secs(90));
            let o = std::process::Output { status, stdout: stdout.into_bytes(), stderr: err.into_bytes() };
            (o, None)
        }
    }
}

/// MODEL §7 "Real time" with the plant outside: a tick whose state came in
/// time computes what the built-in plant's tick computes, so the rows before
/// the first irregular tick (held, acting on a late sample, or on a late
/// state, either side) are `teleop sim`'s bit for bit. Up to three tries for
/// 1 000 such rows (a long stall early in a run leaves fewer).
#[test]
fn a_real_time_run_with_the_mirror_is_the_simulation_until_its_first_irregular_tick() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let sc = rt_scenario(d.path(), "mirror", 14.0);
    std::fs::write(d.path().join("built-in.toml"), "name = \"mirror\"\nduration_s = 14.0\nrate_hz = 100.0\n")
        .expect("write");
    let mut sim = teleop();
    sim.current_dir(d.path()).args(["sim", "built-in.toml", "--out", "sim", "--no-plots"]);
    let o = run_with_watchdog(sim, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut compared = Vec::new();
    for attempt in 0..3 {
        let out = format!("rt{attempt}");
        let (o, plant) = run_realtime(d.path(), &sc, &out, &[], None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (status, err, stdout) = plant.expect("the plant's end");
        assert!(status.success(), "the plant: {err}\n{stdout}");
        let s = read_summary(&d.path().join(&out).join("summary.json"));
        assert_eq!(s.outcome, RunOutcome::Completed);
        assert_eq!(s.plant.as_ref().map(|p| p.slave.as_str()), Some("external"));
        let slave = &s.safety.slave;
        // A late state is counted, and acted on only as the newest there.
        assert!(slave.plant_late_ticks <= 14, "{} of 1 400 ticks on a late state", slave.plant_late_ticks);
        assert!(!slave.events.iter().any(|e| e.kind.name() == "plant_lost"), "{:?}", slave.events);
        let timing = s.timing.as_ref().expect("timing");
        // The torque sent to the plant is a transport call (iceoryx2's one Rc
        // a sample): Teleop's own loop code allocates nothing.
        for (p, t) in timing.iter() {
            assert_eq!(t.end.loop_allocations, Some(0), "{p}: {t:?}");
        }
        let mut first = u64::MAX;
        for t in [&timing.master, &timing.slave] {
            let on = t.timeliness.as_ref().expect("timeliness");
            first = first.min(on.first_late_tick.unwrap_or(u64::MAX));
        }
        if let Some(e) = s.stalls.as_ref().and_then(|st| st.episodes.first()) {
            first = first.min((e.start_s * s.rate_hz).round() as u64);
        }
        if let Some(e) = slave.events.iter().find(|e| e.kind.name() == "plant_late") {
            first = first.min((e.t_s * s.rate_hz).round() as u64);
        }
        let identical = support::identical_rows_before(&d.path().join("sim"), &d.path().join(&out), first);
        compared.push(identical);
        if identical >= 1000 {
            break;
        }
    }
    println!("rows identical to teleop sim's, per attempt: {compared:?}");
    assert!(compared.iter().any(|&n| n >= 1000), "no run of three kept up for 1 000 ticks: {compared:?}");
}

/// The names of a side's events, in order.
fn kinds(s: &teleop_record::summary::SideSafety) -> Vec<&'static str> {
    s.events.iter().map(|e| e.kind.name()).filter(|k| *k != "torque_limited").collect()
}

/// Every number in a CSV is finite.
fn all_finite(dir: &Path) {
    for csv in ["master.csv", "slave.csv"] {
        let (rows, _) = support::csv_table(&dir.join(csv));
        assert!(!rows.is_empty(), "{csv}");
        assert!(rows.iter().all(|r| r.iter().all(|x| x.is_finite())), "{csv} holds a non-finite number");
    }
}

/// A plant that hangs for 1 s: the slave's states are late (`plant_late`),
/// past `link_timeout_ms` (50 ms) lost (`plant_lost`: its safe state, the
/// brake), and when they are on time again for `resume_after_ms` it
/// resumes; the run completes and every tick is a row.
#[test]
fn a_plant_that_stalls_for_a_second_is_late_then_lost_and_the_side_resumes() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let sc = rt_scenario(d.path(), "stall", 4.0);
    let (o, plant) = run_realtime(d.path(), &sc, "o", &["--stall-at-s", "1.0", "--stall-s", "1.0"], None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let (status, perr, pout) = plant.expect("the plant's end");
    assert!(status.success(), "the plant: {perr}\n{pout}");
    let s = read_summary(&d.path().join("o").join("summary.json"));
    assert_eq!(s.outcome, RunOutcome::Completed);
    let slave = &s.safety.slave;
    let k = kinds(slave);
    let at = |name: &str| k.iter().position(|x| *x == name).unwrap_or_else(|| panic!("no {name}: {k:?}"));
    assert!(at("plant_late") < at("plant_lost") && at("plant_lost") < at("resumed"), "{k:?}");
    // The drill's events (a loaded machine may make a state late before it).
    let t = |name: &str| {
        slave.events.iter().find(|e| e.kind.name() == name && e.t_s >= 0.99).map(|e| e.t_s).expect(name)
    };
    assert!((0.99..1.1).contains(&t("plant_late")), "late at {}", t("plant_late"));
    assert!(
        (t("plant_lost") - t("plant_late") - 0.05).abs() < 0.015,
        "lost {} s after late",
        t("plant_lost") - t("plant_late")
    );
    assert!((2.0..2.5).contains(&t("resumed")), "resumed at {}", t("resumed"));
    assert!(slave.plant_late_ticks >= 95, "{} ticks on a late state", slave.plant_late_ticks);
    assert!(slave.max_plant_late_ms.is_some_and(|ms| ms >= 950.0), "{:?}", slave.max_plant_late_ms);
    assert!(slave.time_in_safe_state_s >= 0.9, "{}", slave.time_in_safe_state_s);
    assert_eq!(slave.ended_in, teleop_common::safety::Mode::Tracking);
    assert_eq!(s.ticks, 400);
    all_finite(&d.path().join("o"));
    // The printed table says it too.
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("slave   plant  "), "{printed}");
}

/// A plant that dies: the slave loses it for good and stays in its safe
/// state; the run says so in its exit code (4: a side never resumed) and
/// keeps every tick.
#[test]
fn a_plant_that_dies_leaves_the_side_safe_to_the_end_with_every_tick_recorded() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let sc = rt_scenario(d.path(), "dies", 3.0);
    let (o, _) = run_realtime(d.path(), &sc, "o", &[], Some(Duration::from_millis(2500)));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    let s = read_summary(&d.path().join("o").join("summary.json"));
    let slave = &s.safety.slave;
    let k = kinds(slave);
    assert!(k.contains(&"plant_late") && k.contains(&"plant_lost") && !k.contains(&"resumed"), "{k:?}");
    assert_eq!(slave.ended_in, teleop_common::safety::Mode::LinkLost);
    assert_eq!(s.ticks, 300);
    all_finite(&d.path().join("o"));
}

/// A plant the launcher started dies (SIGKILL) under `on_fault = "hold"`: the
/// launcher restarts it, the new mirror rejoins with the arm where the slave
/// last saw it (no jump in the slave's `q`), the slave's states are late (and
/// lost, if the restart took longer than `link_timeout_ms`, then resumed), the
/// run goes on to its last tick and its exit code and summary say so.
#[test]
fn a_launched_plant_that_dies_is_restarted_and_rejoins_where_the_arm_was() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let text = "name = \"rejoin\"\nduration_s = 4.0\nrate_hz = 100.0\n[safety]\non_fault = \"hold\"\n"
        .to_string()
        + &external("slave")
        + "launch = \"mirror\"\n";
    std::fs::write(d.path().join("rejoin.toml"), text).expect("write");
    let run = realtime_run(d.path(), "rejoin.toml", "o", &instance("plant-rejoin"));
    let mut run = Background::start(run);
    let pid = run.pid_of("slave-plant");
    run.wait_for_line("[launch] start:", Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(1600));
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL).expect("kill");
    let (status, err, _) = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "a restarted fault is still a fault:\n{err}");
    assert!(
        err.contains("the slave-plant process ended with signal SIGKILL: restarting it (1 of 3)"),
        "{err}"
    );
    assert!(err.contains("restarted: rejoining the run where the side last saw the arm"), "{err}");
    let s = read_summary(&d.path().join("o").join("summary.json"));
    assert_eq!(s.outcome, RunOutcome::Faulted);
    assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
    assert!(
        s.faults[0].cause.contains("slave-plant") && s.faults[0].cause.contains("restarted"),
        "{:?}",
        s.faults
    );
    assert_eq!(s.ticks, 400);
    let slave = &s.safety.slave;
    let k = kinds(slave);
    assert!(k.contains(&"plant_late"), "{k:?}");
    if let Some(lost) = k.iter().position(|x| *x == "plant_lost") {
        assert!(k[lost..].contains(&"resumed"), "{k:?}");
    }
    assert_eq!(slave.ended_in, teleop_common::safety::Mode::Tracking);
    all_finite(&d.path().join("o"));
    // The new plant took the arm where the slave saw it: a restart from the
    // initial state would jump by the distance below.
    let (rows, _) = support::csv_table(&d.path().join("o").join("slave.csv"));
    assert_eq!(rows.len(), 400);
    let at_kill = &rows[(1.6 * 100.0) as usize];
    let from_initial =
        (at_kill[1] - 0.1 * std::f64::consts::PI).abs().max((at_kill[2] - 0.12 * std::f64::consts::PI).abs());
    assert!(
        from_initial > 0.2,
        "the arm must have moved off its initial state for the test to mean something"
    );
    let step =
        rows.windows(2).map(|w| (w[1][1] - w[0][1]).abs().max((w[1][2] - w[0][2]).abs())).fold(0.0, f64::max);
    assert!(step < 0.05, "the slave's q jumped {step} rad in one tick");
}

/// A plant that returns NaN: the slave's guard catches it, the side faults
/// (its safe state for the rest of the run) and nothing non-finite is applied,
/// published or recorded.
#[test]
fn a_plant_that_returns_nan_faults_the_side_and_nothing_non_finite_is_recorded() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let sc = rt_scenario(d.path(), "nan", 2.0);
    let (o, _) = run_realtime(d.path(), &sc, "o", &["--nan-at-s", "1.0"], None);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a fault is never silent: {err}");
    let s = read_summary(&d.path().join("o").join("summary.json"));
    assert_eq!(s.outcome, RunOutcome::Faulted, "{:?}", s.faults);
    let slave = &s.safety.slave;
    let nf = slave.events.iter().find(|e| e.kind.name() == "non_finite").expect("non_finite");
    assert!(nf.detail.contains("state"), "{}", nf.detail);
    assert!((nf.t_s - 1.0).abs() < 0.011, "caught at {}", nf.t_s);
    let cause = "the slave side caught a non-finite state (q, q', q'') from its outside plant";
    assert!(s.faults.iter().any(|f| f.cause.starts_with(cause)), "{:?}", s.faults);
    all_finite(&d.path().join("o"));
}

/// A run stopped early (SIGINT to `teleop run`): its side announces STOPPED and
/// the mirror ends with it, saying so (exit 1: it did not move through every
/// tick), instead of waiting `--idle-s` (10 s) for torques that cannot come.
#[test]
fn the_mirror_ends_with_a_side_that_stopped_early() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let d = tempfile::tempdir().expect("tmp");
    let sc = rt_scenario(d.path(), "stopped", 30.0);
    let inst = instance("plant-stopped");
    let mut cmd = teleop();
    cmd.current_dir(d.path()).args(["plant", &sc, "--role", "slave", "--instance", &inst]);
    let mirror = Background::start(cmd);
    let mut run = teleop();
    run.current_dir(d.path()).args(["run", &sc, "--out", "o", "--instance", &inst, "--no-plots"]);
    let mut run = Background::start(run);
    run.wait_for_line("[launch] start:", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    let pid = nix::unistd::Pid::from_raw(run.child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let (_, err, _) = run.wait(Duration::from_secs(30));
    let t0 = std::time::Instant::now();
    let (status, perr, stdout) = mirror.wait(Duration::from_secs(8));
    assert_eq!(status.code(), Some(1), "{perr}\n{stdout}\nthe run: {err}");
    assert!(stdout.contains("plant: the slave stopped at tick "), "{stdout}");
    assert!(t0.elapsed() < Duration::from_secs(5), "the mirror took {:?} to end", t0.elapsed());
}
