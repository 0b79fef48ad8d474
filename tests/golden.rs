//! Goldens: the outputs Teleop wrote before the restructuring of issue 9, kept so
//! that any later change to what a run produces is a decision, not an accident.
//!
//! - `tests/golden/sim-all.json` and `sim-all-wifi-lossy.json`: per controller,
//!   the SHA-256 of `master.csv` and `slave.csv` and the whole `summary.json` of
//!   `teleop sim --controller all` (with `--profile wifi-lossy`). The CSVs must be
//!   byte-identical; every value the golden summary holds must be there unchanged
//!   (new keys such as `schema_version` may be added).
//! - `tests/golden/soak-5s/`: the logs and `soak.json` of a 5 s soak. `teleop
//!   report` on a copy must rebuild the same `soak.json`, apart from the
//!   `schema_version` added since.
//!
//! `teleop sim` of one controller (its sides on two threads) must give the
//! same bytes as its entry in `sim-all.json` (one thread).
//!
//! Issue 24 (the run directory as a library; behaviour unchanged) added, before
//! its first change: `paper.json` (every file `teleop paper` writes, by hash,
//! and its summaries less the run id), `sweep/` (a four-point sweep's files)
//! and `run-virtual/` (a 1.5 s run in virtual time under `wifi-lossy`: its logs,
//! rebuilt by `teleop report`, and the same run made again, both to the same
//! files and summary); `hosts/` (the two directories of a 1.5 s run across two
//! network namespaces, before the merge, and what `teleop merge` makes of them).
//!
//! `scripts/update-goldens.sh` writes them again after a deliberate change.
//! Changes so far: issue 10 appended the `state` column to the CSVs (their
//! SHA-256 were rewritten; every other byte was checked identical to the
//! pre-change binary's output, and every golden summary value still holds);
//! issue 11 made `controller` per side (summary schema 2: `"nftsm"` became
//! `{"master": "nftsm", "slave": "nftsm"}` in the goldens, nothing else) and
//! added the CSV columns `f_ext1 f_ext2 remote_age_ms held` before `state`
//! (hashes rewritten; all earlier columns checked byte-identical); and the
//! quantiles of a log's exact values are clamped to their exact extremes (a
//! constant is exact), which moved the golden soak's drift `p999`/`max` from
//! the histogram's bucket top to the true maximum (8 numbers, by < 0.1%).
//! Summary schema 3 replaced `tm_s`, `ts_s`, `m2s_profile`, `s2m_profile` (the
//! scenario's figures, `tm_s: 0.6` even under `--profile wifi-lossy`) by
//! `network`, the segments that ran: those four keys were deleted from the
//! golden summaries, nothing else, and `check_sim` asserts the network instead.
//! Issue 23 added the soak's `stalls` (the runs of held ticks of the golden
//! logs) to the golden `soak.json`; every other value is unchanged. Its logs
//! are of format 8: no `timeliness` (their soak ticks did not log the remote
//! sample) and no verdict (the soak ran before verdicts).
//! Issue 25 redrew the paper's figures 2-22 as the paper draws them, added
//! each one's CSV, `paper.json` and `paper.md`, and renamed Figs. 5, 8 and 11
//! (`fig05_torques_pd`: the baseline's torques). Those files' hashes in
//! `paper.json` were rewritten; the summaries, `sim.json`, every controller's
//! CSVs, pages and figures and the comparison figures were checked unchanged.
//! The top `report.html` is no longer hashed: it names its date and commit
//! (tests/figures.rs checks what it holds).

mod support;

use std::path::Path;
use std::time::Duration;

use serde_json::Value;
use sha2::{Digest, Sha256};
use support::{read_json, run_with_watchdog, teleop};

