//! A corpus of bad inputs (issue 11), each tried on the real `teleop` binary the
//! way a new user or a hostile tester would: the command must exit 2 (or the
//! code given), say what is wrong naming the field, flag or file, never panic
//! or abort, and start and write nothing (no `runs/`, no `--out` directory, no
//! process).

mod support;

use std::time::Duration;

use support::{run_with_watchdog, teleop};

/// `(what, scenario text or "" for none, extra arguments, a phrase the error must hold)`.
type Case = (&'static str, &'static str, &'static [&'static str], &'static str);

const SCENARIO_CASES: &[Case] = &[
    (
        "an endless run",
        "duration_s = 1e308",
        &[],
        "duration_s = 1e308: allowed: a finite number > 0 and <= 86400",
    ),
    ("a billion-second run", "duration_s = 1e9", &[], "duration_s = 1000000000"),
    ("a zero-length run", "duration_s = 0", &[], "duration_s = 0"),
    (
        "a gigahertz loop",
        "rate_hz = 1e9",
        &[],
        "rate_hz = 1000000000: allowed: a finite number from 1 to 10000",
    ),
    ("a sub-hertz loop", "rate_hz = 0.5", &[], "rate_hz = 0.5"),
    (
        "a delay of days",
        "[network]\ntm_s = 1e6",
        &[],
        "network.tm_s = 1000000: allowed: a finite number from 0 to 60",
    ),
    ("an infinite-ish delay", "[network]\ntm_s = 1e308", &[], "network.tm_s = 1e308"),
    ("a negative delay", "[network]\nts_s = -1", &[], "network.ts_s = -1"),
    (
        "a planet for a link",
        "[slave.arm]\nm1_kg = 1e308",
        &[],
        "slave.arm.m1_kg = 1e308: allowed: a finite number > 0 and <= 1000",
    ),
    ("a massless link", "[master.arm]\nm2_kg = 0", &[], "master.arm.m2_kg = 0"),
    ("a 10 km link", "[master.arm]\nl1_m = 1e4", &[], "master.arm.l1_m = 10000"),
    ("gravity of a star", "[master.arm]\ng0_m_s2 = 1e3", &[], "master.arm.g0_m_s2 = 1000"),
    ("an angle of 1e308 rad", "[master]\ninitial_q_rad = 1e308", &[], "master.initial_q_rad"),
    ("a joint at 1e4 rad/s", "[slave]\ninitial_qd_rad_s = [1e4, 0]", &[], "slave.initial_qd_rad_s"),
    (
        "a push of 1e308 N m",
        "[master.human]\nkind = \"paper\"\namplitude_nm = 1e308",
        &[],
        "master.human.amplitude_nm = 1e308",
    ),
    (
        "a constant push of 2e4 N m",
        "[master.human]\nkind = \"constant\"\ntorque_nm = 2e4",
        &[],
        "master.human.torque_nm",
    ),
    (
        "a megahertz sinusoid",
        "[master.human]\nkind = \"sinusoid\"\namplitude_nm = 1\nfrequency_hz = 1e6",
        &[],
        "master.human.frequency_hz = 1000000",
    ),
    (
        "a phase of 1e3 rad",
        "[master.human]\nkind = \"sinusoid\"\namplitude_nm = 1\nfrequency_hz = 1\nphase_rad = 1e3",
        &[],
        "master.human.phase_rad = 1000",
    ),
    (
        "a step before time began",
        "[master.human]\nkind = \"step\"\nat_s = -1\nbefore_nm = 0\nafter_nm = 1",
        &[],
        "master.human.at_s = -1",
    ),
    (
        "a wall of 1e9 N m/rad",
        "[slave.environment]\nkind = \"wall\"\njoint = 1\nposition_rad = 0.5\nstiffness_nm_per_rad = 1e9",
        &[],
        "slave.environment.stiffness_nm_per_rad = 1000000000",
    ),
    (
        "a wall at 100 rad",
        "[slave.environment]\nkind = \"wall\"\njoint = 1\nposition_rad = 100\nstiffness_nm_per_rad = 100",
        &[],
        "slave.environment.position_rad = 100",
    ),
    ("Coulomb friction of 1e5 N m", "[master.arm]\ncoulomb_nm = 1e5", &[], "master.arm.coulomb_nm"),
    (
        "viscous friction of 1e5",
        "[slave.arm]\nviscous_nms_per_rad = 1e5",
        &[],
        "slave.arm.viscous_nms_per_rad",
    ),
    ("a disturbance gain of 1e9", "[master.arm]\ndisturbance_gain = 1e9", &[], "master.arm.disturbance_gain"),
    ("a surface gain of 1e9", "[master.controller.surface]\na1 = 1e9", &[], "master.controller.surface.a1"),
    (
        "a surface exponent of 200",
        "[slave.controller.surface]\ng1 = 200",
        &[],
        "slave.controller.surface.g1 = 200",
    ),
    ("a PD gain of 1e9", "[master.controller.pd]\nl = 1e9", &[], "master.controller.pd.l"),
    ("a zero adaptive gain", "[master.controller.adaptive]\nk1 = 0", &[], "master.controller.adaptive.k1"),
    ("a hundred thousand substeps", "substeps = 100000", &[], "substeps = 100000"),
    (
        "a delay given twice (m2s)",
        "[network]\ntm_s = 0.2\nm2s = \"lan\"",
        &[],
        "network.tm_s or network.m2s, not both",
    ),
    (
        "a delay given twice (s2m)",
        "[network]\nts_s = 0.2\ns2m = \"lan\"",
        &[],
        "network.ts_s or network.s2m, not both",
    ),
    ("a link timeout of days", "[safety]\nlink_timeout_ms = 1e9", &[], "safety.link_timeout_ms = 1000000000"),
    ("a negative restart count", "[safety]\nmax_restarts = -1", &[], "safety.max_restarts = -1"),
    (
        "a drill after the end",
        "[[faults]]\nat_s = 1e9\nkind = \"nan\"\ntarget = \"slave\"",
        &[],
        "faults[0].at_s",
    ),
    ("an unknown drill", "[[faults]]\nat_s = 1\nkind = \"melt\"\ntarget = \"slave\"", &[], "faults[0].kind"),
    ("an unknown key", "durations = 3", &[], "line 1: unknown key `durations`"),
    ("a typo of a key", "duraton_s = 3", &[], "did you mean `duration_s`?"),
    (
        "fuzzy weights of 1e308",
        "[slave.controller.adaptive]\ntheta0 = [[1e308, 0, 0, 0, 0], [0, 0, 0, 0, 0]]",
        &[],
        "slave.controller.adaptive.theta0 = 1e308: allowed: every weight a finite number from -1000000 to 1000000",
    ),
    (
        "a blackout of 1e308 s",
        "[[faults]]\nat_s = 1\nkind = \"blackout\"\nduration_s = 1e308\ntarget = \"m2s\"",
        &[],
        "faults[0].duration_s = 1e308",
    ),
    (
        "a switch after the end",
        "[[channel.schedule]]\nat_s = 1e308\nm2s = \"lan\"",
        &[],
        "channel.schedule[0].at_s = 1e308: allowed: a time from 0 s to before the run's end (6 s)",
    ),
    (
        "a wall's key on a free environment",
        "[slave.environment]\nkind = \"free\"\nstiffness_nm_per_rad = 3",
        &[],
        "slave.environment.stiffness_nm_per_rad: line 3: unknown key",
    ),
    (
        "a key on no push at all",
        "[master.human]\nkind = \"none\"\namplitude_nm = 3",
        &[],
        "master.human.amplitude_nm",
    ),
    (
        "a typo deep in a table",
        "[master.controller.surface]
g1 = 4.0
g3 = 1.0",
        &[],
        "at master.controller.surface.g3: line 3: unknown key `g3`",
    ),
    ("a word for a number", "rate_hz = \"fast\"", &[], "rate_hz"),
    ("malformed TOML", "rate_hz = = 3", &[], "s.toml"),
    ("a name with a space", "name = \"my run\"", &[], "name = \"my run\""),
    ("a missing human CSV", "[master.human]\nkind = \"csv\"\npath = \"nope.csv\"", &[], "nope.csv"),
    ("a missing profile", "[network]\nm2s = \"no-such-profile\"", &[], "no-such-profile"),
];

