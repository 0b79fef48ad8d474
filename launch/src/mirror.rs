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

/// How long before each tick a launched mirror under SCHED_FIFO polls for its
/// torque (BENCHMARKS "Outside plants … In real time": the round trip's p50
/// 34 → 9 µs, its p99.9 296 → 132 µs in one sitting).
pub const LAUNCHED_SPIN: Duration = Duration::from_micros(100);

/// A launched mirror's SCHED_FIFO priority and spin window beside sides at
/// `side_priority`: one level below them, polling for its torque from
/// [`LAUNCHED_SPIN`] before each tick (a side that wakes preempts the polling
/// at once, so the spin never delays a tick: slave wake p99 1.04× the
/// built-in plant's); under SCHED_OTHER neither (a polling plant would
/// compete with the sides for the CPU).
pub fn launched_schedule(side_priority: Option<i32>) -> (Option<i32>, Duration) {
    match side_priority {
        Some(p) => (Some((p - 1).max(1)), LAUNCHED_SPIN),
        None => (None, Duration::ZERO),
    }
}

/// `teleop process <role>-plant`: the mirror as a part of the run the
/// launcher started (`[<side>.plant] launch = "mirror"`), scheduled by
/// [`launched_schedule`], with the side's memory lock and never on its CPU
/// (the two would share it).
pub fn run_launched(config: &ProcessConfig, role: Role, stop: &StopFlag) -> Result<()> {
    let sc = config.scenario()?;
    let ipc = Ipc::new(&config.instance, &format!("{}-plant", role.name()))?;
    let asked = config.rt.request(&sc, Process::from(role));
    let (fifo_priority, spin) = launched_schedule(asked.fifo_priority);
    let rt = teleop_runtime::rt::apply(&teleop_runtime::rt::RtRequest {
        fifo_priority,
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
    let serving = Serving { idle, drills: Default::default(), launched: true, rejoin, spin };
    tracing::info!(realtime = rt.describe().as_str(), spin_us = spin.as_micros() as u64, "ready");
    let served = serve(&sc, role, &ipc, serving, stop)?;
    for line in account(role, &sc, &served) {
        tracing::info!("{line}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_launched_mirror_polls_one_level_below_fifo_sides_and_sleeps_beside_fair_ones() {
        assert_eq!(launched_schedule(Some(80)), (Some(79), LAUNCHED_SPIN));
        assert_eq!(launched_schedule(Some(1)), (Some(1), LAUNCHED_SPIN));
        assert_eq!(launched_schedule(None), (None, Duration::ZERO));
    }
}
