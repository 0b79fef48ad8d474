//! The mirror plant (issue 27): the scenario's two-link arm under its role's
//! outside load, integrated exactly as the built-in plant, in its own process
//! behind the plant services (docs/WIRE.md). `teleop plant` runs it for a user;
//! with `[<side>.plant] launch = "mirror"` the launcher runs it as a part of the
//! run ([`run_launched`]: READY, DONE or STOPPED on the status service, and
//! under `on_fault = "hold"` restarted where its side last saw the arm).

use std::time::Duration;

use anyhow::Result;
use teleop_common::control::Role;
use teleop_common::plant::{ModelPlant, TwoLinkArm};
use teleop_common::scenario::Scenario;
use teleop_common::vocab::Process;
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::ipc::Ipc;
use teleop_runtime::plant::{Served, Serving, side_last_seen};
use teleop_runtime::signals::StopFlag;

/// How long a restarted mirror waits for its side's next sample (the side
/// publishes one every tick while it runs).
pub const REJOIN_WAIT: Duration = Duration::from_secs(2);

/// Serves `role`'s plant of `sc` on `ipc` until the run's last tick.
pub fn serve(sc: &Scenario, role: Role, ipc: &Ipc, serving: Serving, stop: &StopFlag) -> Result<Served> {
    let me = sc.side_spec(role);
    let arm = TwoLinkArm::new(me.arm);
    let served = match role {
        Role::Master => {
            let load = teleop_master::ScriptedOperator::new(sc.human.clone());
            let plant = ModelPlant::new(arm, load, sc.timing, me.initial);
            teleop_runtime::plant::serve(ipc, role, (sc.ticks(), plant), serving, stop)?
        }
        Role::Slave => {
            let load = teleop_slave::ModelledEnvironment::new(sc.environment);
            let plant = ModelPlant::new(arm, load, sc.timing, me.initial);
            teleop_runtime::plant::serve(ipc, role, (sc.ticks(), plant), serving, stop)?
        }
    };
    Ok(served)
}

/// What the mirror says at its end: the ticks it moved through, a side that
/// stopped early, and its answer time (tick instant → state published).
pub fn account(role: Role, sc: &Scenario, served: &Served) -> Vec<String> {
    let mut lines = vec![format!(
        "plant: moved through {} of {} ticks ({} held with the previous torque: theirs never came)",
        served.ticks,
        sc.ticks(),
        served.held_without_torque
    )];
    if served.side_stopped {
        lines.push(format!(
            "plant: the {} stopped at tick {} of {}, before the end of its run",
            role.name(),
            served.ticks,
            sc.ticks()
        ));
    }
    let h = &served.answer_ns;
    if !h.is_empty() {
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        lines.push(format!(
            "plant: tick instant -> state published (µs): p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} over {} ticks",
            us(0.5),
            us(0.99),
            us(0.999),
            h.max() as f64 / 1e3,
            h.len()
        ));
    }
    lines
}

/// `teleop process <role>-plant`: the mirror as a part of the run the
/// launcher started (`[<side>.plant] launch = "mirror"`), with the side's
/// SCHED_FIFO priority and memory lock, never on its CPU (the two would share
/// it), sleeping on its wake event: in a ten-minute pair of runs polling
/// (`teleop plant --spin-us`) cut the round trip's p50 but not the late
/// states (BENCHMARKS "A polling mirror").
pub fn run_launched(config: &ProcessConfig, role: Role, stop: &StopFlag) -> Result<()> {
    let sc = config.scenario()?;
    let ipc = Ipc::new(&config.instance, &format!("{}-plant", role.name()))?;
    let asked = config.rt.request(&sc, Process::from(role));
    let rt = teleop_runtime::rt::apply(&teleop_runtime::rt::RtRequest {
        fifo_priority: asked.fifo_priority,
        mlock: asked.mlock,
        ..Default::default()
    });
    for w in &rt.warnings {
        tracing::warn!("{w}");
    }
    let rejoin = match config.rejoin {
        None => None,
        Some(r) => {
            let (k, arm) = side_last_seen(&ipc, role, REJOIN_WAIT)?;
            tracing::warn!(restart = r.count, side_tick = k, q = ?arm.q.as_slice(), "restarted: rejoining the run where the side last saw the arm");
            Some((k, arm))
        }
    };
    let idle = Duration::from_secs_f64(10.0 + sc.network.tm_s.max(sc.network.ts_s));
    let serving = Serving { idle, drills: Default::default(), launched: true, rejoin, spin: Duration::ZERO };
    tracing::info!(realtime = rt.describe().as_str(), "ready");
    let served = serve(&sc, role, &ipc, serving, stop)?;
    for line in account(role, &sc, &served) {
        tracing::info!("{line}");
    }
    Ok(())
}
