//! `teleop sweep` (issue 12): a sweep's rows are the individual simulations of
//! its points, its outputs do not depend on the thread count, a killed sweep
//! resumes without recomputing what was done, and shards merge to the whole.

mod support;

use std::path::Path;
use std::time::{Duration, Instant};

use support::{read_summary, run_with_watchdog, teleop};

const LIMIT: Duration = Duration::from_secs(300);

fn sweep(args: &[&str]) -> std::process::Output {
    let mut c = teleop();
    c.arg("sweep").args(args);
    run_with_watchdog(c, LIMIT)
}

fn ok(o: &std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn spec(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write spec");
    p.to_str().expect("utf8").to_string()
}

fn rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).expect("sweep.csv");
    let header: Vec<String> = r.headers().expect("header").iter().map(String::from).collect();
    r.records()
        .map(|rec| header.iter().cloned().zip(rec.expect("row").iter().map(String::from)).collect())
        .collect()
}

#[test]
fn every_row_is_the_simulation_of_its_point() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "s.toml",
        "controllers = [\"nftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = [0.1, 0.4]\n\"network.ts_s\" = [0.2]\n",
    );
    let out = tmp.path().join("sw");
    ok(&sweep(&[&s, "--out", out.to_str().expect("utf8")]));
    let rows = rows(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 4);
    for row in &rows {
        let d = tmp.path().join(format!("one{}", row["index"]));
        let mut c = teleop();
        c.args(["sim", "--no-plots", "--tm", &row["network.tm_s"], "--ts", &row["network.ts_s"]])
            .args(["--controller", &row["controller"], "--out"])
            .arg(&d);
        let o = run_with_watchdog(c, LIMIT);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let one = read_summary(&d.join("summary.json"));
        let f = |k: &str| row[k].parse::<f64>().unwrap_or_else(|_| panic!("{k} = {:?}", row[k]));
        for (i, j) in ["em1", "em2", "es1", "es2"].iter().enumerate() {
            assert_eq!(f(&format!("iae_{j}")), one.iae[i], "point {}: iae_{j}", row["index"]);
            assert_eq!(
                f(&format!("max_abs_err_{j}")),
                one.max_abs_err[i],
                "point {}: max_abs_err_{j}",
                row["index"]
            );
        }
        assert_eq!(row["settle_time_s"].parse::<f64>().ok(), one.settle_time_s, "point {}", row["index"]);
        // A 6 s run (the paper's scenario) is `settled` if it settled a
        // second or more before its end (MODEL §10).
        let settled = one.settle_time_s.is_some_and(|t| t <= 5.0);
        assert_eq!(row["outcome"] == "settled", settled, "point {}: the outcome column", row["index"]);
    }
    // The P+d points do not settle in 6 s at these delays, the NFTSM ones do;
    // P+d's are classified by their envelopes.
    assert!(rows.iter().all(|r| (r["controller"] == "nftsm") == (r["outcome"] == "settled")), "{rows:?}");
    assert!(
        rows.iter()
            .all(|r| ["settled", "converging", "oscillating", "unstable"].contains(&r["outcome"].as_str()))
    );
    let html = std::fs::read_to_string(out.join("sweep.html")).expect("sweep.html");
    assert!(
        html.contains("Ranking")
            && html.contains("heat_iae_total_nftsm.svg")
            && html.contains("outcome_pd.svg")
            && html.contains("boundary.svg")
    );
    // Stability first: the boundary and the outcome maps before the metrics.
    let at = |f: &str| html.find(f).unwrap_or_else(|| panic!("{f} on the page"));
    assert!(
        at("boundary.svg") < at("outcome_nftsm.svg") && at("outcome_pd.svg") < at("heat_iae_total_nftsm.svg")
    );
    let png = std::fs::read(out.join("outcome_pd.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// The paper's scenario with its free tail, the base of the sweeps in
/// `scenarios/` (18 s: the thirds MODEL §10 compares are the push and two
/// free ones).
fn paper_tail() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-tail.toml").display().to_string()
}

/// Each outcome class of MODEL §10 from a run built to produce it, the
/// classes read from the run's own signals: FTSM (NFTSM', eq. 46) becomes a
/// growing oscillation at 200 ms of delay each way, saturates its torque at
/// 300 ms and leaves the arm's range at 600 ms; P+d holds a constant error
/// against Coulomb friction without delay (bounded, not decaying) and
/// converges slowly with it; NFTSM settles; and P+d asked for more torque than
/// a 6 N m limit gives saturates where the paper's 100 N m lets it converge.
#[test]
fn each_outcome_class_comes_from_a_run_built_to_produce_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let base = paper_tail();
    let s = spec(
        tmp.path(),
        "classes.toml",
        &format!(
            "base = {base:?}\ncontrollers = [\"ftsm\", \"pd\", \"nftsm\"]\nmode = \"zip\"\n[axes]\n\
             \"network.tm_s\" = [0.0, 0.2, 0.3, 0.6]\n\"network.ts_s\" = [0.0, 0.2, 0.3, 0.6]\n"
        ),
    );
    let out = tmp.path().join("classes");
    ok(&sweep(&[&s, "--no-plots", "--out", out.to_str().expect("utf8")]));
    let points = rows(&out.join("sweep.csv"));
    let outcome = |c: &str, t: &str| {
        points
            .iter()
            .find(|r| r["controller"] == c && r["network.tm_s"] == t)
            .unwrap_or_else(|| panic!("{c} at {t}"))
    };
    for (c, t, want) in [
        ("ftsm", "0.0", "settled"),
        ("ftsm", "0.2", "unstable"),
        ("ftsm", "0.3", "saturated"),
        ("ftsm", "0.6", "diverged"),
        ("pd", "0.0", "oscillating"),
        ("pd", "0.2", "converging"),
        ("pd", "0.6", "converging"),
        ("nftsm", "0.6", "settled"),
    ] {
        assert_eq!(outcome(c, t)["outcome"], want, "{c} at {t} s each way: {:?}", outcome(c, t));
    }
    // A converging point carries its fitted decay and the time it would
    // settle, past the horizon; a settled one its settle time, before it.
    let slow = outcome("pd", "0.2");
    let rate: f64 = slow["decay_rate_per_s"].parse().expect("decay rate");
    let when: f64 = slow["predicted_settle_s"].parse().expect("predicted settle");
    assert!(rate > 0.0 && when > 18.0, "{slow:?}");
    let settled: f64 = outcome("nftsm", "0.6")["settle_time_s"].parse().expect("settle time");
    assert!(settled < 17.0 && outcome("nftsm", "0.6")["decay_rate_per_s"].is_empty());
    // The unstable FTSM point dipped under the threshold at its very end: its
    // summary's settle time is kept, but it is not settled.
    let late = outcome("ftsm", "0.2");
    assert!(late["settle_time_s"].parse::<f64>().is_ok_and(|t| t > 17.0), "{late:?}");

    let sat = spec(
        tmp.path(),
        "saturated.toml",
        &format!(
            "base = {base:?}\ncontrollers = [\"pd\"]\n[axes]\n\"safety.max_torque_nm\" = [6.0, 100.0]\n"
        ),
    );
    let out = tmp.path().join("saturated");
    ok(&sweep(&[&sat, "--no-plots", "--out", out.to_str().expect("utf8")]));
    let limits = rows(&out.join("sweep.csv"));
    assert_eq!(limits[0]["outcome"], "saturated", "P+d at a 6 N m limit: {:?}", limits[0]);
    assert_eq!(limits[1]["outcome"], "converging", "P+d at the paper's 100 N m: {:?}", limits[1]);
}

