//! `teleop plant`: an outside plant for one side of a run (issue 27). The
//! mirror (`--model two-link`) is the built-in arm in its own process: a
//! virtual-clock run driving it is bit-identical to the built-in plant's.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use teleop_common::scenario::{Overrides, PlantSpec};
use teleop_runtime::ipc::Ipc;
use teleop_runtime::plant::{PlantDrills, Serving};
use teleop_runtime::signals::StopFlag;

use crate::cli::{PlantArgs, PlantModel};
use crate::mirror;

/// Serves the plant until the run's last tick; 0 when it held every one.
pub fn run(args: &PlantArgs) -> Result<ExitCode> {
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s = {}: allowed: a finite number of seconds > 0", args.idle_s);
    }
    teleop_runtime::wire::check_instance(&args.instance).map_err(anyhow::Error::msg)?;
    let sc = Overrides::default().load(args.scenario.as_deref())?;
    let drills = drills(args, &sc)?;
    let spec = sc.side_spec(args.role).plant;
    if spec == PlantSpec::BuiltIn {
        bail!(
            "{}.plant.kind = \"built-in\" in the scenario: allowed: \"external\" (a run of it drives its own arm, never this plant)",
            args.role.name()
        );
    }
    if spec.launched().is_some() {
        bail!(
            "{}.plant.launch = \"mirror\" in the scenario: `teleop run` starts this plant itself; allowed here: a scenario without `launch` (you start the plant)",
            args.role.name()
        );
    }
    if args.spin_us > 10_000 {
        bail!("--spin-us = {}: allowed: 0 to 10000 µs", args.spin_us);
    }
    if let Some(p) = args.rt_priority
        && !(1..=99).contains(&p)
    {
        bail!("--rt-priority = {p}: allowed: 1 to 99");
    }
    let stop = StopFlag::install()?;
    let rt = teleop_runtime::rt::apply(&teleop_runtime::rt::RtRequest {
        fifo_priority: args.rt_priority,
        ..Default::default()
    });
    for w in &rt.warnings {
        crate::console::out(&format!("plant: {w}"));
    }
    // Not a `teleop.` node: the launcher takes a plant started before it for
    // what it is, a participant of the run (listed, not refused).
    let ipc = Ipc::named(&args.instance, &format!("plant.{}", args.role.name()))?;
    let PlantModel::TwoLink = args.model;
    crate::console::out(&format!(
        "plant: {} of {} ({} ticks at {} Hz) on instance {}, waiting for its side",
        args.role.name(),
        sc.name,
        sc.ticks(),
        sc.timing.rate_hz,
        args.instance
    ));
    let (idle, spin) = (Duration::from_secs_f64(args.idle_s), Duration::from_micros(args.spin_us));
    let serving = Serving { idle, drills, launched: false, rejoin: None, spin };
    let held = mirror::serve(&sc, args.role, &ipc, serving, &stop)?;
    for line in mirror::account(args.role, &sc, &held) {
        crate::console::out(&line);
    }
    Ok(if held.ticks == sc.ticks() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// The drills of `args` in ticks of `sc`, each checked: a time inside the run.
fn drills(args: &PlantArgs, sc: &teleop_common::scenario::Scenario) -> Result<PlantDrills> {
    let tick = |flag: &str, t_s: Option<f64>| -> Result<Option<u64>> {
        match t_s {
            None => Ok(None),
            Some(t) if t.is_finite() && (0.0..sc.duration_s).contains(&t) => {
                Ok(Some((t * sc.timing.rate_hz).round() as u64))
            }
            Some(t) => bail!("{flag} = {t}: allowed: a time in the run, 0 <= t < {} s", sc.duration_s),
        }
    };
    if !(args.stall_s.is_finite() && args.stall_s >= 0.0) {
        bail!("--stall-s = {}: allowed: a finite number of seconds >= 0", args.stall_s);
    }
    Ok(PlantDrills {
        stall_at_tick: tick("--stall-at-s", args.stall_at_s)?,
        stall: Duration::from_secs_f64(args.stall_s),
        nan_at_tick: tick("--nan-at-s", args.nan_at_s)?,
    })
}
