//! `teleop report DIR`: rebuilds a directory's outputs from its logs — after the
//! launcher was killed, or with a newer `teleop`. It tells what `DIR` holds by
//! its `process.json` (the configuration the launcher handed the processes): a
//! run's logs become `master.csv`, `slave.csv` and `summary.json` again; a
//! soak's become `soak.json`, its plots and `soak.html`; a simulation (its
//! `sim.json`) is run again and each result file is said to be identical or
//! changed. Logs that end early are named with the tick they end at.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use teleop_common::scenario::Scenario;
use teleop_common::vocab::Process;
use teleop_runtime::args::{CONFIG_FILE, ProcessConfig, log_name};

use crate::logs::{read_channel_log, read_side_log};
use crate::run_cmd::{Ending, Outcome, Verdict, convert, report_outcome};
use crate::sim_cmd::{SIM_CONFIG_FILE, SimConfig, print_results, result_files, simulate_config};
use crate::summary::{Fault, comparison_table, runtime_table};

/// `teleop report DIR`.
pub fn run(dir: &Path) -> Result<ExitCode> {
    if !dir.is_dir() {
        anyhow::bail!("{}: no such directory", dir.display());
    }
    if dir.join(SIM_CONFIG_FILE).exists() {
        return sim_report(dir);
    }
    if dir.join(crate::sweep::SPEC_FILE).exists() {
        return crate::sweep::report(dir);
    }
    if !dir.join(CONFIG_FILE).exists() && !dir.join("master.tlog").exists() {
        if dir.join("summary.json").exists() && dir.join("master.csv").exists() {
            let parent = dir.parent().filter(|p| p.join(SIM_CONFIG_FILE).exists());
            anyhow::bail!(
                "{}: a simulation's results without its {SIM_CONFIG_FILE}: {}",
                dir.display(),
                parent.map_or_else(
                    || "written by a teleop before sim.json existed; run teleop sim again".to_string(),
                    |p| format!(
                        "one controller of the simulation in {}; run teleop report {}",
                        p.display(),
                        p.display()
                    )
                )
            );
        }
        anyhow::bail!(
            "{}: not a Teleop sim, run, soak or sweep directory (it has none of {SIM_CONFIG_FILE}, {CONFIG_FILE}, master.tlog, {})",
            dir.display(),
            crate::sweep::SPEC_FILE
        );
    }
    let config_path = dir.join(CONFIG_FILE);
    if !config_path.exists() {
        // Soaks written before process.json existed.
        return crate::soak::report(dir);
    }
    let config = ProcessConfig::read(&config_path)?;
    if config.overrides.soak_s.is_some() {
        return crate::soak::report(dir);
    }
    let sc = scenario_of_run(
        dir,
        config.scenario.as_deref(),
        config.scenario_sha256.as_deref(),
        &config.overrides,
    )?;
    for line in truncated_logs(dir, &sc)? {
        crate::console::out(&line);
    }
    let outcome = outcome_from_logs(dir, &sc)?;
    let pages = crate::pages::scenario_sections(config.scenario.as_deref(), &config.overrides);
    let report = convert(dir, &sc, config.clock, &config.instance, &outcome, Some(pages))?;
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    crate::console::out(&format!("results in {}", dir.display()));
    Ok(report_outcome(&outcome, &Verdict::of_summary(&report.summary), dir))
}

/// A digest of a file's bytes (none if it is missing), read in pieces.
fn digest(path: &Path) -> Option<u64> {
    use std::hash::Hasher;
    use std::io::Read;
    let mut f = std::fs::File::open(path).ok()?;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).ok()?;
        if n == 0 {
            return Some(h.finish());
        }
        h.write(&buf[..n]);
    }
}

