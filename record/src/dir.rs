//! The run directory: every file that `teleop sim`, `run`, `soak`, `sweep`,
//! `paper` and a run across two hosts leave, by name; what kind of directory
//! one is, from the files it holds ([`RunDir::kind`]); the logs of each process
//! including its restarts; and the one atomic write ([`write_atomic`]).
//!
//! Every command that reads or writes a run directory takes its names from
//! here (the processes take theirs from `teleop_runtime::args`, re-exported
//! below), so that a file is named in one place.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_common::control::Role;
use teleop_common::vocab::Process;

/// The summary of a run or of one controller's simulation.
pub const SUMMARY: &str = "summary.json";
/// The master's rows (`crate::rows`).
pub const MASTER_CSV: &str = "master.csv";
/// The slave's rows.
pub const SLAVE_CSV: &str = "slave.csv";
/// The configuration the launcher hands the processes (a run's or a soak's).
pub const PROCESS_CONFIG: &str = teleop_runtime::args::CONFIG_FILE;
/// The channel's record of delay-profile swaps, one JSON line each.
pub const SWAPS: &str = teleop_common::network::SWAPS_FILE;
/// A copy of the scenario file as it was when the run started.
pub const SCENARIO_COPY: &str = "scenario.toml";
/// Each profile file the scenario named, with its SHA-256.
pub const PROFILES_RECORD: &str = "profiles.json";
/// How a simulation was asked for (`teleop report` runs it again from this).
pub const SIM_CONFIG: &str = "sim.json";
/// Present while a command is still writing its figures and pages.
pub const INCOMPLETE_MARKER: &str = "INCOMPLETE";
/// The page of a run or simulation (or of the paper's figures).
pub const REPORT_PAGE: &str = "report.html";
/// The launcher's own log (what it printed, and its warnings).
pub const LAUNCH_LOG: &str = "launch.log";
/// The MCAP recording of `teleop export --mcap` when no name is given.
pub const RECORDING: &str = "recording.mcap";
/// A soak's results.
pub const SOAK: &str = "soak.json";
/// A soak's page.
pub const SOAK_PAGE: &str = "soak.html";
/// The bridge's report in a run directory of a run across two hosts.
pub const BRIDGE_REPORT: &str = "bridge.json";
/// Where the master host's bridge puts the slave host's logs.
pub const REMOTE: &str = "remote";
/// A sweep's spec as it was given.
pub const SWEEP_SPEC: &str = "sweep-spec.toml";
/// Where a sweep's spec was (relative paths in it resolve from there) and the
/// sweep's identity.
pub const SWEEP_SOURCE: &str = "sweep-source.json";
/// One result a point, `points/<index>.json`.
pub const SWEEP_POINTS: &str = "points";
/// A sweep's table of points.
pub const SWEEP_CSV: &str = "sweep.csv";
/// A sweep's results.
pub const SWEEP_JSON: &str = "sweep.json";
/// A sweep's page.
pub const SWEEP_PAGE: &str = "sweep.html";
/// The suffix of every telemetry log.
pub const LOG_SUFFIX: &str = ".tlog";
/// Tick 0's instant in both clocks, written by the launcher at START
/// ([`StartRecord`]).
pub const START_RECORD: &str = "start.json";

/// `start.json`: when tick 0 was, on CLOCK_MONOTONIC (what the logs' times
/// are in) and on the wall clock (what `summary.json`'s `started_unix_ns`
/// and an MCAP's log times are in). The launcher writes it as START goes
/// out, so a run that later crashes still has it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StartRecord {
    /// The run (`teleop_common::run_id`).
    pub run_id: String,
    /// Tick 0 on CLOCK_MONOTONIC (ns; 0 in virtual time, whose ticks are not
    /// on a clock).
    pub epoch_mono_ns: u64,
    /// Tick 0 on the wall clock (ns since 1970 UTC; in virtual time, the
    /// instant START went out).
    pub epoch_unix_ns: u64,
}

impl StartRecord {
    /// Tick 0 at `epoch_mono_ns` (CLOCK_MONOTONIC, `now_mono_ns` now), on
    /// the wall clock by the offset between the two clocks now.
    pub fn at(run_id: &str, epoch_mono_ns: u64, now_mono_ns: u64) -> Self {
        let now_unix_ns = teleop_common::run_id::unix_now_ns();
        // Virtual time (epoch 0) starts now.
        let ahead = if epoch_mono_ns == 0 { 0 } else { epoch_mono_ns as i128 - now_mono_ns as i128 };
        let epoch_unix_ns = (now_unix_ns as i128 + ahead).max(0) as u64;
        Self { run_id: run_id.to_string(), epoch_mono_ns, epoch_unix_ns }
    }

