//! Outside plants (issue 27): the mirror plant (`teleop plant`, the built-in
//! arm as its own process) gives the built-in plant's run bit for bit in
//! virtual time, on either side; a silent plant fails the run naming it, with
//! every tick so far recorded; the real-time clock refuses an outside plant.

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
            assert!(stdout.contains("held 3000 of 3000 ticks"), "{name}: {stdout}");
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

#[test]
fn the_real_time_clock_refuses_an_outside_plant_naming_the_field() {
    let d = tempfile::tempdir().expect("tmp");
    std::fs::write(d.path().join("rt.toml"), BASE.to_string() + &external("master")).expect("write");
    let mut cmd = teleop();
    cmd.current_dir(d.path()).args(["run", "rt.toml", "--out", "o", "--instance", &instance("plant-rt")]);
    let out = run_with_watchdog(cmd, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("master.plant.kind = \"external\" with --clock realtime: allowed:"), "{err}");
    assert!(!d.path().join("o").exists(), "nothing is written for a refused run");
}