/// The scenario a simulation or run ran: its copy in `dir` when it kept one
/// (the file at the old path may have changed or gone; relative profile
/// paths still resolve beside the original), checked against the SHA-256
/// that `sim.json` or `process.json` recorded.
pub fn scenario_of_run(
    dir: &Path,
    original: Option<&Path>,
    sha256: Option<&str>,
    overrides: &teleop_common::scenario::Overrides,
) -> Result<teleop_common::scenario::Scenario> {
    let copy = dir.join(crate::sim_cmd::SCENARIO_COPY);
    let (Some(original), Some(want)) = (original, sha256) else {
        let sc = overrides.load(original)?;
        warn_of_changed_profiles(dir, &sc);
        return Ok(sc);
    };
    let text = std::fs::read(&copy).with_context(|| {
        format!(
            "reading {} (the run's copy of {}; the run directory is incomplete)",
            copy.display(),
            original.display()
        )
    })?;
    let got = crate::sim_cmd::sha256_hex(&text);
    if got != want {
        bail!(
            "{}: sha256 {got}, but sim.json recorded {want} for the scenario this run ran: the copy was edited, \
             or these files are of two runs",
            copy.display()
        );
    }
    if std::fs::read(original).map(|t| crate::sim_cmd::sha256_hex(&t)).ok().as_deref() != Some(want) {
        crate::console::err(&format!(
            "[report] {} changed or is gone since the run; re-simulating from the run's copy {}",
            original.display(),
            copy.display()
        ));
    }
    let text = String::from_utf8(text).with_context(|| format!("{}: not UTF-8", copy.display()))?;
    let base = original.parent().unwrap_or(Path::new("."));
    let sc = teleop_common::scenario::Scenario::from_toml_str(&text, &copy.display().to_string(), base)
        .map_err(teleop_common::scenario::LoadError::from)?;
    let sc = overrides.apply(sc)?;
    warn_of_changed_profiles(dir, &sc);
    Ok(sc)
}

/// Says so when a profile the scenario names is not the one the run ran (the
/// file or the library changed since): its figures are of today's profile.
fn warn_of_changed_profiles(dir: &Path, sc: &teleop_common::scenario::Scenario) {
    let changed = crate::sim_cmd::profiles_changed(sc, dir);
    if !changed.is_empty() {
        crate::console::err(&format!(
            "teleop: warning: the profiles the scenario names are not those the run ran ({}; see {}): what \
             depends on them is of today's",
            changed.join("; "),
            dir.join(crate::sim_cmd::PROFILES_RECORD).display()
        ));
    }
}

/// `teleop report` on a simulation: runs it again from its `sim.json` (the
/// same scenario file, overrides and controllers) and says, per result file,
/// whether it came out identical. The simulation is deterministic: with the
/// same scenario file and the same teleop every file is identical.
fn sim_report(dir: &Path) -> Result<ExitCode> {
    let config = SimConfig::read(dir)?;
    let sc = scenario_of_run(
        dir,
        config.scenario.as_deref(),
        config.scenario_sha256.as_deref(),
        &config.overrides,
    )?;
    let files = result_files(&config)?;
    let interrupted = dir.join(crate::sim_cmd::INCOMPLETE_MARKER).exists();
    let before: Vec<Option<u64>> = files.iter().map(|f| digest(&dir.join(f))).collect();
    let summaries = simulate_config(&config, &sc, dir)?;
    let code = print_results(&sc, &summaries, dir);
    let mut changed = Vec::new();
    for (f, old) in files.iter().zip(before) {
        let word = match (old, digest(&dir.join(f))) {
            (None, _) => "rebuilt (it was missing)",
            (Some(a), Some(b)) if a == b => "identical",
            _ if interrupted => "rebuilt (the simulation had been interrupted while writing it)",
            _ => {
                changed.push(f.display().to_string());
                "changed"
            }
        };
        crate::console::out(&format!("{}: {word}", f.display()));
    }
    crate::console::out(&format!(
        "re-simulated {} from {}: {}",
        dir.display(),
        config.scenario.as_ref().map_or_else(|| "the paper's scenario".into(), |p| p.display().to_string()),
        if changed.is_empty() {
            "every result reproduced".to_string()
        } else {
            format!("{} changed (a different scenario file or teleop)", changed.join(", "))
        }
    ));
    Ok(code)
}