    /// Writes it into `dir` (atomically).
    pub fn write(&self, dir: &Path) -> Result<()> {
        RunDir::new(dir).write_atomic(START_RECORD, serde_json::to_string_pretty(self)? + "\n")
    }

    /// `dir`'s, if it has one.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(START_RECORD);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .with_context(|| format!("{}: not a start record Teleop wrote", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }
}

/// The file name of `process`'s log: `master.tlog`, then `master.r1.tlog`, …
/// for each restart.
pub fn log_name(process: Process, restart: u32) -> String {
    teleop_runtime::args::log_name(process, restart)
}

/// The CSV of a side.
pub fn csv_name(role: Role) -> &'static str {
    match role {
        Role::Master => MASTER_CSV,
        Role::Slave => SLAVE_CSV,
    }
}

/// What a directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `teleop sim`: `sim.json`, one subdirectory a controller with `--controller all`.
    Sim,
    /// `teleop paper`: a simulation of every controller with the paper's figures
    /// (`sim.json` and `fig02_*.png`).
    Paper,
    /// `teleop sweep`: `sweep-spec.toml`.
    Sweep,
    /// `teleop soak`: `process.json` of a soak, or logs without a `process.json`
    /// (soaks written before it existed).
    Soak,
    /// A run across two hosts (`bridge.json` beside `process.json`).
    Hosts,
    /// `teleop run`: `process.json` and the processes' logs.
    Run,
}

impl Kind {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Paper => "paper",
            Self::Sweep => "sweep",
            Self::Soak => "soak",
            Self::Hosts => "hosts",
            Self::Run => "run",
        }
    }
}

/// A run directory: its path and the names of everything in it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// The directory at `path` (nothing is read or created).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    /// A fresh directory `runs/<UTC timestamp>-<label>`, created ([`fresh_run_dir`]).
    pub fn fresh(label: &str) -> Result<Self> {
        fresh_run_dir(label).map(Self::new)
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path of the file `name` in it.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// `summary.json`.
    pub fn summary(&self) -> PathBuf {
        self.file(SUMMARY)
    }

    /// `master.csv` or `slave.csv`.
    pub fn csv(&self, role: Role) -> PathBuf {
        self.file(csv_name(role))
    }

    /// `process.json`.
    pub fn process_config(&self) -> PathBuf {
        self.file(PROCESS_CONFIG)
    }

    /// The log of `process` (`restart` 0: its first; `n`: its `n`-th restart).
    pub fn log(&self, process: Process, restart: u32) -> PathBuf {
        self.file(&log_name(process, restart))
    }

    /// The restart numbers `n` of `process`'s logs `<process>.r<n>.tlog`, in
    /// order: every one there (a missing one in between does not hide the
    /// later ones).
    pub fn restarts(&self, process: Process) -> Vec<u32> {
        let prefix = format!("{}.r", process.name());
        let mut ns: Vec<u32> = std::fs::read_dir(&self.path)
            .map(|r| {
                r.flatten()
                    .filter_map(|e| {
                        let name = e.file_name().to_string_lossy().into_owned();
                        name.strip_prefix(&prefix)?
                            .strip_suffix(LOG_SUFFIX)?
                            .parse::<u32>()
                            .ok()
                            .filter(|n| *n > 0)
                    })
                    .collect()
            })
            .unwrap_or_default();
        ns.sort_unstable();
        ns
    }

    /// Every log of `process` in the order they were written: its first, then
    /// each restart's.
    pub fn logs(&self, process: Process) -> Vec<PathBuf> {
        std::iter::once(0).chain(self.restarts(process)).map(|n| self.log(process, n)).collect()
    }

    /// The slave host's copy of its directory inside the master host's.
    pub fn remote(&self) -> Self {
        Self::new(self.file(REMOTE))
    }

    /// What the directory holds, from the files in it (`None`: not a Teleop
    /// directory). `sim.json` makes a simulation (a paper if the paper's
    /// figures are beside it), `sweep-spec.toml` a sweep; a `process.json`
    /// makes a run, a run across hosts if `bridge.json` is beside it, a soak
    /// if it asked for one (`soak_s`); logs without `process.json` are a soak
    /// from before `process.json` existed.
    pub fn kind(&self) -> Result<Option<Kind>> {
        if self.file(SIM_CONFIG).exists() {
            return Ok(Some(if self.has_paper_figures() { Kind::Paper } else { Kind::Sim }));
        }
        if self.file(SWEEP_SPEC).exists() {
            return Ok(Some(Kind::Sweep));
        }
        let config = self.process_config();
        if !config.exists() {
            return Ok(self.log(Process::Master, 0).exists().then_some(Kind::Soak));
        }
        let config = teleop_runtime::args::ProcessConfig::read(&config)?;
        Ok(Some(if config.overrides.soak_s.is_some() {
            Kind::Soak
        } else if self.file(BRIDGE_REPORT).exists() {
            Kind::Hosts
        } else {
            Kind::Run
        }))
    }

    fn has_paper_figures(&self) -> bool {
        std::fs::read_dir(&self.path)
            .is_ok_and(|r| r.flatten().any(|e| e.file_name().to_string_lossy().starts_with("fig02_")))
    }

    /// Writes `name` atomically ([`write_atomic`]).
    pub fn write_atomic(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<()> {
        let path = self.file(name);
        write_atomic(&path, bytes).with_context(|| format!("writing {}", path.display()))
    }
}

/// Writes `bytes` to `path` atomically: to `<path>.tmp` first, then renamed
/// into place, so that a reader (or a run killed mid-write) sees the old file
/// or the new one, never a part. The one atomic write of Teleop: sweep points,
/// the bridge's report and the soak's results go through it.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::File::create(&tmp).and_then(|mut f| f.write_all(bytes.as_ref()))?;
    std::fs::rename(&tmp, path)
}