/// The boundary overlay has one series per controller (one row each, for a
/// sweep over delay and seeds), `sweep.json` and the page carry the ranking
/// over every point, and the rate is printed rounded.
#[test]
fn the_overlay_has_a_series_per_controller_and_the_ranking_every_point() {
    let tmp = tempfile::tempdir().expect("tmp");
    let base = paper_tail();
    let s = spec(
        tmp.path(),
        "delay.toml",
        &format!(
            "base = {base:?}\ncontrollers = [\"nftsm\", \"ftsm\", \"pd\"]\nprofile = \"wan-jitter\"\n[axes]\n\
             \"profile.delay.ms\" = [0.0, 150.0, 300.0]\n\"profile.seed\" = [1, 2]\n"
        ),
    );
    let out = tmp.path().join("d");
    let stdout = ok(&sweep(&[&s, "--out", out.to_str().expect("utf8")]));
    let rate = stdout.lines().find(|l| l.starts_with("18 points in ")).unwrap_or_else(|| panic!("{stdout}"));
    let tail = rate.rsplit_once('(').expect("rate").1;
    let digits = tail.trim_end_matches(" points/s)");
    assert!(digits.split_once('.').is_some_and(|(_, d)| d.len() == 1), "rounded to 0.1: {rate}");
    let svg = std::fs::read_to_string(out.join("boundary.svg")).expect("boundary.svg");
    for c in ["nftsm", "ftsm", "pd"] {
        assert!(svg.contains(&format!(">\n{c}\n</text>")), "{c} in the overlay");
    }
    // The ranking on the page counts every point of each controller.
    let html = std::fs::read_to_string(out.join("sweep.html")).expect("page");
    let ranking = &html[html.find("Ranking over every point").expect("ranking")..];
    let ranking = &ranking[..ranking.find("</table>").expect("table end")];
    for c in ["nftsm", "ftsm", "pd"] {
        assert!(ranking.contains(&format!("<td>{c}</td><td>6</td>")), "6 points of {c}: {ranking}");
    }
    assert_eq!(ranking.matches("<tr><td>").count(), 3, "a row per controller: {ranking}");
    assert!(html.find("Stability boundaries") < html.find("outcome_nftsm.svg"));
    assert!(html.contains("delay (ms)") && !html.contains("<th>profile.delay.ms</th>"));
}

