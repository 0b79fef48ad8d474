//! `teleop report DIR`: rebuilds a directory's outputs from its logs — after the
//! launcher was killed, or with a newer `teleop`. It tells what `DIR` holds by
//! its `process.json` (the configuration the launcher handed the processes): a
//! run's logs become `master.csv`, `slave.csv` and `summary.json` again; a
//! soak's become `soak.json`, its plots and `soak.html`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use teleop_common::scenario::Scenario;
use teleop_common::vocab::Process;
use teleop_runtime::args::{CONFIG_FILE, ProcessConfig, log_name};

use crate::logs::{read_channel_log, read_side_log};
use crate::run_cmd::{Ending, Outcome, Verdict, convert, report_outcome};
use crate::summary::{Fault, comparison_table, runtime_table};

/// `teleop report DIR`.
pub fn run(dir: &Path) -> Result<ExitCode> {
    if !dir.is_dir() {
        anyhow::bail!("{}: no such directory", dir.display());
    }
    if !dir.join(CONFIG_FILE).exists() && !dir.join("master.tlog").exists() {
        anyhow::bail!(
            "{}: not a Teleop run or soak directory (it has neither {CONFIG_FILE} nor master.tlog)",
            dir.display()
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
    let sc = config.scenario()?;
    let outcome = outcome_from_logs(dir, &sc)?;
    let report = convert(dir, &sc, config.clock, &config.instance, &outcome)?;
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    crate::console::out(&format!("results in {}", dir.display()));
    Ok(report_outcome(&outcome, &Verdict::of_summary(&report.summary), dir))
}

/// How the run ended, as its logs tell it. Every log of a process but its last
/// is a process that died and was restarted; the last one completed if it
/// wrote its end entry after running to the end, else the process was killed
/// (no end entry) or stopped early, and the run stopped there.
pub fn outcome_from_logs(dir: &Path, sc: &Scenario) -> Result<Outcome> {
    let ticks = sc.ticks();
    let rate = sc.timing.rate_hz;
    let mut faults = Vec::new();
    let mut ending = Ending::RanToEnd;
    for process in Process::ALL {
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
