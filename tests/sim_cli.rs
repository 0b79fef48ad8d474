//! `teleop sim` as a user runs it: files, determinism, errors, the comparison.

mod support;

use std::time::Duration;

use support::{read_summary, run_with_watchdog, teleop};

const LIMIT: Duration = Duration::from_secs(120);

fn sim(args: &[&str], cwd: &std::path::Path) -> std::process::Output {
    let mut cmd = teleop();
    cmd.arg("sim").args(args).current_dir(cwd);
    run_with_watchdog(cmd, LIMIT)
}

#[test]
fn sim_writes_csv_and_summary_and_is_byte_identical() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for d in [&a, &b] {
        let out = sim(&["--out", d.to_str().expect("utf8")], tmp.path());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    for f in ["master.csv", "slave.csv"] {
        let (x, y) = (std::fs::read(a.join(f)).expect(f), std::fs::read(b.join(f)).expect(f));
        assert!(x == y, "{f} differs between identical runs");
    }
    // The summaries differ in what names the run alone, its id and its
    // start on the wall clock: two runs, one experiment.
    let (mut x, mut y) = (read_summary(&a.join("summary.json")), read_summary(&b.join("summary.json")));
    let (ix, iy) = (x.run_id.take().expect("run id"), y.run_id.take().expect("run id"));
    assert_ne!(ix, iy, "two simulations, one run id");
    let (sx, sy) = (x.started_unix_ns.take().expect("start"), y.started_unix_ns.take().expect("start"));
    assert!(sx < sy, "b started after a: {sx} {sy}");
    assert_eq!(serde_json::to_value(&x).expect("json"), serde_json::to_value(&y).expect("json"));
    let sim_json = std::fs::read_to_string(a.join("sim.json")).expect("sim.json");
    assert!(sim_json.contains(&ix), "sim.json names the run: {sim_json}");
    let csv = std::fs::read_to_string(a.join("master.csv")).expect("csv");
    let mut lines = csv.lines();
    let header = lines.next().expect("header");
    assert!(
        header.starts_with("t_s,q1,q2,qd1,qd2,qdd1,qdd2,tau1,tau2,e1,e2,ed1,ed2,s1,s2,w_hat,theta_r1_j1")
    );
    assert_eq!(lines.count(), 6000, "one row a tick");
    let s = read_summary(&a.join("summary.json"));
    assert_eq!(
        (s.controller.master.as_str(), s.controller.slave.as_str(), s.ticks),
        ("nftsm", "nftsm", 6000)
    );
    for (key, v) in [("max_abs_err", &s.max_abs_err), ("iae", &s.iae), ("max_abs_tau", &s.max_abs_tau)] {
        assert_eq!(v.len(), 4, "{key}");
    }
    assert_eq!(s.final_q.len(), 4);
    assert!(s.settle_time_s.is_some());
    let t2 = s.theorem2.expect("theorem2");
    assert!(t2.reaching_time_s > 0.0 && t2.predicted_total_s > t2.reaching_time_s);
    // Per side: each side's own U0 and T2 at its own joints' errors. The pair's
    // U0 is their sum, its T2 list their concatenation, and its bound (a larger
    // U0, the smaller alpha and beta) is at least each side's.
    let (m, sl) = (
        s.theorem2_per_side.master.expect("master theorem2"),
        s.theorem2_per_side.slave.expect("slave theorem2"),
    );
    assert!((m.u0 + sl.u0 - t2.u0).abs() <= 1e-12 * t2.u0.max(1.0), "{} + {} vs {}", m.u0, sl.u0, t2.u0);
    let joined: Vec<f64> =
        m.sliding_time_initial_s.iter().chain(&sl.sliding_time_initial_s).copied().collect();
    assert_eq!(joined, t2.sliding_time_initial_s);
    assert_eq!(m.surface_reached_s.len(), 2);
    assert_eq!(
        m.surface_reached_s.iter().chain(&sl.surface_reached_s).copied().collect::<Vec<_>>(),
        t2.surface_reached_s
    );
    for side in [&m, &sl] {
        assert!(side.reaching_time_s > 0.0 && side.reaching_time_s <= t2.reaching_time_s, "{side:?}");
        assert!(side.predicted_total_s <= t2.predicted_total_s);
    }
}