/// A fresh directory `runs/<UTC timestamp>-<label>` (suffixed `-2`, `-3`, … if taken).
pub fn fresh_run_dir(label: &str) -> Result<PathBuf> {
    let fmt = time::macros::format_description!("[year][month][day]-[hour][minute][second]");
    let stamp = time::OffsetDateTime::now_utc().format(&fmt).context("formatting the time")?;
    let base = PathBuf::from("runs").join(format!("{stamp}-{label}"));
    let mut dir = base.clone();
    let mut n = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{n}", base.display()));
        n += 1;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Refuses `--out DIR` if `DIR` holds anything, unless `force`: outputs never
/// land beside an earlier run's by surprise.
pub fn check_out_dir(dir: &Path, force: bool) -> Result<()> {
    if force {
        return Ok(());
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    let names: Vec<String> =
        entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    if let Some(first) = names.iter().min() {
        anyhow::bail!(
            "--out {}: the directory is not empty ({} entr{}, e.g. {first:?}); pass --force to write into it, or name another",
            dir.display(),
            names.len(),
            if names.len() == 1 { "y" } else { "ies" }
        );
    }
    Ok(())
}

/// A size in the unit that reads best: `812 B`, `3.4 MB`, `5806.08 GB`.
pub fn bytes_words(b: u64) -> String {
    let x = b as f64;
    if x >= 1e9 {
        format!("{:.2} GB", x / 1e9)
    } else if x >= 1e6 {
        format!("{:.1} MB", x / 1e6)
    } else if x >= 1e3 {
        format!("{:.1} kB", x / 1e3)
    } else {
        format!("{b} B")
    }
}

/// With `--force` into a directory of an earlier run: removes what the log
/// converter would read as this run's (every `*.tlog`, restarts included, the
/// swap log, the bridge's report and the other host's files), so that files
/// of two runs are never mixed; other files stay.
pub fn remove_run_logs(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        let stale =
            name.ends_with(LOG_SUFFIX) || name == SWAPS || name == BRIDGE_REPORT || name == START_RECORD;
        if stale && path.is_file() {
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        } else if name == REMOTE && path.is_dir() {
            std::fs::remove_dir_all(&path).with_context(|| format!("removing {}", path.display()))?;
        }
    }
    Ok(())
}

/// Bytes of one CSV row, an upper estimate (the paper's NFTSM rows average 507).
pub const CSV_ROW_BYTES: u64 = 560;
/// Bytes of one side's full tick entry in its log, an upper estimate (about 256).
pub const TICK_LOG_BYTES: u64 = 280;
/// Bytes of one side's timing-only tick entry (soaks), an upper estimate.
pub const TIMING_LOG_BYTES: u64 = 48;
/// Bytes of one channel sample entry, an upper estimate (about 60).
pub const CHANNEL_LOG_BYTES: u64 = 72;

/// What a run will write, per file kind, for a disk check.
#[derive(Debug, Clone, PartialEq)]
pub struct DiskNeed {
    /// What it is for (`master.csv and slave.csv`, …).
    pub what: String,
    /// Bytes.
    pub bytes: u64,
}

/// Refuses a run whose outputs would not fit in the free space of `dir`'s file
/// system (with a 10% margin), naming the numbers.
pub fn check_disk(dir: &Path, needs: &[DiskNeed]) -> Result<()> {
    let total: u64 = needs.iter().map(|n| n.bytes).sum();
    let mut at = dir;
    let free = loop {
        match nix::sys::statvfs::statvfs(at) {
            Ok(v) => break Some(v.blocks_available() * v.fragment_size()),
            Err(_) => match at.parent() {
                Some(p) if !p.as_os_str().is_empty() => at = p,
                _ => {
                    break nix::sys::statvfs::statvfs(".")
                        .ok()
                        .map(|v| v.blocks_available() * v.fragment_size());
                }
            },
        }
    };
    let Some(free) = free else { return Ok(()) };
    if total.saturating_add(total / 10) > free {
        let parts: Vec<String> =
            needs.iter().map(|n| format!("{} for {}", bytes_words(n.bytes), n.what)).collect();
        anyhow::bail!(
            "needs {} of disk ({}), {} free in {}; shorten duration_s, lower rate_hz, or free space",
            bytes_words(total),
            parts.join(", "),
            bytes_words(free),
            dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(dir: &RunDir, name: &str) {
        std::fs::write(dir.file(name), "").expect("touch");
    }

    /// `start.json` puts tick 0 on the wall clock by the two clocks' offset
    /// (virtual time: now), reads back as written, is absent in an older
    /// directory, and goes with `--force`'s removal of a run's files.
    #[test]
    fn the_start_record_reads_back_and_is_removed_with_the_logs() {
        let tmp = tempfile::tempdir().expect("tempdir");
        assert_eq!(StartRecord::read(tmp.path()).expect("read"), None);
        let now = teleop_common::run_id::unix_now_ns();
        let mono = teleop_runtime::clock::monotonic_ns();
        let r = StartRecord::at("run-a", mono + 500_000_000, mono);
        assert!(r.epoch_unix_ns.abs_diff(now + 500_000_000) < 50_000_000, "{r:?}, now {now}");
        let v = StartRecord::at("run-a", 0, mono);
        assert!(v.epoch_unix_ns.abs_diff(now) < 50_000_000, "virtual time starts now: {v:?}");
        r.write(tmp.path()).expect("write");
        assert_eq!(StartRecord::read(tmp.path()).expect("read"), Some(r));
        std::fs::write(tmp.path().join(START_RECORD), "{").expect("corrupt");
        let e = StartRecord::read(tmp.path()).unwrap_err();
        assert!(format!("{e:#}").contains("start.json: not a start record"), "{e:#}");
        remove_run_logs(tmp.path()).expect("remove");
        assert!(!tmp.path().join(START_RECORD).exists());
    }

    /// A directory's kind follows from the files it holds, in the order
    /// `teleop report` tells them apart.
    #[test]
    fn a_directory_s_kind_follows_from_its_files() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = RunDir::new(tmp.path());
        assert_eq!(dir.kind().expect("kind"), None, "an empty directory is none of Teleop's");
        touch(&dir, "master.tlog");
        assert_eq!(dir.kind().expect("kind"), Some(Kind::Soak), "logs without process.json: an old soak");
        touch(&dir, SWEEP_SPEC);
        assert_eq!(dir.kind().expect("kind"), Some(Kind::Sweep));
        touch(&dir, SIM_CONFIG);
        assert_eq!(dir.kind().expect("kind"), Some(Kind::Sim));
        touch(&dir, "fig02_human_force.png");
        assert_eq!(dir.kind().expect("kind"), Some(Kind::Paper));
    }

    /// Restart logs are found in order, whatever gaps there are, and nothing
    /// else that looks like one is taken for one.
    #[test]
    fn every_restart_log_is_found_in_order() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = RunDir::new(tmp.path());
        for name in [
            "master.tlog",
            "master.r3.tlog",
            "master.r1.tlog",
            "master.r0.tlog",
            "master.rx.tlog",
            "slave.r2.tlog",
        ] {
            touch(&dir, name);
        }
        assert_eq!(dir.restarts(Process::Master), vec![1, 3]);
        let names: Vec<String> = dir
            .logs(Process::Master)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["master.tlog", "master.r1.tlog", "master.r3.tlog"]);
        assert_eq!(dir.restarts(Process::Channel), Vec::<u32>::new());
    }

    /// An atomic write replaces the file whole and leaves no temporary file.
    #[test]
    fn an_atomic_write_replaces_the_file_and_leaves_nothing_beside_it() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = RunDir::new(tmp.path());
        dir.write_atomic(SOAK, "old").expect("write");
        dir.write_atomic(SOAK, "new").expect("write");
        assert_eq!(std::fs::read_to_string(dir.file(SOAK)).expect("read"), "new");
        let names: Vec<_> =
            std::fs::read_dir(tmp.path()).expect("ls").flatten().map(|e| e.file_name()).collect();
        assert_eq!(names, [SOAK]);
        let missing = RunDir::new(tmp.path().join("gone"));
        let e = missing.write_atomic(SOAK, "x").expect_err("no directory");
        assert!(format!("{e:#}").contains("gone/soak.json"), "{e:#}");
    }
}