fn golden(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden").join(name)
}

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Every value of `old` is in `new` unchanged (objects may gain keys).
fn assert_contains(old: &Value, new: &Value, path: &str) {
    match (old, new) {
        (Value::Object(o), Value::Object(n)) => {
            for (k, v) in o {
                let n = n.get(k).unwrap_or_else(|| panic!("{path}.{k}: missing in the new output"));
                assert_contains(v, n, &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(old, new, "{path}: changed"),
    }
}

fn check_sim(golden_file: &str, extra: &[&str], profile: &str, delay_ms: (f64, f64)) {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut cmd = teleop();
    cmd.args(["sim", "--controller", "all", "--out"]).arg(dir.path()).args(extra);
    let out = run_with_watchdog(cmd, Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let want = read_json(&golden(golden_file));
    let want = want.as_object().expect("object");
    assert_eq!(want.len(), 6, "six controllers in the golden");
    for (controller, g) in want {
        let d = dir.path().join(controller);
        for csv in ["master.csv", "slave.csv"] {
            assert_eq!(sha256(&d.join(csv)), g[csv].as_str().expect("hash"), "{controller}/{csv} changed");
        }
        let summary = read_json(&d.join("summary.json"));
        assert_contains(&g["summary"], &summary, controller);
        // What ran: one segment per direction, the profile given, its configured
        // base delay, and every sample sent accounted for.
        for dir in ["m2s", "s2m"] {
            let segments = summary["network"][dir]["segments"].as_array().expect("segments");
            assert_eq!(segments.len(), 1, "{controller} {dir}");
            let g = &segments[0];
            assert_eq!((g["profile"].as_str(), g["source"].as_str()), (Some(profile), Some("scenario")));
            let c = &g["configured"];
            assert_eq!(
                (c["base_delay_min_ms"].as_f64(), c["base_delay_max_ms"].as_f64()),
                (Some(delay_ms.0), Some(delay_ms.1))
            );
            assert_eq!(g["achieved"]["samples_in"].as_u64(), Some(6000), "{controller} {dir}");
        }
    }
}

#[test]
fn sim_of_all_controllers_is_unchanged() {
    check_sim("sim-all.json", &[], "constant", (600.0, 600.0));
}

#[test]
fn sim_of_all_controllers_under_wifi_lossy_is_unchanged() {
    check_sim("sim-all-wifi-lossy.json", &["--profile", "wifi-lossy"], "wifi-lossy", (5.0, 5.0));
}

/// One controller alone is simulated with its sides on two threads (the
/// paper's 0.6 s lets them run 599 ticks apart): the same bytes as the
/// one-thread runs of `--controller all` that wrote the goldens.
#[test]
fn sim_of_one_controller_on_two_threads_is_unchanged() {
    let want = read_json(&golden("sim-all.json"));
    for controller in ["nftsm", "pd"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut cmd = teleop();
        cmd.args(["sim", "--no-plots", "--controller", controller, "--out"]).arg(dir.path());
        let out = run_with_watchdog(cmd, Duration::from_secs(120));
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let g = &want[controller];
        for csv in ["master.csv", "slave.csv"] {
            assert_eq!(
                sha256(&dir.path().join(csv)),
                g[csv].as_str().expect("hash"),
                "{controller}/{csv} changed"
            );
        }
        assert_contains(&g["summary"], &read_json(&dir.path().join("summary.json")), controller);
    }
}

#[test]
fn a_soak_report_rebuilt_from_the_golden_logs_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    for f in ["master.tlog", "slave.tlog", "channel.tlog", "soak.json"] {
        std::fs::copy(golden("soak-5s").join(f), dir.path().join(f)).expect("copy golden");
    }
    let mut cmd = teleop();
    cmd.arg("report").arg(dir.path());
    let out = run_with_watchdog(cmd, Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut new = read_json(&dir.path().join("soak.json"));
    if let Some(o) = new.as_object_mut() {
        o.remove("schema_version");
    }
    assert_eq!(
        read_json(&golden("soak-5s/soak.json")),
        new,
        "soak.json rebuilt from the golden logs changed"
    );
}

/// Issue 24's goldens (`scripts/update-goldens.sh`), taken before its
/// restructuring: the SHA-256 of every file a command wrote, and its summaries
/// less what names one run (`run_id`) or depends on the wall clock.
fn hashes_of(dir: &Path) -> std::collections::BTreeMap<String, String> {
    fn walk(root: &Path, d: &Path, out: &mut std::collections::BTreeMap<String, String>) {
        for e in std::fs::read_dir(d).expect("read_dir").map(|e| e.expect("entry")) {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).expect("under root").to_string_lossy().into_owned();
                out.insert(rel, sha256(&p));
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Every file of the golden's `files` is there with the same bytes, and no
/// file is there that the golden does not name (but those in `unhashed`).
fn check_files(golden: &Value, dir: &Path, unhashed: &[&str]) {
    let want = golden["files"].as_object().expect("files");
    let have = hashes_of(dir);
    for (name, hash) in want {
        assert_eq!(have.get(name).map(String::as_str), hash.as_str(), "{name} changed or is missing");
    }
    for name in have.keys() {
        let base = Path::new(name).file_name().and_then(|n| n.to_str()).unwrap_or_default();
        assert!(
            want.contains_key(name) || unhashed.contains(&name.as_str()) || unhashed.contains(&base),
            "{name} is new"
        );
    }
}

fn without(v: &Value, keys: &[&str]) -> Value {
    let mut v = v.clone();
    if let Some(o) = v.as_object_mut() {
        for k in keys {
            o.remove(*k);
        }
    }
    v
}

#[test]
fn the_paper_command_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut cmd = teleop();
    cmd.args(["paper", "--out"]).arg(dir.path());
    let out = run_with_watchdog(cmd, Duration::from_secs(180));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let g = read_json(&golden("paper.json"));
    // The top page names its date and commit (issue 25): tests/figures.rs
    // checks what it holds.
    check_files(&g, dir.path(), &["summary.json", "sim.json", "report.html"]);
    let summaries = g["summaries"].as_object().expect("summaries");
    assert_eq!(summaries.len(), 6, "six controllers");
    for (controller, want) in summaries {
        let new = read_json(&dir.path().join(controller).join("summary.json"));
        assert_contains(want, &without(&new, &["run_id"]), controller);
    }
    assert_contains(&g["sim"], &read_json(&dir.path().join("sim.json")), "sim.json");
}

#[test]
fn a_sweep_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = dir.path().join("spec.toml");
    std::fs::copy(golden("sweep/spec.toml"), &spec).expect("copy spec");
    let out_dir = dir.path().join("sweep");
    let mut cmd = teleop();
    cmd.arg("sweep").arg(&spec).arg("--out").arg(&out_dir);
    let out = run_with_watchdog(cmd, Duration::from_secs(180));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let g = read_json(&golden("sweep/golden.json"));
    check_files(&g, &out_dir, &["sweep-source.json"]);
    assert_eq!(
        read_json(&out_dir.join("sweep-source.json"))["identity"],
        g["identity"],
        "the sweep's identity"
    );
}

/// The files of a run that name it or its wall clock: not hashed.
const RUN_UNHASHED: &[&str] = &[
    "summary.json",
    "launch.log",
    "process.json",
    // Tick 0 on the wall clock (issue 28).
    "start.json",
    "master.tlog",
    "slave.tlog",
    "channel.tlog",
    "report.html",
];

#[test]
fn a_run_rebuilt_by_report_from_the_golden_logs_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    for f in ["master.tlog", "slave.tlog", "channel.tlog", "process.json", "scenario.toml"] {
        std::fs::copy(golden("run-virtual").join(f), dir.path().join(f)).expect("copy golden");
    }
    let mut cmd = teleop();
    cmd.arg("report").arg(dir.path());
    let out = run_with_watchdog(cmd, Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut g = read_json(&golden("run-virtual/golden.json"));
    // The run's record of its profiles is the run's; report does not write it.
    g["files"].as_object_mut().expect("files").remove("profiles.json");
    check_files(&g, dir.path(), RUN_UNHASHED);
    assert_contains(&g["summary"], &read_json(&dir.path().join("summary.json")), "summary");
}

#[test]
fn a_run_in_virtual_time_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("run");
    let mut cmd = teleop();
    cmd.arg("run")
        .arg(golden("run-virtual/scenario.toml"))
        .args(["--clock", "virtual", "--profile", "wifi-lossy", "--instance"])
        .arg(format!("golden-run-{}", std::process::id()))
        .arg("--out")
        .arg(&out_dir);
    let out = run_with_watchdog(cmd, Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let g = read_json(&golden("run-virtual/golden.json"));
    check_files(&g, &out_dir, RUN_UNHASHED);
    // Everything but the run's name, its instance and its processes' timing.
    let want = without(&g["summary"], &["run_id", "instance", "timing"]);
    assert_contains(&want, &read_json(&out_dir.join("summary.json")), "summary");
}

/// The files of a merged hosts run not hashed: the summary (compared whole),
/// the launcher's log and the page.
const MERGE_UNHASHED: &[&str] = &["summary.json", "launch.log", "report.html"];

#[test]
fn a_merge_of_the_golden_hosts_directories_is_unchanged() {
    let dir = tempfile::tempdir().expect("tempdir");
    for host in ["master-host", "slave-host"] {
        let to = dir.path().join(host);
        std::fs::create_dir(&to).expect("mkdir");
        for e in std::fs::read_dir(golden("hosts").join(host)).expect("golden dir") {
            let p = e.expect("entry").path();
            std::fs::copy(&p, to.join(p.file_name().expect("name"))).expect("copy golden");
        }
    }
    let (dm, ds) = (dir.path().join("master-host"), dir.path().join("slave-host"));
    let mut cmd = teleop();
    cmd.arg("merge").arg(&dm).arg(&ds);
    let out = run_with_watchdog(cmd, Duration::from_secs(120));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let g = read_json(&golden("hosts/golden.json"));
    check_files(&g, &dm, MERGE_UNHASHED);
    assert_contains(&g["summary"], &read_json(&dm.join("summary.json")), "summary");
}
