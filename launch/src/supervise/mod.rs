//! The launcher's supervision of a run (MODEL §7a "Supervision"): the
//! instance and its children, a policy of pure functions ([`policy`]: restart
//! or stop, early end, what a fault is), and [`execute`], which starts the
//! children a [`RunPlan`] asks for and follows them to an [`Outcome`].
//!
//! The loop ([`Supervisor`]) sees its children only through [`Children`]:
//! [`processes::Processes`] are the real ones (child processes and the
//! iceoryx2 status and control services); the unit tests drive it with a fake
//! child set in virtual time, as copper's supervisor is driven with a fake.

pub mod policy;
pub mod processes;

mod execute;

use std::time::Duration;

use teleop_common::control::Role;
use teleop_common::vocab::{ClockMode, PerProcess, Process};
use teleop_record::outcome::{Ending, Outcome};
use teleop_record::summary::{Fault, FaultCause};

pub use crate::part::Part;
pub use execute::{Executed, execute};
use policy::{EarlyEnd, READY_TIMEOUT, Reports, RestartPolicy, SUPERVISE_EVERY, early_end};

use crate::plan::RunPlan;

/// What [`Supervisor::run`] calls about every 10 ms with the children's pids.
pub type OnPoll<'a> = dyn FnMut(&[(Process, u32)]) + 'a;

/// How a child ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exit {
    /// It exited with status 0.
    pub success: bool,
    /// A signal killed it.
    pub signalled: bool,
    /// `ended with exit status 1: <its last error line>`, `ended with signal SIGKILL`.
    pub described: String,
}

/// What a child said of itself on the status service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Report {
    /// Ready for START.
    Ready,
    /// Ran to the end.
    Done,
    /// Ended early, on a signal.
    Stopped,
}

/// What the master host said, on a slave host (through the bridge).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemoteCommand {
    /// START, with tick 0 in this host's clock.
    Start {
        /// Tick 0 (ns, CLOCK_MONOTONIC of this host).
        epoch_ns: u64,
    },
    /// STOP.
    Stop,
}

/// The children as the supervisor sees them, and its clock: the real
/// processes ([`processes::Processes`]) or a fake, in virtual time.
pub trait Children {
    /// Starts `part` again (`restart`: its count and the run's tick 0),
    /// replacing the child that died.
    fn restart(&mut self, part: Part, restart: (u32, u64)) -> anyhow::Result<()>;
    /// How the current child of `part` ended (`None`: it runs).
    fn exit_of(&mut self, part: Part) -> Option<Exit>;
    /// What the children reported since last asked.
    fn reports(&mut self) -> Vec<(Part, Report)>;
    /// Publishes START with tick 0 at `epoch_ns`; false if it could not.
    fn publish_start(&mut self, epoch_ns: u64) -> bool;
    /// Keeps tick 0's instant in both clocks (`start.json`); what cannot be
    /// kept is said, and the run goes on (its MCAP then takes the run id's
    /// time).
    fn record_start(&mut self, _epoch_ns: u64) {}
    /// On a slave host: the master host's command, if one came.
    fn remote_command(&mut self) -> Option<RemoteCommand>;
    /// The running processes' pids.
    fn pids(&self) -> Vec<(Process, u32)>;
    /// SIGINT or SIGTERM reached the launcher.
    fn interrupted(&self) -> bool;
    /// CLOCK_MONOTONIC (ns).
    fn now_ns(&self) -> u64;
    /// Waits `d`.
    fn sleep(&mut self, d: Duration);
    /// Tells a line (the console, `launch.log`).
    fn say(&mut self, line: &str);
}

/// What a caller of [`execute`] sees while the run goes.
pub trait Observer {
    /// About every 10 ms, with the children's pids and the run directory.
    fn on_poll(&mut self, pids: &[(Process, u32)], out: &std::path::Path);
}

/// An observer that looks at nothing.
impl Observer for () {
    fn on_poll(&mut self, _: &[(Process, u32)], _: &std::path::Path) {}
}