/// One line per log that ends early: `master.tlog ends at tick 2496 of 5000:
/// truncated` (no end entry; `torn` if its last frame was cut mid-write).
pub fn truncated_logs(dir: &Path, sc: &Scenario) -> Result<Vec<String>> {
    let ticks = sc.ticks();
    let mut lines = Vec::new();
    for process in Process::ALL {
        for n in 0.. {
            let name = log_name(process, n);
            let path = dir.join(&name);
            if !path.exists() {
                if n > 0 {
                    break;
                }
                lines.push(format!("{name}: missing"));
                continue;
            }
            let (ended, last, torn) = match process.role() {
                Some(_) => {
                    let log = read_side_log(&path)?;
                    (log.end.is_some(), log.tick_timings().last().map(|t| t.k), log.truncated)
                }
                None => {
                    let log = read_channel_log(&path)?;
                    (log.end.is_some(), log.samples.iter().map(|s| s.seq).max(), log.truncated)
                }
            };
            if !ended || torn {
                let unit = if process.role().is_some() { "tick" } else { "sample" };
                lines.push(format!(
                    "{name} ends at {unit} {} of {ticks}: truncated{}",
                    last.map_or_else(|| "none".into(), |k| k.to_string()),
                    if torn { " (its last frame is torn)" } else { " (no end entry)" }
                ));
            }
        }
    }
    Ok(lines)
}

/// How the run ended, as its logs tell it. Every log of a process but its last
/// is a process that died and was restarted; the last one completed if it
/// wrote its end entry after running to the end, else the process was killed
/// (no end entry) or stopped early, and the run stopped there.
pub fn outcome_from_logs(dir: &Path, sc: &Scenario) -> Result<Outcome> {
    outcome_from_logs_of(dir, sc, &Process::ALL, false)
}

/// [`outcome_from_logs`] of the logs of `processes` only (a host of a run
/// across two hosts has its side's and its channel's). With `stop_asked` (the
/// run was interrupted, and the stop reached these processes), a last log
/// that stopped early is that stop, not a fault.
pub fn outcome_from_logs_of(
    dir: &Path,
    sc: &Scenario,
    processes: &[Process],
    stop_asked: bool,
) -> Result<Outcome> {
    let ticks = sc.ticks();
    let rate = sc.timing.rate_hz;
    let mut faults = Vec::new();
    let mut ending = Ending::RanToEnd;
    for process in processes.iter().copied() {
        let count = (1..).find(|n| !dir.join(log_name(process, *n)).exists()).unwrap_or(1) - 1;
        for n in 0..=count {
            let path = dir.join(log_name(process, n));
            let (end, last_k, truncated) = match process.role() {
                Some(_) => {
                    let log = read_side_log(&path)?;
                    let last_k = log.tick_timings().last().map(|t| t.k);
                    (log.end.map(|(e, _)| e), last_k, log.truncated)
                }
                None => {
                    let log = read_channel_log(&path)
                        .with_context(|| format!("{}: reading {}", dir.display(), path.display()))?;
                    let last = log.samples.last().map(|s| s.seq);
                    (log.end, last, log.truncated)
                }
            };
            let at = |k: Option<u64>| k.map(|k| (k + 1) as f64 / rate);
            let restarted = if n < count {
                format!("; restarted ({} of {})", n + 1, sc.safety.max_restarts)
            } else {
                String::new()
            };
            let fault = match end {
                None => Some(Fault {
                    t_s: at(last_k),
                    process: Some(process),
                    cause: format!(
                        "the {process} process's log ends without its end entry{} (the process was killed){restarted}",
                        last_k.map_or_else(String::new, |k| format!(" at tick {k} of {ticks}"))
                            + if truncated { ", inside a torn frame" } else { "" }
                    ),
                }),
                Some(e) if e.stopped_early && stop_asked && n == count => None,
                Some(e) if e.stopped_early => Some(Fault {
                    t_s: at(last_k),
                    process: Some(process),
                    cause: format!("the {process} process stopped before the end of the run{restarted}"),
                }),
                Some(_) => None,
            };
            if let Some(f) = fault {
                faults.push(f);
                if n == count {
                    ending = Ending::Stopped;
                }
            }
        }
    }
    faults.sort_by(|a, b| a.t_s.unwrap_or(f64::INFINITY).total_cmp(&b.t_s.unwrap_or(f64::INFINITY)));
    Ok(Outcome { ending, faults })
}