#[test]
fn all_controllers_are_compared_in_one_table() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = sim(&["--controller", "all", "--out", "cmp"], tmp.path());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    for k in ["nftsm", "ntsm", "ftsm", "pd", "pdd", "dff"] {
        assert!(table.lines().any(|l| l.starts_with(k)), "no row for {k} in\n{table}");
        let s = read_summary(&tmp.path().join("cmp").join(k).join("summary.json"));
        assert_eq!((s.controller.master.as_str(), s.controller.slave.as_str()), (k, k));
        if ["pd", "pdd", "dff"].contains(&k) {
            assert!(s.theorem2.is_none(), "{k}: Theorem 2 does not apply to a baseline");
            assert!(s.theorem2_per_side.iter().all(|(_, p)| p.is_none()), "{k}: nor to either side");
        }
    }
}

#[test]
fn without_out_a_fresh_directory_under_runs_is_used_and_printed() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut dirs = Vec::new();
    for _ in 0..2 {
        let out = sim(&["--tm", "0.1", "--ts", "0.1"], tmp.path());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        let dir =
            stdout.lines().find_map(|l| l.strip_prefix("results in ")).expect("path printed").to_string();
        assert!(dir.starts_with("runs/"), "{dir}");
        assert!(tmp.path().join(&dir).join("summary.json").exists());
        let s = read_summary(&tmp.path().join(&dir).join("summary.json"));
        let delay = |d: &teleop_record::summary::DirectionNetwork| {
            d.segments[0].configured.as_ref().expect("configured").base_delay_min_ms
        };
        assert_eq!((delay(&s.network.m2s), delay(&s.network.s2m)), (100.0, 100.0));
        dirs.push(dir);
    }
    assert_ne!(dirs[0], dirs[1], "each run gets its own directory");
}

#[test]
fn bad_input_fails_with_the_field_named() {
    let tmp = tempfile::tempdir().expect("tmp");
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[master.controller.surface]\ng2 = 1.5\n").expect("write");
    for (args, needle) in [
        (vec![bad.to_str().expect("utf8")], "master.controller.surface.g2 = 1.5"),
        (vec!["--tm", "-0.2"], "--tm = -0.2"),
        (vec!["--controller", "lqr"], "'lqr' is not a controller"),
        (vec!["missing.toml"], "missing.toml"),
        (vec!["--link-timeout-ms", "0.5"], "--link-timeout-ms = 0.5"),
        (vec!["--link-timeout-ms", "0.5"], "two tick periods (2 ms at 1000 Hz)"),
    ] {
        let out = sim(&args, tmp.path());
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: stderr lacks {needle:?}:\n{err}");
        assert!(!tmp.path().join("runs").exists(), "{args:?}: nothing may run on bad input");
    }
}

#[test]
fn profiles_are_listed_shown_and_used() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut list = teleop();
    list.args(["profile", "list"]);
    let out = run_with_watchdog(list, LIMIT);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "paper",
        "lan",
        "wan-jitter",
        "wifi-lossy",
        "geo-satellite",
        "congested-ramp",
        "trace-replay",
        "as-is",
    ] {
        assert!(text.contains(name), "profile list lacks {name}:\n{text}");
    }
    let mut show = teleop();
    show.args(["profile", "show", "wifi-lossy"]);
    let out = run_with_watchdog(show, LIMIT);
    assert!(String::from_utf8_lossy(&out.stdout).contains("gilbert-elliott"));
    // A profile changes the run, and the summary names it.
    let o = sim(&["--profile", "geo-satellite", "--out", "geo"], tmp.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_summary(&tmp.path().join("geo").join("summary.json"));
    assert_eq!(
        (s.network.m2s.profiles_line().as_str(), s.network.s2m.profiles_line().as_str()),
        ("geo-satellite", "geo-satellite")
    );
    // An unknown one is refused, naming the option and the library.
    let o = sim(&["--profile", "moon-relay"], tmp.path());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--profile") && err.contains("wan-jitter"), "{err}");
}