#[test]
fn one_thread_or_two_give_the_same_bytes_and_shards_merge_to_the_whole() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "s.toml",
        "controllers = [\"nftsm\", \"dff\"]\nprofile = \"wan-jitter\"\n[axes]\n\"profile.jitter.jitter_ms\" = [0.0, 10.0]\n\
         \"profile.seed\" = { from = 1, to = 3, steps = 3 }\n",
    );
    let dir = |n: &str| tmp.path().join(n).to_str().expect("utf8").to_string();
    ok(&sweep(&[&s, "--out", &dir("t1"), "--threads", "1", "--no-plots"]));
    ok(&sweep(&[&s, "--out", &dir("t2"), "--threads", "2", "--no-plots"]));
    for f in ["sweep.csv", "sweep.json"] {
        let (a, b) =
            (std::fs::read(tmp.path().join("t1").join(f)), std::fs::read(tmp.path().join("t2").join(f)));
        assert!(a.expect(f) == b.expect(f), "{f} differs between 1 and 2 threads");
    }
    assert_eq!(rows(&tmp.path().join("t1").join("sweep.csv")).len(), 12);
    // Two shards, merged.
    ok(&sweep(&[&s, "--out", &dir("s0"), "--shard", "0/2", "--no-plots"]));
    ok(&sweep(&[&s, "--out", &dir("s1"), "--shard", "1/2", "--no-plots"]));
    assert_eq!(rows(&tmp.path().join("s0").join("sweep.csv")).len(), 6);
    let incomplete = sweep(&["merge", "--out", &dir("half"), &dir("s0")]);
    assert_eq!(incomplete.status.code(), Some(2), "a merge of one shard of two is refused");
    assert!(String::from_utf8_lossy(&incomplete.stderr).contains("6 missing"));
    ok(&sweep(&["merge", "--no-plots", "--out", &dir("m"), &dir("s1"), &dir("s0")]));
    for f in ["sweep.csv", "sweep.json"] {
        let (a, b) =
            (std::fs::read(tmp.path().join("t1").join(f)), std::fs::read(tmp.path().join("m").join(f)));
        assert!(a.expect(f) == b.expect(f), "{f}: the merged shards differ from the whole");
    }
}