const FLAG_CASES: &[Case] = &[
    ("--tm of days", "", &["--tm", "1e6"], "--tm = 1000000: allowed: a delay from 0 to 60 s"),
    ("--tm not a time", "", &["--tm", "abc"], "a delay in seconds or with a unit"),
    ("--tm with a bad unit", "", &["--tm", "3 parsecs"], "a delay in seconds or with a unit"),
    ("--ts negative", "", &["--ts", "-0.5"], "--ts = -0.5"),
    ("--tm beside --profile", "", &["--tm", "0.2", "--profile", "wan-jitter"], "--tm or --profile, not both"),
    ("--ts beside --profile", "", &["--ts", "0.2", "--profile", "lan"], "--ts or --profile, not both"),
    ("an unknown --profile", "", &["--profile", "nonexistent-profile"], "nonexistent-profile"),
    ("an unknown --controller", "", &["--controller", "lqr"], "'lqr' is not a controller"),
    ("a link timeout under two periods", "", &["--link-timeout-ms", "0.5"], "--link-timeout-ms = 0.5"),
    ("a link timeout of days", "", &["--link-timeout-ms", "1e9"], "--link-timeout-ms = 1000000000"),
    ("a missing scenario file", "", &["missing.toml"], "missing.toml"),
];

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("tmp")
}