/// The supervisor's view of the run: its parts, what they said, the policy,
/// and the faults so far.
#[derive(Debug)]
pub struct Supervisor<C: Children> {
    /// The children.
    pub children: C,
    /// What this launcher started (all three; on a host of a run across two
    /// hosts its side, its channel and the bridge), in order.
    parts: Vec<Part>,
    reports: Reports,
    /// On a slave host: START comes from the master host (through the bridge).
    start_from_remote: bool,
    /// Across hosts: how long to wait for the other host.
    remote_wait: Duration,
    /// Tick 0's time, once START went out.
    epoch_ns: Option<u64>,
    policy: RestartPolicy,
    /// The run's length and longest delay (s).
    duration_s: f64,
    max_delay_s: f64,
    restarts: PerProcess<u32>,
    bridge_restarts: u32,
    plant_restarts: teleop_common::vocab::PerRole<u32>,
    faults: Vec<Fault>,
}

/// What a supervisor is set up with.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The parts started, in order.
    pub parts: Vec<Part>,
    /// A slave host of a run across two hosts: START comes from the master host.
    pub start_from_remote: bool,
    /// Across hosts: how long to wait for the other host (zero on one host).
    pub remote_wait: Duration,
    /// The restart policy.
    pub policy: RestartPolicy,
    /// The longest delay of the scenario (s).
    pub max_delay_s: f64,
}

impl<C: Children> Supervisor<C> {
    /// A supervisor of `children`, started as `setup` says.
    pub fn new(children: C, setup: Setup) -> Self {
        Self {
            children,
            parts: setup.parts,
            reports: Reports::default(),
            start_from_remote: setup.start_from_remote,
            remote_wait: setup.remote_wait,
            epoch_ns: None,
            duration_s: setup.policy.duration_s,
            policy: setup.policy,
            max_delay_s: setup.max_delay_s,
            restarts: PerProcess::default(),
            bridge_restarts: 0,
            plant_restarts: teleop_common::vocab::PerRole::default(),
            faults: Vec::new(),
        }
    }

    fn restarts_of(&mut self, part: Part) -> &mut u32 {
        match part {
            Part::Process(p) => &mut self.restarts[p],
            Part::Bridge => &mut self.bridge_restarts,
            Part::Plant(r) => &mut self.plant_restarts[r],
        }
    }

    fn across_hosts(&self) -> bool {
        !self.remote_wait.is_zero()
    }

    fn elapsed(&self, since_ns: u64) -> Duration {
        Duration::from_nanos(self.children.now_ns().saturating_sub(since_ns))
    }

    /// Waits for READY from every part, hands them one epoch, and follows them
    /// to the end; `on_poll` sees the pids about every 10 ms.
    pub fn run(&mut self, on_poll: &mut OnPoll<'_>) -> Outcome {
        if let Err(outcome) = self.wait_for_ready() {
            return outcome;
        }
        let epoch_ns = if self.start_from_remote {
            // A slave host: the master host's START, through the bridge.
            match self.wait_for_start() {
                Ok(e) => e,
                Err(outcome) => return outcome,
            }
        } else {
            let epoch_ns = policy::epoch_ns(self.policy.clock, self.children.now_ns(), self.across_hosts());
            if !self.children.publish_start(epoch_ns) {
                return Outcome::run_fault(&FaultCause::StartNotPublished);
            }
            epoch_ns
        };
        self.epoch_ns = Some(epoch_ns);
        self.children.record_start(epoch_ns);
        self.children.say(&format!("[launch] start: tick 0 at CLOCK_MONOTONIC {epoch_ns} ns"));
        let limit =
            policy::run_limit(self.policy.clock, self.duration_s, self.max_delay_s, self.across_hosts());
        let started = self.children.now_ns();
        loop {
            if let Err(outcome) = self.check() {
                return outcome;
            }
            let exits = self.exits();
            if exits.iter().all(|(_, e)| e.is_some()) {
                return Outcome { ending: Ending::RanToEnd, faults: std::mem::take(&mut self.faults) };
            }
            if self.elapsed(started) > limit {
                return self.overran(limit, &exits);
            }
            let pids = self.children.pids();
            on_poll(&pids);
            self.children.sleep(SUPERVISE_EVERY);
        }
    }