#[test]
fn a_ping_log_becomes_a_trace_profile() {
    let tmp = tempfile::tempdir().expect("tmp");
    let log = tmp.path().join("ping.txt");
    std::fs::write(
        &log,
        "64 bytes from 127.0.0.1: icmp_seq=1 ttl=64 time=30.0 ms\n64 bytes from 127.0.0.1: icmp_seq=3 ttl=64 time=50.0 ms\n",
    )
    .expect("write");
    let csv = tmp.path().join("trace.csv");
    let mut c = teleop();
    c.args(["profile", "from-ping"]).arg(&log).arg("--out").arg(&csv);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text, "t_s,delay_ms,lost\n0.000000,15,0\n1.000000,15,1\n2.000000,25,0\n");
    // And the trace runs.
    std::fs::write(
        tmp.path().join("mine.toml"),
        "description = \"mine\"\n[trace]\npath = \"trace.csv\"\nloop = true\n",
    )
    .expect("w");
    let o =
        sim(&["--profile", tmp.path().join("mine.toml").to_str().expect("utf8"), "--out", "t"], tmp.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn an_installed_binary_finds_its_profile_library_without_the_build_tree() {
    let tmp = tempfile::tempdir().expect("tmp");
    // Installed elsewhere, with no profiles directory beside it: the copy built
    // into the binary, trace included.
    let bin = tmp.path().join("bin");
    std::fs::create_dir(&bin).expect("mkdir");
    std::fs::copy(env!("CARGO_BIN_EXE_teleop"), bin.join("teleop")).expect("copy the binary");
    let installed = |args: &[&str], env: Option<&std::path::Path>| {
        let mut c = std::process::Command::new(bin.join("teleop"));
        c.current_dir(tmp.path()).args(args).env_remove("TELEOP_PROFILES");
        if let Some(d) = env {
            c.env("TELEOP_PROFILES", d);
        }
        run_with_watchdog(c, LIMIT)
    };
    let o = installed(&["profile", "list"], None);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.starts_with("profiles in the copy built into this teleop"), "{text}");
    assert!(text.contains("wifi-lossy") && text.contains("trace-replay"), "{text}");
    let o = installed(&["sim", "--profile", "trace-replay", "--out", "t"], None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // $TELEOP_PROFILES wins, and a profile there is found by name.
    let lib = tmp.path().join("lib");
    std::fs::create_dir(&lib).expect("mkdir");
    std::fs::write(
        lib.join("moon.toml"),
        "description = \"moon relay\"\n[delay]\nkind = \"constant\"\nms = 1300\n",
    )
    .expect("write");
    let o = installed(&["profile", "list"], Some(&lib));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("($TELEOP_PROFILES)") && text.contains("moon") && !text.contains("wifi-lossy"),
        "{text}"
    );
    let o = installed(&["sim", "--profile", "moon", "--out", "m"], Some(&lib));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_summary(&tmp.path().join("m").join("summary.json"));
    assert_eq!(s.network.m2s.segments[0].configured.as_ref().expect("c").base_delay_min_ms, 1300.0);
    // A profiles directory beside the binary is found too.
    std::fs::create_dir(bin.join("profiles")).expect("mkdir");
    std::fs::copy(lib.join("moon.toml"), bin.join("profiles").join("paper.toml")).expect("copy");
    let o = installed(&["profile", "list"], None);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("(beside the binary)"), "{text}");
    // A $TELEOP_PROFILES that is not a directory is said to be so.
    let o = installed(&["sim", "--profile", "lan", "--out", "x"], Some(&tmp.path().join("nope")));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("is not a directory") && err.contains("$TELEOP_PROFILES"), "{err}");
}

#[test]
fn a_wall_the_arm_never_reaches_is_noted_and_one_it_meets_is_not() {
    let tmp = tempfile::tempdir().expect("tmp");
    // The slave's joint 2 starts at 0.12 pi = 0.377 rad and moves little in 2 s.
    for (at, noted) in [(1.5, true), (0.36, false)] {
        let sc = tmp.path().join(format!("wall-{at}.toml"));
        std::fs::write(
            &sc,
            format!(
                "name = \"wall\"\nduration_s = 2.0\n[slave.environment]\nkind = \"wall\"\njoint = 2\n\
                 position_rad = {at}\nstiffness_nm_per_rad = 500\n"
            ),
        )
        .expect("write");
        let out = format!("w{at}");
        let o = sim(&[sc.to_str().expect("utf8"), "--out", &out], tmp.path());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = read_summary(&tmp.path().join(&out).join("summary.json"));
        let stdout = String::from_utf8_lossy(&o.stdout);
        if noted {
            assert_eq!(s.notes.len(), 1, "{:?}", s.notes);
            assert!(
                s.notes[0].starts_with("the wall at joint 2, 1.5 rad, was never touched"),
                "{:?}",
                s.notes
            );
            assert!(stdout.contains("note    the wall at joint 2"), "{stdout}");
        } else {
            assert!(s.notes.is_empty(), "the wall was met: {:?}", s.notes);
            // The contact shows in the CSV: f_ext2 (column 33) is non-zero somewhere.
            let csv = std::fs::read_to_string(tmp.path().join(&out).join("slave.csv")).expect("csv");
            let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
            let col = header.iter().position(|h| *h == "f_ext2").expect("f_ext2 column");
            assert!(
                csv.lines()
                    .skip(1)
                    .any(|l| l.split(',').nth(col).and_then(|v| v.parse::<f64>().ok()) != Some(0.0)),
                "no contact in slave.csv"
            );
        }
    }
}