/// Runs `teleop <command> [s.toml] <args>` in a fresh directory and checks the
/// refusal.
fn refused(command: &[&str], case: &Case, code: i32) {
    let (what, toml, args, needle) = case;
    let dir = tmp();
    let mut c = teleop();
    c.current_dir(dir.path()).args(command);
    if !toml.is_empty() {
        std::fs::write(dir.path().join("s.toml"), toml).expect("write");
        c.arg("s.toml");
    }
    let out_dir = dir.path().join("out");
    c.args(*args).arg("--out").arg(&out_dir);
    if (command[0] == "run" || command[0] == "soak") && !args.iter().any(|a| a.starts_with("--instance")) {
        c.arg("--instance").arg(support::instance("bad"));
    }
    let o = run_with_watchdog(c, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{command:?} {what}: exit code; stderr:\n{err}");
    assert!(err.contains(needle), "{command:?} {what}: stderr lacks {needle:?}:\n{err}");
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "{command:?} {what}: {err}");
    // One cause per line, never the same cause twice in a row.
    for line in err.lines() {
        let parts: Vec<&str> = line.split(": ").collect();
        assert!(parts.windows(2).all(|w| w[0] != w[1]), "{command:?} {what}: a cause repeated: {line}");
    }
    assert!(!out_dir.exists(), "{command:?} {what}: --out was created");
    assert!(!dir.path().join("runs").exists(), "{command:?} {what}: runs/ was created");
    assert!(!err.contains("[launch] channel pid"), "{command:?} {what}: a process was started");
}

#[test]
fn bad_scenarios_are_refused_by_sim_run_and_soak_alike() {
    for case in SCENARIO_CASES {
        refused(&["sim"], case, 2);
    }
    // run and soak validate the same scenario before anything starts (a few
    // of each kind; all of them go through the one validator).
    for case in &SCENARIO_CASES[..8] {
        refused(&["run"], case, 2);
        refused(&["soak", "--duration", "1s"], case, 2);
    }
}

#[test]
fn bad_flags_are_refused() {
    for case in FLAG_CASES {
        refused(&["sim"], case, 2);
    }
    for case in &FLAG_CASES[..6] {
        refused(&["run"], case, 2);
    }
    for case in [
        ("a soak of 1e9 s", "", &["--duration", "1000000000s"][..], "--duration = 1000000000 s"),
        ("a zero soak", "", &["--duration", "0s"][..], "--duration"),
        ("a gigahertz soak", "", &["--duration", "1s", "--rate", "1e9"][..], "--rate = 1000000000"),
        (
            "a bad instance",
            "",
            &["--duration", "1s", "--instance=-x"][..],
            "beginning with a letter or digit",
        ),
    ] {
        let c: Case = (case.0, case.1, case.2, case.3);
        refused(&["soak"], &c, 2);
    }
    refused(&["run"], &("a bad instance", "", &["--instance=-x"], "beginning with a letter or digit"), 2);
}