#[test]
fn a_killed_sweep_resumes_without_recomputing_what_was_done() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "s.toml",
        "controllers = [\"nftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = { from = 0.0, to = 0.99, steps = 100 }\n",
    );
    let out = tmp.path().join("sw");
    let mut child = teleop()
        .args(["sweep", &s, "--threads", "1", "--no-plots", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let points = out.join("points");
    let count = || {
        std::fs::read_dir(&points)
            .map_or(0, |d| d.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count())
    };
    let start = Instant::now();
    while count() < 5 && start.elapsed() < LIMIT {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("kill");
    child.wait().expect("wait");
    let before: Vec<(std::path::PathBuf, std::time::SystemTime)> = std::fs::read_dir(&points)
        .expect("points")
        .flatten()
        .map(|e| (e.path(), e.metadata().expect("meta").modified().expect("mtime")))
        .filter(|(p, _)| p.extension().is_some_and(|x| x == "json"))
        .collect();
    assert!((5..200).contains(&before.len()), "killed with {} of 200 points done", before.len());
    assert!(!out.join("sweep.csv").exists(), "a killed sweep has no sweep.csv");
    // Without --resume the directory is refused; with it, the rest is run.
    let refused = sweep(&[&s, "--out", out.to_str().expect("utf8")]);
    assert_eq!(refused.status.code(), Some(2));
    let stdout = ok(&sweep(&[&s, "--resume", "--no-plots", "--out", out.to_str().expect("utf8")]));
    assert!(stdout.contains(&format!("{} to run", 200 - before.len())), "{stdout}");
    for (p, t) in &before {
        assert_eq!(
            std::fs::metadata(p).expect("kept").modified().expect("mtime"),
            *t,
            "{} was recomputed",
            p.display()
        );
    }
    // The same as a sweep never killed.
    let whole = tmp.path().join("whole");
    ok(&sweep(&[&s, "--no-plots", "--out", whole.to_str().expect("utf8")]));
    assert!(
        std::fs::read(out.join("sweep.csv")).expect("csv")
            == std::fs::read(whole.join("sweep.csv")).expect("csv")
    );
    // A resume of another spec is refused.
    let other = spec(tmp.path(), "o.toml", "[axes]\n\"network.tm_s\" = [0.2]\n");
    let o = sweep(&[&other, "--resume", "--out", out.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a different sweep"));
}

#[test]
fn bad_specs_are_refused_naming_the_point_and_nothing_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (text, needle) in [
        ("[axes]\n\"network.tm_s\" = [0.1, -1.0]\n", "network.tm_s = -1"),
        ("controllers = [\"lqr\"]\n", "'lqr' is not a controller"),
        ("mode = \"zip\"\n[axes]\n\"network.tm_s\" = [0.1, 0.2]\n\"network.ts_s\" = [0.1]\n", "one length"),
        ("[axes]\n\"network.tm_s\" = { from = 0.1, to = 0.2, steps = 0 }\n", "steps = 0"),
        ("[axes]\n\"master.arm.m9_kg\" = [1.0]\n", "unknown key `m9_kg`"),
        ("colour = 3\n", "unknown field `colour`"),
    ] {
        let s = spec(tmp.path(), "bad.toml", text);
        let out = tmp.path().join("o");
        let o = sweep(&[&s, "--out", out.to_str().expect("utf8")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
        assert!(!out.exists(), "{text}: the output directory was created");
    }
}

#[test]
fn kept_traces_are_each_points_own_simulation_files() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s =
        spec(tmp.path(), "s.toml", "controllers = [\"ftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = [0.25]\n");
    let out = tmp.path().join("sw");
    ok(&sweep(&[&s, "--keep-traces", "--out", out.to_str().expect("utf8")]));
    let d = out.join("traces").join("0000000");
    let mut c = teleop();
    c.args(["sim", "--no-plots", "--tm", "0.25", "--controller", "ftsm", "--out"])
        .arg(tmp.path().join("one"));
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success());
    for f in ["master.csv", "slave.csv"] {
        assert!(
            std::fs::read(d.join(f)).expect(f) == std::fs::read(tmp.path().join("one").join(f)).expect(f),
            "{f}"
        );
    }
    // A kept point has its figures and page, like any simulation.
    let html = std::fs::read_to_string(d.join("report.html")).expect("the point's report.html");
    assert!(html.contains("sweep point 0: network.tm_s = 0.25 (ftsm)") && html.contains("master_errors.svg"));
    assert_eq!(&std::fs::read(d.join("master_errors.png")).expect("png")[..8], b"\x89PNG\r\n\x1a\n");
    // And the combination compares its controllers on one axis per quantity.
    let combo = out.join("traces").join("combo-0000000");
    let svg = std::fs::read_to_string(combo.join("compare_master_errors_joint1.svg")).expect("comparison");
    assert!(
        svg.contains(">\nftsm\n</text>") && svg.contains(">\npd\n</text>"),
        "both controllers on the axis"
    );
    let html = std::fs::read_to_string(combo.join("report.html")).expect("page");
    assert!(
        html.contains("href=\"../0000000/report.html\"") && html.contains("href=\"../0000001/report.html\"")
    );
}

#[test]
fn report_rebuilds_a_sweeps_outputs_from_its_points() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "s.toml",
        "controllers = [\"nftsm\", \"pdd\"]\n[axes]\n\"network.tm_s\" = [0.2, 0.5]\n",
    );
    let out = tmp.path().join("sw");
    ok(&sweep(&[&s, "--out", out.to_str().expect("utf8")]));
    let before = std::fs::read(out.join("sweep.csv")).expect("csv");
    for f in ["sweep.csv", "sweep.json", "sweep.html", "lines_iae_total.svg"] {
        std::fs::remove_file(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let mut c = teleop();
    c.arg("report").arg(&out);
    ok(&run_with_watchdog(c, LIMIT));
    assert!(std::fs::read(out.join("sweep.csv")).expect("csv") == before, "rebuilt differently");
    assert!(
        out.join("sweep.html").exists()
            && out.join("lines_iae_total.svg").exists()
            && out.join("sweep.json").exists()
    );
    // With a point's result gone, report says how many are missing.
    std::fs::remove_file(out.join("points").join("0000001.json")).expect("rm");
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, LIMIT);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("3 of 4 points have results (1 missing)"));
}

/// Issue 29 without a scheduler: `--slurm` writes an array job and its merge;
/// each task run by hand (bash, with the array's variables: `#SBATCH` lines
/// are comments to it) writes its shard; a task killed mid-way and run again
/// recomputes only its missing points; `teleop sweep status` tells done,
/// partial and missing from the files; the merge is byte for byte the sweep
/// run on one machine.
#[test]
fn a_slurm_array_run_task_by_task_merges_to_the_local_sweep() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "s.toml",
        "controllers = [\"nftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = { from = 0.0, to = 0.3, steps = 31 }\n",
    );
    let d = tmp.path().join("cluster");
    let ds = d.to_str().expect("utf8");
    let out = ok(&sweep(&[&s, "--out", ds, "--slurm", "--shards", "3", "--time", "00:10:00"]));
    assert!(out.contains("62 points as a Slurm array of 3 task(s)"), "{out}");
    let script = std::fs::read_to_string(d.join("slurm/sweep.sbatch")).expect("sweep.sbatch");
    assert!(script.contains("#SBATCH --array=0-2") && script.contains("#SBATCH --time=00:10:00"), "{script}");
    let status = || ok(&sweep(&["status", ds]));
    let st = status();
    assert!(st.contains("sweep: 0 of 3 shards done, 0/62 points") && st.contains("--array=0,1,2"), "{st}");

    let task = |i: usize| {
        let mut c = std::process::Command::new("bash");
        c.arg(d.join("slurm/sweep.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        c
    };
    ok(&run_with_watchdog(task(0), LIMIT));
    // Task 1 killed mid-way (a preempted job), then requeued.
    let mut child = {
        let mut c = task(1);
        c.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null());
        c.spawn().expect("spawn")
    };
    let points = d.join("shards/1/points");
    let count = || {
        std::fs::read_dir(&points)
            .map_or(0, |r| r.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count())
    };
    let start = Instant::now();
    while count() < 3 && start.elapsed() < LIMIT {
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().expect("kill");
    child.wait().expect("wait");
    let killed_with = count();
    assert!((3..21).contains(&killed_with), "killed with {killed_with} of 21 points done");
    let st = status();
    assert!(st.contains("0      done     21/21"), "{st}");
    assert!(st.contains(&format!("1      partial  {killed_with}/21")), "{st}");
    assert!(st.contains("2      missing  0/20"), "{st}");
    let again = ok(&run_with_watchdog(task(1), LIMIT));
    assert!(again.contains(&format!("{} to run", 21 - killed_with)), "only the missing points: {again}");
    ok(&run_with_watchdog(task(2), LIMIT));
    let st = status();
    assert!(st.contains("sweep: 3 of 3 shards done, 62/62 points") && st.contains("merge.sbatch"), "{st}");
    let mut merge = std::process::Command::new("bash");
    merge.arg(d.join("slurm/merge.sbatch"));
    ok(&run_with_watchdog(merge, LIMIT));
    assert!(status().contains("merged: "), "{}", status());
    // The same bytes as one machine's sweep.
    let local = tmp.path().join("local");
    ok(&sweep(&[&s, "--out", local.to_str().expect("utf8")]));
    for f in ["sweep.csv", "sweep.json", "sweep.html"] {
        assert!(
            std::fs::read(local.join(f)).expect(f) == std::fs::read(d.join("merged").join(f)).expect(f),
            "{f}: the merged array differs from the local sweep"
        );
    }
}

/// `--shard-from-env` under each scheduler's variables runs the shard they
/// name (the same rows as `--shard I/N`); a missing or inconsistent one is
/// refused naming it.
#[test]
fn the_shard_comes_from_each_schedulers_variables() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "s.toml", "[axes]\n\"network.tm_s\" = { from = 0.0, to = 0.5, steps = 6 }\n");
    let dir = |n: &str| tmp.path().join(n).to_str().expect("utf8").to_string();
    ok(&sweep(&[&s, "--out", &dir("by-flag"), "--shard", "1/3", "--no-plots"]));
    let want = std::fs::read(tmp.path().join("by-flag/sweep.csv")).expect("csv");
    for (name, vars, shards) in [
        ("slurm", vec![("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")], None),
        ("k8s", vec![("JOB_COMPLETION_INDEX", "1")], Some("3")),
        ("pbs", vec![("PBS_ARRAY_INDEX", "1")], Some("3")),
    ] {
        let mut c = teleop();
        c.args(["sweep", &s, "--out", &dir(name), "--shard-from-env", "--no-plots"]);
        if let Some(n) = shards {
            c.args(["--shards", n]);
        }
        for (k, v) in &vars {
            c.env(k, v);
        }
        ok(&run_with_watchdog(c, LIMIT));
        assert!(std::fs::read(tmp.path().join(name).join("sweep.csv")).expect("csv") == want, "{name}");
    }
    for (vars, shards, msg) in [
        (vec![], None, "none of SLURM_ARRAY_TASK_ID"),
        (vec![("JOB_COMPLETION_INDEX", "1")], None, "--shards N"),
        (vec![("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "3")], None, "shard 4 of 3"),
    ] {
        let mut c = teleop();
        c.args(["sweep", &s, "--out", &dir("bad"), "--shard-from-env", "--no-plots"]);
        if let Some(n) = shards {
            c.args(["--shards", n]);
        }
        for (k, v) in &vars {
            c.env(k, v);
        }
        let o = run_with_watchdog(c, LIMIT);
        assert_eq!(o.status.code(), Some(2), "{vars:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(msg),
            "{vars:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
