//! Issue 29 on a real Slurm: a one-node cluster on this machine
//! (`scripts/slurm-local.sh`: munged, slurmctld and slurmd on 127.0.0.1,
//! started and stopped by the test), a sweep submitted with `teleop sweep
//! --slurm --submit --shards 4`, one of its tasks requeued mid-way by
//! `scontrol requeue` (it then runs only its missing points), waited for,
//! merged by the dependent job, and compared byte for byte with the same sweep
//! run on one machine.
//!
//! It needs Debian's `slurmctld`, `slurmd`, `slurm-client` and `munge` and
//! root (`.ci/run` installs them; CI runs as root). Where the daemons cannot
//! run it fails saying why; `TELEOP_SKIP_SLURM=1` skips it knowingly.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use support::{run_with_watchdog, teleop};

const LIMIT: Duration = Duration::from_secs(300);

/// The cluster, stopped on drop.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl Cluster {
    fn start() -> Option<Self> {
        let dir = tempfile::tempdir().expect("tmp");
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm-local.sh");
        let o = Command::new("bash").arg(&script).arg("start").arg(dir.path()).output().expect("bash");
        if o.status.success() {
            let conf = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            return Some(Self { dir, conf });
        }
        let why = String::from_utf8_lossy(&o.stderr).into_owned();
        if std::env::var_os("TELEOP_SKIP_SLURM").is_some() {
            eprintln!("SKIPPED (TELEOP_SKIP_SLURM set): no one-node Slurm here: {why}");
            return None;
        }
        panic!(
            "cannot start a one-node Slurm on this machine ({why}); it needs root and Debian's slurmctld, slurmd, \
             slurm-client and munge (.ci/run installs them); set TELEOP_SKIP_SLURM=1 to skip it knowingly"
        );
    }

    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn job_state(&self, id: &str) -> String {
        let o = self.command("scontrol").args(["show", "job", "-o", id]).output().expect("scontrol");
        let text = String::from_utf8_lossy(&o.stdout);
        text.split_whitespace()
            .find_map(|f| f.strip_prefix("JobState="))
            .map_or_else(|| format!("unknown ({})", text.trim()), String::from)
    }

    fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["slurmctld.log", "slurmd.log"] {
            let text = std::fs::read_to_string(self.dir.path().join("log").join(f)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            s += &format!("--- {f}\n{}\n", tail.into_iter().rev().collect::<Vec<_>>().join("\n"));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm-local.sh");
        let _ = Command::new("bash").arg(script).arg("stop").arg(self.dir.path()).status();
    }
}

fn points_in(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("points"))
        .map_or(0, |r| r.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count())
}

#[test]
fn a_sweep_on_slurm_merges_to_the_local_sweep_and_a_requeued_task_resumes() {
    let Some(cluster) = Cluster::start() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    // Points of 40 s (about 0.1 s each to simulate), so a task is caught mid-way.
    std::fs::write(tmp.path().join("long.toml"), "name = \"paper\"\nduration_s = 40.0\n").expect("base");
    let spec = tmp.path().join("s.toml");
    std::fs::write(
        &spec,
        "base = \"long.toml\"\ncontrollers = [\"nftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = { from = 0.0, to = 0.3, \
         steps = 16 }\n",
    )
    .expect("spec");
    let out = tmp.path().join("study");
    let mut c = teleop();
    c.env("SLURM_CONF", &cluster.conf).arg("sweep").arg(&spec).arg("--out").arg(&out);
    c.args(["--slurm", "--submit", "--shards", "4", "--time", "00:10:00"]);
    let o = run_with_watchdog(c, LIMIT);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    let after = |key: &str| -> String {
        let rest = stdout.split(key).nth(1).unwrap_or_else(|| panic!("no {key:?} in: {stdout}"));
        rest.chars().take_while(char::is_ascii_digit).collect()
    };
    let (array_job, merge_job) = (after("array job "), after("merge job "));
    assert!(!array_job.is_empty() && !merge_job.is_empty(), "{stdout}");

    // Task 1, requeued once it has a few points (a preemption).
    let shard1 = out.join("shards/1");
    let start = Instant::now();
    while points_in(&shard1) < 2 {
        assert!(start.elapsed() < LIMIT, "task 1 never started: {}", cluster.logs());
        std::thread::sleep(Duration::from_millis(1));
    }
    let task = format!("{array_job}_1");
    let r = cluster.command("scontrol").args(["requeue", &task]).output().expect("scontrol");
    assert!(r.status.success(), "scontrol requeue {task}: {}", String::from_utf8_lossy(&r.stderr));
    let at_requeue = points_in(&shard1);
    assert!(at_requeue < 8, "task 1 finished before its requeue ({at_requeue} of 8 points)");
    // Slurm holds a requeued job back a while (its begin time, set once the
    // killed task has completed); let it go then.
    let start = Instant::now();
    while cluster.job_state(&task) != "PENDING" {
        assert!(start.elapsed() < Duration::from_secs(60), "{task} never went back to PENDING");
        std::thread::sleep(Duration::from_millis(20));
    }
    while !cluster
        .command("scontrol")
        .args(["update", &format!("JobId={task}"), "StartTime=now"])
        .output()
        .is_ok_and(|o| o.status.success())
    {
        assert!(start.elapsed() < Duration::from_secs(30), "scontrol update {task} StartTime=now never took");
        std::thread::sleep(Duration::from_millis(100));
    }

    // The merge job, after the array.
    let start = Instant::now();
    loop {
        let state = cluster.job_state(&merge_job);
        if state == "COMPLETED" {
            break;
        }
        assert!(
            !["FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY"].contains(&state.as_str())
                && !state.starts_with("unknown"),
            "merge job {merge_job}: {state}\n{}",
            cluster.logs()
        );
        assert!(start.elapsed() < LIMIT, "merge job {merge_job} still {state} after {LIMIT:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
    // The requeued task ran only what was missing.
    let log = std::fs::read_to_string(out.join("slurm/sweep-1.out")).expect("task 1's output");
    let ran = log
        .lines()
        .find(|l| l.contains("to run on"))
        .unwrap_or_else(|| panic!("task 1's output: {log}"))
        .to_string();
    let done_before: usize = ran
        .split(", ")
        .find_map(|p| p.strip_suffix(" done before"))
        .unwrap_or_else(|| panic!("task 1 resumed nothing: {ran}"))
        .parse()
        .expect("count");
    assert!(done_before >= at_requeue, "{ran}: {at_requeue} points were done at the requeue");
    assert!(ran.contains(&format!("{} to run", 8 - done_before)), "{ran}");

    let st = teleop().args(["sweep", "status"]).arg(&out).output().expect("status");
    let st = String::from_utf8_lossy(&st.stdout);
    assert!(st.contains("sweep: 4 of 4 shards done, 32/32 points") && st.contains("merged: "), "{st}");

    // Byte for byte one machine's sweep.
    let local = tmp.path().join("local");
    let mut c = teleop();
    c.arg("sweep").arg(&spec).arg("--out").arg(&local);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["sweep.csv", "sweep.json", "sweep.html"] {
        assert!(
            std::fs::read(local.join(f)).expect(f) == std::fs::read(out.join("merged").join(f)).expect(f),
            "{f}: the merged array differs from the local sweep"
        );
    }
}