#[test]
fn a_run_that_cannot_fit_on_the_disk_is_refused_before_it_starts() {
    let toml = "duration_s = 86400\nrate_hz = 10000\n";
    refused(&["sim", "--controller", "all"], &("a day at 10 kHz", toml, &[], "GB of disk"), 2);
    refused(&["run"], &("a day at 10 kHz", toml, &[], "GB of disk"), 2);
}

#[test]
fn a_non_empty_out_is_refused_unless_forced() {
    let dir = tmp();
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("notes.txt"), "mine").expect("write");
    let mut c = teleop();
    c.args(["sim", "--out"]).arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not empty") && err.contains("--force"), "{err}");
    assert!(!out.join("master.csv").exists());
    let mut c = teleop();
    c.args(["sim", "--force", "--out"]).arg(&out);
    let o = run_with_watchdog(c, Duration::from_secs(60));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("master.csv").exists());
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).expect("kept"), "mine");
}

#[test]
fn delays_take_units_on_the_command_line() {
    let dir = tmp();
    for (arg, want) in [("600ms", 0.6), ("0.25s", 0.25), ("0.1", 0.1)] {
        let out = dir.path().join(arg.replace('.', "_"));
        let mut c = teleop();
        c.args(["sim", "--tm", arg, "--out"]).arg(&out);
        let o = run_with_watchdog(c, Duration::from_secs(60));
        assert!(o.status.success(), "{arg}: {}", String::from_utf8_lossy(&o.stderr));
        let s = support::read_summary(&out.join("summary.json"));
        let c = s.network.m2s.segments[0].configured.as_ref().expect("configured");
        assert_eq!(c.base_delay_min_ms, want * 1e3, "{arg}");
    }
}

#[test]
fn report_says_what_a_directory_is_not() {
    let dir = tmp();
    for (target, needle) in [
        (dir.path().join("nowhere"), "no such directory"),
        (dir.path().to_path_buf(), "not a Teleop sim, run, soak or sweep directory"),
    ] {
        let mut c = teleop();
        c.arg("report").arg(&target);
        let o = run_with_watchdog(c, Duration::from_secs(60));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{}: {err}", target.display());
        assert!(!err.contains("panicked"));
    }
    assert!(std::fs::read_dir(dir.path()).expect("dir").next().is_none(), "report wrote something");
}

#[test]
fn profiles_out_of_range_are_refused() {
    let dir = tmp();
    for (name, text, needle) in [
        ("huge.toml", "name = \"huge\"\n[delay]\nkind = \"constant\"\nms = 1e8\n", "delay.ms = 100000000"),
        (
            "typo.toml",
            "[delay]\nkind = \"constant\"\nms = 10\n[jitter]\ndistribution = \"normal\"\njiter_ms = 3\n",
            "at jitter.jiter_ms: line 6: unknown key `jiter_ms`",
        ),
        (
            "typo.toml",
            "[delay]\nkind = \"constant\"\nms = 10\n[jitter]\ndistribution = \"normal\"\njiter_ms = 3\n",
            "did you mean `jitter_ms`?",
        ),
        (
            "lossless.toml",
            "[delay]\nkind = \"constant\"\nms = 10\n[loss]\nmodel = \"none\"\np = 0.3\n",
            "at loss.p: line 6: unknown key `p`",
        ),
        (
            "jitter.toml",
            "name = \"jitter\"\n[delay]\nkind = \"constant\"\nms = 10\n[jitter]\ndistribution = \"normal\"\njitter_ms = 1e9\n",
            "jitter.jitter_ms",
        ),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        let mut c = teleop();
        c.current_dir(dir.path()).args(["sim", "--profile"]).arg(&p).arg("--out").arg(dir.path().join("o"));
        let o = run_with_watchdog(c, Duration::from_secs(60));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        // The file is named, once.
        let file = p.display().to_string();
        assert!(err.contains(&format!("profile {file}:")), "{name}: the file is not named: {err}");
        assert_eq!(err.matches(needle).count(), 1, "{name}: the cause twice: {err}");
        assert!(!dir.path().join("o").exists());
    }
    // A live swap is validated by the same `Profile::load` in the channel's
    // control thread (tests/runtime.rs swaps to a bad file and sees it refused).
}