    /// The run went past its limit: a fault naming what still runs (a stopped
    /// or frozen process), after the faults so far.
    fn overran(&mut self, limit: Duration, exits: &[(Part, Option<Exit>)]) -> Outcome {
        let running: Vec<Part> = exits.iter().filter(|(_, e)| e.is_none()).map(|(p, _)| *p).collect();
        let names = running.iter().map(|p| p.name().to_string()).collect();
        let mut o = Outcome::run_fault(&FaultCause::Overran { limit, running: names });
        if let Some(f) = o.faults.first_mut() {
            f.process = running.first().and_then(|p| p.process());
            f.t_s = Some(self.duration_s);
        }
        o.faults.splice(0..0, std::mem::take(&mut self.faults));
        o
    }

    fn exits(&mut self) -> Vec<(Part, Option<Exit>)> {
        let parts = self.parts.clone();
        parts.into_iter().map(|p| (p, self.children.exit_of(p))).collect()
    }

    /// Until every part is READY (across hosts the bridge is ready once the
    /// other host is).
    fn wait_for_ready(&mut self) -> Result<(), Outcome> {
        let t0 = self.children.now_ns();
        let timeout = READY_TIMEOUT + self.remote_wait;
        while !self.parts.iter().all(|p| self.reports.ready.contains(p)) {
            self.check()?;
            if self.elapsed(t0) > timeout {
                let ready = self.reports.ready.iter().map(|p| p.name().to_string()).collect();
                return Err(Outcome::run_fault(&FaultCause::NotReady { timeout, ready }));
            }
            self.children.sleep(SUPERVISE_EVERY);
        }
        Ok(())
    }

    /// A slave host: until the master host's START arrives (the bridge
    /// publishes it with the epoch in this host's clock).
    fn wait_for_start(&mut self) -> Result<u64, Outcome> {
        let t0 = self.children.now_ns();
        loop {
            self.check()?;
            if let Some(c) = self.children.remote_command() {
                match c {
                    RemoteCommand::Start { epoch_ns } => return Ok(epoch_ns),
                    RemoteCommand::Stop => {
                        return Err(Outcome::run_fault(&FaultCause::StoppedBeforeStart));
                    }
                }
            }
            if self.elapsed(t0) > self.remote_wait {
                return Err(Outcome::run_fault(&FaultCause::NoStartWithin { wait: self.remote_wait }));
            }
            self.children.sleep(Duration::from_millis(1));
        }
    }

    /// Takes reports and exits. A child that failed or ended early (whatever
    /// its exit status) is a fault: under `on_fault = "hold"` it is restarted
    /// (at most `max_restarts` times, realtime clock only) and the run goes on;
    /// otherwise the run ends. A stop request ends the run.
    fn check(&mut self) -> Result<(), Outcome> {
        if self.children.interrupted() {
            return Err(self.ended(Ending::Interrupted, None));
        }
        for (p, r) in self.children.reports() {
            let list = match r {
                Report::Ready => &mut self.reports.ready,
                Report::Done => &mut self.reports.done,
                Report::Stopped => &mut self.reports.stopped,
            };
            if !list.contains(&p) {
                list.push(p);
            }
        }
        if self.reports.stopped.contains(&Part::Bridge) {
            // Across hosts: the other host stopped the run (its Ctrl-C, its
            // fault), and the bridge stopped this host's processes: an
            // interruption here too, not faults to restart.
            self.children.say("[launch] the other host stopped the run");
            return Err(self.ended(Ending::Interrupted, None));
        }
        let exits = self.exits();
        let Some(EarlyEnd { part, what, signalled }) = early_end(&exits, &self.reports) else {
            return Ok(());
        };
        // A Ctrl-C reaches every process of the terminal at once: a child may
        // report its stop before the launcher's own flag is seen. (A child a
        // signal killed was not stopped by a Ctrl-C: no need to wait.)
        for _ in 0..if signalled { 0 } else { 20 } {
            if self.children.interrupted() {
                return Err(self.ended(Ending::Interrupted, None));
            }
            self.children.sleep(Duration::from_millis(5));
        }
        self.restart_or_stop(part, FaultCause::Ended { part: part.name().to_string(), how: what })
    }

