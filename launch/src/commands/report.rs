//! `teleop report DIR`: rebuilds a directory's outputs from its logs — after the
//! launcher was killed, or with a newer `teleop`. It tells what `DIR` holds by
//! its `process.json` (the configuration the launcher handed the processes): a
//! run's logs become `master.csv`, `slave.csv` and `summary.json` again; a
//! soak's become `soak.json`, its plots and `soak.html`; a simulation (its
//! `sim.json`) is run again and each result file is said to be identical or
//! changed. Logs that end early are named with the tick they end at.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use teleop_record::dir::{Kind, RunDir};
use teleop_runtime::args::{CONFIG_FILE, ProcessConfig};

use crate::results::{ResultsOf, convert, report_outcome};
use crate::simulate::{SIM_CONFIG_FILE, resimulate, scenario_of_run};
use teleop_record::outcome::{Verdict, outcome_from_logs, truncated_logs};
use teleop_record::summary::{comparison_table, runtime_table};

/// `teleop report DIR`.
pub fn run(dir: &Path) -> Result<ExitCode> {
    if !dir.is_dir() {
        anyhow::bail!("{}: no such directory", dir.display());
    }
    let run = RunDir::new(dir);
    match run.kind()? {
        Some(Kind::Sim | Kind::Paper) => return resimulate(dir),
        Some(Kind::Sweep) => return crate::sweep::report(dir),
        Some(Kind::Soak) => return crate::soak::report(dir),
        Some(Kind::Run | Kind::Hosts) => {}
        None => {
            if run.summary().exists() && run.csv(teleop_common::control::Role::Master).exists() {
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
    }
    let config = ProcessConfig::read(&run.process_config())?;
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
    let pages = teleop_viz::pages::scenario_sections(config.scenario.as_deref(), &config.overrides);
    let results = ResultsOf {
        dir,
        scenario: &sc,
        clock: config.clock,
        instance: &config.instance,
        outcome: &outcome,
        pages: Some(pages),
    };
    let report = convert(results)?;
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    crate::console::out(&format!("results in {}", dir.display()));
    Ok(report_outcome(&Verdict::of_summary(&report.summary, outcome.ending), dir))
}