// ---------------------------------------------------------------------------
// Round two (issue 22): traces in time, no silent loss, runs that cannot be
// spliced, no overwrites, no panics on closed or full pipes.

/// `teleop ARGS` in `dir`: (exit code, stdout, stderr).
fn teleop_in(dir: &std::path::Path, args: &[&str]) -> (Option<i32>, String, String) {
    let mut c = teleop();
    c.current_dir(dir).args(args);
    let o = run_with_watchdog(c, Duration::from_secs(120));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "teleop {args:?} panicked: {err}");
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), err)
}

#[test]
fn bad_traces_are_refused_naming_the_row() {
    let dir = tmp();
    for (csv, needle) in [
        (
            "0.0,38.2,0\n0.1,39.0,0\n",
            "a header row t_s,delay_ms[,lost] first; the first row is \"0.0,38.2,0\"",
        ),
        ("t_s,delay_ms\n0.0,10\n0.2,10\n0.1,10\n", "row 3 has t_s = 0.1 after 0.2 in row 2"),
        ("t_s,delay_ms\n0.0,10\n0.0,12\n", "row 2 has t_s = 0 after 0 in row 1"),
        ("t_s,delay_ms\n-1.0,10\n", "t_s finite and >= 0; row 1 has t_s = -1"),
    ] {
        std::fs::write(dir.path().join("t.csv"), csv).expect("write");
        std::fs::write(dir.path().join("p.toml"), "[trace]\npath = \"t.csv\"\n").expect("write");
        let (code, _, err) =
            teleop_in(dir.path(), &["sim", "--profile", "p.toml", "--out", "o", "--no-plots"]);
        assert_eq!(code, Some(2), "{csv:?}: {err}");
        assert!(err.contains("trace.path") && err.contains(needle), "{csv:?}: {err}");
        assert!(!dir.path().join("o").exists());
    }
}

