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
        let want = if one.settle_time_s.is_some() { "settled" } else { "unsettled" };
        assert_eq!(row["outcome"], want, "point {}: the outcome column", row["index"]);
    }
    // The P+d points do not settle in 6 s at these delays, the NFTSM ones do.
    assert!(
        rows.iter().any(|r| r["outcome"] == "settled") && rows.iter().any(|r| r["outcome"] == "unsettled")
    );
    let html = std::fs::read_to_string(out.join("sweep.html")).expect("sweep.html");
    assert!(
        html.contains("Ranking")
            && html.contains("heat_iae_total_nftsm.svg")
            && html.contains("heat_settled_pd.svg")
    );
    let png = std::fs::read(out.join("heat_settled_pd.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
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
