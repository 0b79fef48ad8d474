//! `teleop plant`: an outside plant for one side of a run (issue 27). The
//! mirror (`--model two-link`) is the built-in arm in its own process: a
//! virtual-clock run driving it is bit-identical to the built-in plant's.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use teleop_common::control::Role;
use teleop_common::plant::{ModelPlant, TwoLinkArm};
use teleop_common::scenario::{Overrides, PlantSpec};
use teleop_runtime::ipc::Ipc;
use teleop_runtime::signals::StopFlag;

use crate::cli::{PlantArgs, PlantModel};

/// Serves the plant until the run's last tick; 0 when it held every one.
pub fn run(args: &PlantArgs) -> Result<ExitCode> {
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s = {}: allowed: a finite number of seconds > 0", args.idle_s);
    }
    teleop_runtime::wire::check_instance(&args.instance).map_err(anyhow::Error::msg)?;
    let sc = Overrides::default().load(args.scenario.as_deref())?;
    if sc.side_spec(args.role).plant == PlantSpec::BuiltIn {
        bail!(
            "{}.plant.kind = \"built-in\" in the scenario: allowed: \"external\" (a run of it drives its own arm, never this plant)",
            args.role.name()
        );
    }
    let stop = StopFlag::install()?;
    // Not a `teleop.` node: the launcher takes a plant started before it for
    // what it is, a participant of the run (listed, not refused).
    let ipc = Ipc::named(&args.instance, &format!("plant.{}", args.role.name()))?;
    let me = sc.side_spec(args.role);
    let (arm, idle) = (TwoLinkArm::new(me.arm), Duration::from_secs_f64(args.idle_s));
    let PlantModel::TwoLink = args.model;
    crate::console::out(&format!(
        "plant: {} of {} ({} ticks at {} Hz) on instance {}, waiting for its side",
        args.role.name(),
        sc.name,
        sc.ticks(),
        sc.timing.rate_hz,
        args.instance
    ));
    let held = match args.role {
        Role::Master => {
            let load = teleop_master::ScriptedOperator::new(sc.human.clone());
            let plant = ModelPlant::new(arm, load, sc.timing, me.initial);
            teleop_runtime::plant::serve(&ipc, args.role, sc.ticks(), plant, idle, &stop)?
        }
        Role::Slave => {
            let load = teleop_slave::ModelledEnvironment::new(sc.environment);
            let plant = ModelPlant::new(arm, load, sc.timing, me.initial);
            teleop_runtime::plant::serve(&ipc, args.role, sc.ticks(), plant, idle, &stop)?
        }
    };
    crate::console::out(&format!("plant: held {held} of {} ticks", sc.ticks()));
    Ok(if held == sc.ticks() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