#[test]
fn a_trace_replays_at_its_recorded_pace() {
    // One row a second, the delay stepping up only at 5 s. Replayed per
    // sample (the old bug) the 1 kHz run met the step at its sixth tick.
    let dir = tmp();
    let d = dir.path();
    std::fs::write(d.join("t.csv"), "t_s,delay_ms\n0,10\n1,10\n2,10\n3,10\n4,10\n5,300\n").expect("write");
    std::fs::write(d.join("p.toml"), "[trace]\npath = \"t.csv\"\n").expect("write");
    let (code, _, err) = teleop_in(d, &["sim", "--profile", "p.toml", "--out", "o", "--no-plots"]);
    assert!(matches!(code, Some(0 | 4)), "{err}");
    let s = support::read_summary(&d.join("o/summary.json"));
    let a = s.network.m2s.segments[0].achieved.delay_ms.as_ref().expect("achieved");
    // Four seconds at 10 ms, one rising to 300 ms, the last second at 300.
    assert!((a.p50 - 10.0).abs() < 1.0, "p50 {} ms: the trace ran faster than recorded", a.p50);
    assert!(a.max > 250.0, "max {} ms: the step at 5 s never came", a.max);
    // The shipped example: one row per 100 ms, 600 rows, a minute.
    let (code, out, err) = teleop_in(d, &["profile", "show", "trace-replay"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("trace of 600 rows over 60.0 s, looped"), "{out}");
}

#[test]
fn from_ping_writes_only_what_the_loader_takes_and_never_overwrites() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(
        d.join("neg.txt"),
        "64 bytes from h: icmp_seq=1 ttl=57 time=20 ms\n64 bytes from h: icmp_seq=2 ttl=57 time=-3 ms\n",
    )
    .expect("write");
    let (code, _, err) = teleop_in(d, &["profile", "from-ping", "neg.txt", "--out", "t.csv"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("line 2: time=-3 ms"), "{err}");
    assert!(!d.join("t.csv").exists());
    std::fs::write(
        d.join("ok.txt"),
        "[10.0] 64 bytes from h: icmp_seq=1 ttl=57 time=20 ms\n[10.5] 64 bytes from h: icmp_seq=3 ttl=57 time=22 ms\n",
    )
    .expect("write");
    std::fs::write(d.join("mine.csv"), "keep me").expect("write");
    let (code, _, err) = teleop_in(d, &["profile", "from-ping", "ok.txt", "--out", "mine.csv"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--out mine.csv: exists") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(d.join("mine.csv")).expect("kept"), "keep me");
    let (code, _, err) = teleop_in(d, &["profile", "from-ping", "ok.txt", "--out", "ok.txt", "--force"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is the input"), "{err}");
    let (code, _, err) = teleop_in(d, &["profile", "from-ping", "ok.txt", "--out", "t.csv"]);
    assert_eq!(code, Some(0), "{err}");
    // The trace it wrote loads as a profile.
    std::fs::write(d.join("p.toml"), "[trace]\npath = \"t.csv\"\n").expect("write");
    let (code, _, err) = teleop_in(d, &["profile", "show", "./p.toml"]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn export_never_overwrites_without_force_nor_the_runs_own_files() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(d.join("short.toml"), "duration_s = 0.2\n").expect("write");
    let (code, _, err) = teleop_in(d, &["sim", "short.toml", "--out", "s", "--no-plots"]);
    assert_eq!(code, Some(0), "{err}");
    let before = std::fs::read(d.join("s/master.csv")).expect("csv");
    let (code, _, err) = teleop_in(d, &["export", "s", "--mcap", "s/master.csv", "--force"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("one of the run's own files"), "{err}");
    assert_eq!(std::fs::read(d.join("s/master.csv")).expect("csv"), before, "the input was written over");
    std::fs::write(d.join("old.mcap"), "mine").expect("write");
    let (code, _, err) = teleop_in(d, &["export", "s", "--mcap", "old.mcap"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--mcap old.mcap: exists"), "{err}");
    assert_eq!(std::fs::read_to_string(d.join("old.mcap")).expect("kept"), "mine");
    let (code, _, err) = teleop_in(d, &["export", "s", "--mcap", "old.mcap", "--force"]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn a_full_stdout_never_panics_and_keeps_the_exit_code() {
    let dir = tmp();
    std::fs::write(dir.path().join("short.toml"), "duration_s = 0.2\n").expect("write");
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    for (args, code) in [
        (&["sim", "short.toml", "--out", "a", "--no-plots"][..], 0),
        (&["profile", "list"][..], 0),
        (&["profile", "show", "lan"][..], 0),
    ] {
        let mut c = teleop();
        c.current_dir(dir.path()).args(args).stdout(full.try_clone().expect("dup"));
        let o = run_with_watchdog(c, Duration::from_secs(60));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // The results still went to their files.
    assert!(dir.path().join("a/summary.json").exists());
}

#[test]
fn watch_without_a_terminal_refuses_pointing_at_headless() {
    let dir = tmp();
    let (code, _, err) = teleop_in(dir.path(), &["watch", "--instance", &support::instance("notty")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("stdout is not one") && err.contains("--headless"), "{err}");
}

#[test]
fn foxglove_refuses_bad_flags_naming_them() {
    let dir = tmp();
    let inst = support::instance("foxbad");
    for (args, want) in [
        (vec!["--rate-hz", "0"], "--rate-hz = 0: allowed: more than 0"),
        (vec!["--rate-hz", "NaN"], "--rate-hz = NaN"),
        (vec!["--backlog", "0"], "--backlog = 0: allowed: at least 1"),
        (vec!["--host", "no such host", "--port", "0"], "--host no such host --port 0"),
        (vec!["missing.toml"], "missing.toml"),
    ] {
        let mut all = vec!["foxglove", "--instance", inst.as_str()];
        all.extend(&args);
        let (code, _, err) = teleop_in(dir.path(), &all);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let (code, _, err) = teleop_in(dir.path(), &["foxglove", "--instance", "no/slash"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no/slash"), "{err}");
}

#[test]
fn a_link_lost_to_the_end_is_not_all_resumed() {
    let dir = tmp();
    std::fs::write(
        dir.path().join("dead.toml"),
        "[delay]\nkind = \"constant\"\nms = 100\n[loss]\nmodel = \"bernoulli\"\np = 1.0\n",
    )
    .expect("write");
    let (code, _, err) =
        teleop_in(dir.path(), &["sim", "--profile", "dead.toml", "--out", "o", "--no-plots"]);
    assert_eq!(code, Some(4), "{err}");
    assert!(err.contains("not all resumed") && err.contains("slave ended in link_lost"), "{err}");
    assert!(!err.contains("all resumed;"), "{err}");
    let s = support::read_summary(&dir.path().join("o/summary.json"));
    assert_eq!(s.safety.slave.ended_in, teleop_common::safety::Mode::LinkLost);
}

#[test]
fn a_queue_that_would_not_fit_in_memory_is_refused_before_anything_starts() {
    let toml = "duration_s = 86400\nrate_hz = 1000\n[[faults]]\nkind = \"freeze\"\ntarget = \"channel\"\nat_s = 1\nduration_s = 80000\n";
    refused(&["run"], &("a freeze of most of a day", toml, &[], "m2s queue would need room for"), 2);
}

#[test]
fn values_refused_in_a_scenario_are_refused_on_the_command_line() {
    refused(
        &["run"],
        &(
            "a spin of 20 ms",
            "",
            &["--spin-us", "20000"],
            "--spin-us = 20000: allowed: a spin window from 0 to 10000 µs",
        ),
        2,
    );
    refused(&["run"], &("two CPUs", "", &["--cpu", "0,1"], "--cpu = 0,1: allowed: one CPU"), 2);
    let dir = tmp();
    std::fs::write(dir.path().join("push.csv"), "t_s,tau\n0,1e300\n1,0\n").expect("write");
    std::fs::write(dir.path().join("s.toml"), "[master.human]\nkind = \"csv\"\npath = \"push.csv\"\n")
        .expect("write");
    let (code, _, err) = teleop_in(dir.path(), &["sim", "s.toml", "--out", "o"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("master.human.path") && err.contains("row 1 has 1e300"), "{err}");
    let mut c = teleop();
    c.current_dir(dir.path()).args(["profile", "list"]).env("TELEOP_PROFILES", dir.path().join("missing"));
    let o = run_with_watchdog(c, Duration::from_secs(30));
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a directory"));
}

#[test]
fn report_refuses_logs_of_two_runs_and_uses_the_runs_own_scenario() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), "duration_s = 0.3\n").expect("write");
    for (out, inst) in [("r1", "splice1"), ("r2", "splice2")] {
        let (code, _, err) = teleop_in(
            d,
            &[
                "run",
                "s.toml",
                "--clock",
                "virtual",
                "--no-plots",
                "--instance",
                &support::instance(inst),
                "--out",
                out,
            ],
        );
        assert_eq!(code, Some(0), "{err}");
    }
    let a = support::read_summary(&d.join("r1/summary.json"));
    let b = support::read_summary(&d.join("r2/summary.json"));
    assert!(a.run_id.is_some() && a.run_id != b.run_id, "{:?} {:?}", a.run_id, b.run_id);
    // The scenario changes after the run: report reads the run's copy.
    std::fs::write(d.join("s.toml"), "duration_s = 0.8\n").expect("write");
    let (code, _, err) = teleop_in(d, &["report", "r1"]);
    assert_eq!(code, Some(0), "{err}");
    let again = support::read_summary(&d.join("r1/summary.json"));
    assert_eq!(again.ticks, 300, "report re-read the changed scenario");
    // Master and slave swapped: refused, naming what the header says.
    std::fs::rename(d.join("r1/master.tlog"), d.join("r1/m.tlog")).expect("mv");
    std::fs::rename(d.join("r1/slave.tlog"), d.join("r1/master.tlog")).expect("mv");
    std::fs::rename(d.join("r1/m.tlog"), d.join("r1/slave.tlog")).expect("mv");
    let (code, _, err) = teleop_in(d, &["report", "r1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("master.tlog: the slave's log (its header says process slave)"), "{err}");
    std::fs::rename(d.join("r1/slave.tlog"), d.join("r1/m.tlog")).expect("mv");
    std::fs::rename(d.join("r1/master.tlog"), d.join("r1/slave.tlog")).expect("mv");
    std::fs::rename(d.join("r1/m.tlog"), d.join("r1/master.tlog")).expect("mv");
    // A slave log of the other run is refused, naming both.
    std::fs::copy(d.join("r2/slave.tlog"), d.join("r1/slave.tlog")).expect("copy");
    let (code, _, err) = teleop_in(d, &["report", "r1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("slave.tlog belongs to run") && err.contains("files of two runs are never mixed"),
        "{err}"
    );
    // So is a restart log of another run (a missing r1 does not hide an r2).
    std::fs::copy(d.join("r2/master.tlog"), d.join("r1/master.r2.tlog")).expect("copy");
    let (code, _, err) = teleop_in(d, &["report", "r1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("master.r2.tlog belongs to run"), "{err}");
    // A new run with --force into that directory leaves no file of the old one.
    let inst = support::instance("splice3");
    let (code, _, err) = teleop_in(
        d,
        &["run", "s.toml", "--clock", "virtual", "--no-plots", "--instance", &inst, "--out", "r1", "--force"],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(!d.join("r1/master.r2.tlog").exists(), "a stale restart log survived --force");
    let (code, _, err) = teleop_in(d, &["report", "r1"]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn sweeps_refuse_axes_that_change_nothing_and_points_of_another_sweep() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(d.join("over.toml"), "profile = \"lan\"\n[axes]\n\"network.tm_s\" = [0.1, 0.3]\n")
        .expect("write");
    let (code, _, err) = teleop_in(d, &["sweep", "over.toml", "--out", "o", "--no-plots"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("changes nothing") && err.contains("replaces the base's network delays"), "{err}");
    std::fs::write(d.join("base.toml"), "duration_s = 0.2\n").expect("write");
    std::fs::write(
        d.join("a.toml"),
        "base = \"base.toml\"\n[axes]\n\"network.tm_s\" = { from = 0.1, to = 0.3, step = 0.1 }\n",
    )
    .expect("write");
    let (code, out, err) = teleop_in(d, &["sweep", "a.toml", "--out", "sw", "--no-plots", "--shard", "0/2"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("sweep: 3 points"), "step 0.1 from 0.1 to 0.3 is three values: {out}");
    // The base changes: resuming it, or merging its shards, is another sweep.
    std::fs::write(d.join("base.toml"), "duration_s = 0.3\n").expect("write");
    let (code, _, err) =
        teleop_in(d, &["sweep", "a.toml", "--out", "sw", "--no-plots", "--shard", "0/2", "--resume"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("belongs to sweep") && err.contains("never mixed"), "{err}");
    // Reported from elsewhere, a relative base still resolves (and is found changed).
    let (code, _, err) =
        teleop_in(std::path::Path::new("/"), &["report", d.join("sw").to_str().expect("utf8")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("changed since the sweep ran"), "{err}");
}

#[test]
fn report_says_when_a_profile_changed_since_the_run() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(d.join("p.toml"), "[delay]\nkind = \"constant\"\nms = 100\n").expect("write");
    std::fs::write(d.join("s.toml"), "duration_s = 0.3\n[network]\nm2s = \"p.toml\"\n").expect("write");
    let (code, _, err) = teleop_in(d, &["sim", "s.toml", "--out", "o", "--no-plots"]);
    assert_eq!(code, Some(0), "{err}");
    let record = std::fs::read_to_string(d.join("o/profiles.json")).expect("profiles.json");
    assert!(record.contains("\"used\": \"m2s\"") && record.contains("\"fingerprint\""), "{record}");
    let (code, out, err) = teleop_in(d, &["report", "o"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("warning") && out.contains("every result reproduced"), "{err}\n{out}");
    std::fs::write(d.join("p.toml"), "[delay]\nkind = \"constant\"\nms = 400\n").expect("write");
    let (_, _, err) = teleop_in(d, &["report", "o"]);
    assert!(
        err.contains("the profiles the scenario names are not those the run ran")
            && err.contains("m2s: p then, p (400 ms) now"),
        "{err}"
    );
}
