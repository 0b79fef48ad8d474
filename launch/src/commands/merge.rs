//! `teleop merge MASTER_DIR SLAVE_DIR`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use teleop_common::vocab::Process;
use teleop_record::hosts::RemoteLogs;
use teleop_record::outcome::{Verdict, outcome_from_logs_of};
use teleop_record::summary::{comparison_table, runtime_table};
use teleop_runtime::args::ProcessConfig;

use crate::cli::MergeArgs;
use crate::results::{ResultsOf, convert_from, report_outcome, with_remote_outcome};

/// `teleop merge MASTER_DIR SLAVE_DIR`: the merged results of a run across
/// two hosts from both hosts' run directories.
pub fn run(args: &MergeArgs) -> Result<ExitCode> {
    use teleop_common::control::Role;
    let config = host_config(&args.master_dir, Role::Master)?;
    let theirs = host_config(&args.slave_dir, Role::Slave)?;
    let link = config.split.as_ref().map_or(String::new(), |s| s.link.clone());
    if theirs.split.as_ref().map(|s| &s.link) != Some(&link) {
        bail!(
            "{} and {} are hosts of different links ({:?} and {:?})",
            args.master_dir.display(),
            args.slave_dir.display(),
            link,
            theirs.split.as_ref().map(|s| s.link.clone()).unwrap_or_default()
        );
    }
    // The slave host of this very run: its run id is the one the master
    // host's bridge heard in its Hello (checked before anything is copied).
    let peer =
        teleop_record::hosts::BridgeReport::read(&args.master_dir).map(|b| b.peer_run_id).unwrap_or_default();
    if !peer.is_empty() && !theirs.run_id.is_empty() && peer != theirs.run_id {
        bail!(
            "{} is the slave host's directory of run {}, but {} ran with the slave host's run {peer} (its {}): \
             files of two runs are never mixed",
            args.slave_dir.display(),
            theirs.run_id,
            args.master_dir.display(),
            teleop_record::dir::BRIDGE_REPORT
        );
    }
    let remote = args.master_dir.join(teleop_record::dir::REMOTE);
    std::fs::create_dir_all(&remote).with_context(|| format!("creating {}", remote.display()))?;
    for (name, _) in teleop_bridge::served_files(&args.slave_dir) {
        std::fs::copy(args.slave_dir.join(&name), remote.join(&name))
            .with_context(|| format!("copying {} into {}", name, remote.display()))?;
    }
    // The run's own copy of its scenario (checked against its hash): the
    // directories may be merged on another machine, the original gone.
    let sc = crate::simulate::scenario_of_run(
        &args.master_dir,
        config.scenario.as_deref(),
        config.scenario_sha256.as_deref(),
        &config.overrides,
    )?;
    let Some(remote) = RemoteLogs::of(&args.master_dir, &link) else {
        bail!("{}: no slave.tlog: not the slave host's run directory", args.slave_dir.display());
    };
    let local = outcome_from_logs_of(&args.master_dir, &sc, &[Process::Master, Process::Channel], false)?;
    let outcome = with_remote_outcome(&local, &remote.dir, &sc)?;
    let pages = teleop_viz::pages::scenario_sections(config.scenario.as_deref(), &config.overrides);
    let results = ResultsOf {
        dir: &args.master_dir,
        scenario: &sc,
        clock: config.clock,
        instance: &config.instance,
        outcome: &outcome,
        pages: Some(pages),
    };
    let report = convert_from(results, Some(&remote))?;
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    for line in report.summary.hosts.iter().flat_map(|h| h.lines()) {
        crate::console::out(&line);
    }
    crate::console::out(&format!("results in {}", args.master_dir.display()));
    Ok(report_outcome(&Verdict::of_summary(&report.summary, outcome.ending), &args.master_dir))
}

/// The process configuration of one host's directory of a run across two
/// hosts, refused unless it is that role's.
fn host_config(dir: &Path, role: teleop_common::control::Role) -> Result<ProcessConfig> {
    if !dir.is_dir() {
        bail!("{}: no such directory", dir.display());
    }
    let path = dir.join(teleop_runtime::args::CONFIG_FILE);
    // The error keeps its cause (`No such file or directory`).
    let c = ProcessConfig::read(&path).map_err(anyhow::Error::new)?;
    match &c.split {
        Some(s) if s.role == role => Ok(c),
        _ => bail!(
            "{}: not the {} host's directory of a run across two hosts (its {} has no split with role {})",
            dir.display(),
            role.name(),
            teleop_runtime::args::CONFIG_FILE,
            role.name()
        ),
    }
}