    /// A part that ended early: restarted if the policy allows, else the end
    /// of the run.
    fn restart_or_stop(&mut self, part: Part, ended: FaultCause) -> Result<(), Outcome> {
        let now = self.children.now_ns();
        // Run time on a wall clock only: a virtual clock's tick 0 is no
        // instant, so the wall time since it is no time of the run.
        let t_s = self
            .epoch_ns
            .filter(|_| self.policy.clock == ClockMode::Realtime)
            .map(|e| now.saturating_sub(e) as f64 * 1e-9);
        let restarts = *self.restarts_of(part);
        let refusal = self.policy.refusal(t_s, restarts);
        let Some(epoch_ns) = self.epoch_ns.filter(|_| refusal.is_none()) else {
            let why = refusal.unwrap_or_else(|| "not restarted: the run had not started".into());
            let fault =
                Fault::new(t_s, part.process(), &FaultCause::NotRestarted { ended: Box::new(ended), why });
            return Err(self.ended(Ending::Stopped, Some(fault)));
        };
        let n = restarts + 1;
        match self.children.restart(part, (n, epoch_ns)) {
            Ok(()) => {
                *self.restarts_of(part) = n;
                let of = self.policy.max_restarts;
                self.children.say(&format!("[launch] {ended}: restarting it ({n} of {of})"));
                let cause = FaultCause::Restarted { ended: Box::new(ended), count: n, max: of };
                self.faults.push(Fault::new(t_s, part.process(), &cause));
                self.reports.forget_end(part);
                Ok(())
            }
            Err(e) => {
                let cause = FaultCause::RestartFailed { ended: Box::new(ended), error: format!("{e:#}") };
                let fault = Fault::new(t_s, part.process(), &cause);
                Err(self.ended(Ending::Stopped, Some(fault)))
            }
        }
    }

    fn ended(&mut self, ending: Ending, last: Option<Fault>) -> Outcome {
        let mut faults = std::mem::take(&mut self.faults);
        faults.extend(last);
        Outcome { ending, faults }
    }
}

/// The plan's restart policy and supervision setup.
pub fn setup_of(plan: &RunPlan) -> Setup {
    let sc = &plan.scenario;
    // A plant Teleop launches starts before its side (whose first tick reads
    // it); only this host's side's, across hosts.
    let plants = [Role::Master, Role::Slave]
        .into_iter()
        .filter(|r| sc.side_spec(*r).plant.launched().is_some())
        .filter(|r| plan.split.as_ref().is_none_or(|s| s.role == *r))
        .map(Part::Plant);
    let parts: Vec<Part> = match &plan.split {
        None => plants.chain(Process::ALL.into_iter().map(Part::Process)).collect(),
        Some(s) => plants
            .chain([Part::Process(Process::Channel), Part::Process(s.role.into()), Part::Bridge])
            .collect(),
    };
    Setup {
        parts,
        start_from_remote: plan.split.as_ref().is_some_and(|s| s.role == Role::Slave),
        remote_wait: plan.split.as_ref().map_or(Duration::ZERO, |s| Duration::from_secs_f64(s.wait_s)),
        policy: RestartPolicy {
            on_fault: sc.safety.on_fault,
            max_restarts: sc.safety.max_restarts,
            clock: plan.clock,
            duration_s: sc.duration_s,
        },
        max_delay_s: sc.network.tm_s.max(sc.network.ts_s),
    }
}

#[cfg(test)]
mod tests;
