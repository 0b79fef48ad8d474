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
use teleop_runtime::args::{CONFIG_FILE, ProcessConfig};

use crate::logs::{read_channel_log, read_side_log};
use crate::run_cmd::{Outcome, convert};
use crate::summary::{Fault, comparison_table, runtime_table};

/// `teleop report DIR`.
pub fn run(dir: &Path) -> Result<ExitCode> {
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
    Ok(match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    })
}

/// How the run ended, as its three logs tell it: completed if every process
/// wrote its end entry after running to the end; else a fault for the first
/// process, in start order, that did not (killed, or stopped early).
pub fn outcome_from_logs(dir: &Path, sc: &Scenario) -> Result<Outcome> {
    let ticks = sc.ticks();
    let rate = sc.timing.rate_hz;
    let channel = read_channel_log(&dir.join("channel.tlog"))
        .with_context(|| format!("{}: reading channel.tlog", dir.display()))?;
    for process in Process::ALL {
        let (end, last_k, truncated) = match process.role() {
            Some(role) => {
                let log = read_side_log(&dir.join(format!("{}.tlog", role.name())))?;
                let last_k = log.tick_timings().last().map(|t| t.k);
                (log.end.map(|(e, _)| e), last_k, log.truncated)
            }
            None => (channel.end, None, channel.truncated),
        };
        let at = |k: Option<u64>| k.map(|k| (k + 1) as f64 / rate);
        let fault = match end {
            None => Some(Fault {
                t_s: at(last_k),
                process: Some(process),
                cause: format!(
                    "the {process} process's log ends without its end entry{} (the process was killed)",
                    last_k.map_or_else(String::new, |k| format!(" at tick {k} of {ticks}"))
                        + if truncated { ", inside a torn frame" } else { "" }
                ),
            }),
            Some(e) if e.stopped_early => Some(Fault {
                t_s: at(last_k),
                process: Some(process),
                cause: format!("the {process} process stopped before the end of the run"),
            }),
            Some(_) => None,
        };
        if let Some(f) = fault {
            return Ok(Outcome::Failed(f));
        }
    }
    Ok(Outcome::Completed)
}
