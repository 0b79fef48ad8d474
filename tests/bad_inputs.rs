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
