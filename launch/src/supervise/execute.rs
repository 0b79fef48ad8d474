//! [`execute`]: a plan's run from its checks to its children's end.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_common::scenario::Scenario;
use teleop_record::dir::{CHANNEL_LOG_BYTES, CSV_ROW_BYTES, DiskNeed, TICK_LOG_BYTES, TIMING_LOG_BYTES};
use teleop_record::outcome::{Ending, Outcome};
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::signals::StopFlag;
use teleop_runtime::wire::{Control, Status, services};

use super::processes::{InstanceLock, Processes, Services, claim_instance};
use super::{Observer, Supervisor, setup_of};
use crate::plan::RunPlan;

/// A run whose children have ended: where its results are and how it ended.
/// It holds the instance (its lock, its node, the stop flag) until dropped,
/// so that nothing else takes the instance while the results are written.
#[derive(Debug)]
pub struct Executed {
    /// The run directory.
    pub out: PathBuf,
    /// How supervision ended.
    pub outcome: Outcome,
    _lock: InstanceLock,
    _ipc: Ipc,
    _stop: StopFlag,
}

/// What a run writes: the sides' logs and CSVs (a soak: timing-only logs and
/// no CSVs) and the channel's log.
fn disk_needs(sc: &Scenario, soak: bool) -> Vec<DiskNeed> {
    let ticks = sc.ticks() + 1;
    let mut needs = vec![DiskNeed {
        what: "master.tlog and slave.tlog".into(),
        bytes: 2 * ticks * if soak { TIMING_LOG_BYTES } else { TICK_LOG_BYTES },
    }];
    needs.push(DiskNeed { what: "channel.tlog".into(), bytes: 2 * ticks * CHANNEL_LOG_BYTES });
    if !soak {
        needs.push(DiskNeed { what: "master.csv and slave.csv".into(), bytes: 2 * ticks * CSV_ROW_BYTES });
    }
    needs
}

/// The run directory: `--out` (checked, and with `--force` cleared of an
/// earlier run's logs) or a fresh one.
fn run_dir(plan: &RunPlan) -> Result<PathBuf> {
    match &plan.out {
        Some(d) => {
            teleop_record::dir::check_out_dir(d, plan.force)?;
            if plan.force {
                teleop_record::dir::remove_run_logs(d)?;
            }
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            Ok(d.clone())
        }
        None => teleop_record::dir::fresh_run_dir(&format!("run-{}", plan.scenario.name)),
    }
}

/// Writes `process.json` (and the scenario's copy and profiles record) into
/// `out`; returns its path.
fn write_config(plan: &RunPlan, out: &Path) -> Result<PathBuf> {
    let scenario = plan.scenario_file();
    Ok(ProcessConfig {
        run_id: teleop_common::run_id::new_run_id(),
        instance: plan.instance.clone(),
        out: std::fs::canonicalize(out).unwrap_or_else(|_| out.to_path_buf()),
        scenario_sha256: {
            crate::simulate::keep_profiles_record(&plan.scenario, out)?;
            crate::simulate::keep_scenario_copy(scenario.as_deref(), out)?
        },
        scenario,
        overrides: plan.overrides.clone(),
        clock: plan.clock,
        rt: plan.rt.clone(),
        rejoin: None,
        split: plan.split.clone(),
    }
    .write(out)?)
}

/// Starts, supervises and stops the processes `plan` asks for; `observer`
/// sees them while they run. The logs are left for the caller to turn into
/// results, whatever the outcome.
pub fn execute(plan: &RunPlan, observer: &mut dyn Observer) -> Result<Executed> {
    let sc = &plan.scenario;
    teleop_record::dir::check_disk(
        plan.out.as_deref().unwrap_or(Path::new("runs")),
        &disk_needs(sc, plan.soak),
    )?;
    let lock = claim_instance(&plan.instance)?;
    let out = run_dir(plan)?;
    crate::console::log_to(&out)
        .with_context(|| format!("creating {}", out.join(crate::console::LAUNCH_LOG).display()))?;
    let stop = StopFlag::install().context("installing signal handlers")?;
    let ipc = Ipc::new(&plan.instance, "launch")?;
    let control = ipc.publisher::<Control>(services::CONTROL)?;
    let statuses = ipc.subscriber::<Status>(services::STATUS)?;
    let config = write_config(plan, &out)?;
    let setup = setup_of(plan);
    if let Some(s) = &plan.split {
        crate::console::err(&format!(
            "[launch] {} host of link {:?}: {} (listen {:?}, connect {:?}); {}; waiting up to {} s for the other host",
            s.role.name(),
            s.link,
            "side, channel for the incoming direction, bridge",
            s.listen,
            s.connect,
            match &s.keys {
                Some(dir) => format!("mutual TLS with the keys of {}", dir.display()),
                None => "INSECURE: plain TCP, no authentication (--insecure)".into(),
            },
            s.wait_s
        ));
    }
    let control_in =
        if setup.start_from_remote { Some(ipc.subscriber::<Control>(services::CONTROL)?) } else { None };
    let children =
        Processes::start(&setup.parts, &config, Services { statuses, control, control_in }, stop.clone())?;
    let mut supervisor = Supervisor::new(children, setup);
    let outcome = supervisor.run(&mut |pids| observer.on_poll(pids, &out));
    let mut children = supervisor.children;
    if outcome.ending != Ending::RanToEnd {
        children.stop_all();
    }
    children.join_output();
    Ok(Executed { out, outcome, _lock: lock, _ipc: ipc, _stop: stop })
}
