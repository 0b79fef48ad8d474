//! The supervisor driven by a fake child set in virtual time: every policy
//! decision (restart or stop, early end, interruption, time limits, a slave
//! host's START) without a process, a service or a real second.

use std::collections::HashMap;
use std::time::Duration;

use teleop_common::scenario::OnFault;
use teleop_common::vocab::{ClockMode, Process};
use teleop_record::outcome::Ending;
use teleop_record::summary::FaultCause;

use super::policy::{EPOCH_MARGIN_NS, READY_TIMEOUT, RestartPolicy};
use super::*;

const M: Part = Part::Process(Process::Master);
const S: Part = Part::Process(Process::Slave);
const C: Part = Part::Process(Process::Channel);
const T0: u64 = 1_000_000_000;

/// One life of a fake child, times from its start (ns).
#[derive(Debug, Clone)]
struct Life {
    /// READY this long after it starts (`None`: never).
    ready_after: Option<u64>,
    /// It ends this long after tick 0 (`None`: it never ends), with this exit
    /// and, before it, DONE (ran to its end) or STOPPED or nothing.
    ends_after_epoch: Option<u64>,
    exit: Exit,
    says: Option<Report>,
}

fn done_at(t_s: f64) -> Life {
    Life {
        ready_after: Some(1_000_000),
        ends_after_epoch: Some((t_s * 1e9) as u64),
        exit: Exit { success: true, signalled: false, described: "ended with exit status 0".into() },
        says: Some(Report::Done),
    }
}

fn killed_at(t_s: f64) -> Life {
    Life {
        ends_after_epoch: Some((t_s * 1e9) as u64),
        exit: Exit { success: false, signalled: true, described: "ended with signal SIGKILL".into() },
        says: None,
        ..done_at(0.0)
    }
}

/// The fake child set: each part's lives in order (a restart starts the
/// next), a virtual clock that sleeping advances, what was said and started.
#[derive(Debug, Default)]
struct Fake {
    now: u64,
    lives: HashMap<Part, Vec<Life>>,
    /// Each part's current life: its index and start time.
    current: HashMap<Part, (usize, u64)>,
    reported: Vec<(Part, Report)>,
    epoch: Option<u64>,
    started: Vec<(Part, (u32, u64))>,
    said: Vec<String>,
    interrupt_at: Option<u64>,
    remote: Vec<(u64, RemoteCommand)>,
    start_fails: bool,
}

impl Fake {
    fn new(lives: &[(Part, Vec<Life>)]) -> Self {
        let mut f = Self { now: T0, ..Self::default() };
        for (p, l) in lives {
            f.lives.insert(*p, l.clone());
            f.current.insert(*p, (0, T0));
        }
        f
    }

    fn life(&self, part: Part) -> Option<&Life> {
        let (i, _) = self.current.get(&part)?;
        self.lives.get(&part)?.get(*i)
    }

    /// When the current life of `part` ends (ns), if it does.
    fn end_of(&self, part: Part) -> Option<u64> {
        let life = self.life(part)?;
        Some(self.epoch? + life.ends_after_epoch?)
    }
}

impl Children for Fake {
    fn restart(&mut self, part: Part, restart: (u32, u64)) -> anyhow::Result<()> {
        let (i, _) = self.current[&part];
        if i + 1 >= self.lives[&part].len() {
            anyhow::bail!("no further life scripted");
        }
        self.current.insert(part, (i + 1, self.now));
        self.started.push((part, restart));
        Ok(())
    }

    fn exit_of(&mut self, part: Part) -> Option<Exit> {
        let end = self.end_of(part)?;
        (self.now >= end).then(|| self.life(part).map(|l| l.exit.clone())).flatten()
    }

    fn reports(&mut self) -> Vec<(Part, Report)> {
        let mut out = Vec::new();
        let parts: Vec<Part> = self.current.keys().copied().collect();
        for p in parts {
            let (_, since) = self.current[&p];
            let Some(life) = self.life(p).cloned() else { continue };
            if life.ready_after.is_some_and(|r| self.now >= since + r) {
                out.push((p, Report::Ready));
            }
            if let (Some(end), Some(says)) = (self.end_of(p), life.says)
                && self.now >= end
            {
                out.push((p, says));
            }
        }
        out.retain(|r| !self.reported.contains(r));
        self.reported.extend(out.iter().copied());
        out
    }

    fn publish_start(&mut self, epoch_ns: u64) -> bool {
        if self.start_fails {
            return false;
        }
        self.epoch = Some(epoch_ns);
        true
    }

    fn remote_command(&mut self) -> Option<RemoteCommand> {
        let i = self.remote.iter().position(|(at, _)| self.now >= *at)?;
        let (_, c) = self.remote.remove(i);
        if let RemoteCommand::Start { epoch_ns } = c {
            self.epoch = Some(epoch_ns);
        }
        Some(c)
    }

    fn pids(&self) -> Vec<(Process, u32)> {
        self.current.keys().filter_map(|p| Some((p.process()?, 1))).collect()
    }

    fn interrupted(&self) -> bool {
        self.interrupt_at.is_some_and(|t| self.now >= t)
    }

    fn now_ns(&self) -> u64 {
        self.now
    }

    fn sleep(&mut self, d: Duration) {
        self.now += d.as_nanos() as u64;
    }

    fn say(&mut self, line: &str) {
        self.said.push(line.to_string());
    }

    // A restart's READY comes from its new life: forget the old one's.
}

fn policy(on_fault: OnFault, max_restarts: u32) -> RestartPolicy {
    RestartPolicy { on_fault, max_restarts, clock: ClockMode::Realtime, duration_s: 6.0 }
}

fn setup(policy: RestartPolicy) -> Setup {
    Setup {
        parts: vec![M, S, C],
        start_from_remote: false,
        remote_wait: Duration::ZERO,
        policy,
        max_delay_s: 0.6,
    }
}

fn supervise(fake: Fake, setup: Setup) -> (Outcome, Fake) {
    let mut s = Supervisor::new(fake, setup);
    let mut polls = 0;
    let outcome = s.run(&mut |_| polls += 1);
    (outcome, s.children)
}

#[test]
fn three_children_that_run_to_their_end_complete_the_run() {
    let fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![done_at(6.0)]), (C, vec![done_at(6.1)])]);
    let (outcome, fake) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome, Outcome::COMPLETED);
    let epoch = fake.epoch.expect("START went out");
    assert!(epoch >= T0 + EPOCH_MARGIN_NS, "tick 0 is a margin after START");
    assert!(fake.said.iter().any(|l| l == &format!("[launch] start: tick 0 at CLOCK_MONOTONIC {epoch} ns")));
    assert!(fake.now >= epoch + 6_100_000_000, "the run is followed to its last child's end");
}

#[test]
fn a_child_killed_under_hold_is_restarted_with_the_run_s_epoch_and_the_fault_kept() {
    let fake = Fake::new(&[
        (M, vec![done_at(6.0)]),
        (S, vec![killed_at(2.0), done_at(6.0)]),
        (C, vec![done_at(6.0)]),
    ]);
    let (outcome, fake) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome.ending, Ending::RanToEnd);
    let epoch = fake.epoch.expect("epoch");
    assert_eq!(fake.started, vec![(S, (1, epoch))], "restart 1, in the same epoch");
    assert_eq!(outcome.faults.len(), 1);
    let f = &outcome.faults[0];
    assert_eq!(f.process, Some(Process::Slave));
    assert_eq!(f.cause, "the slave process ended with signal SIGKILL; restarted (1 of 2)");
    let t = f.t_s.expect("a time");
    assert!((2.0..2.05).contains(&t), "found within a few polls: {t}");
    assert!(fake.said.iter().any(|l| l.contains("restarting it (1 of 2)")));
}

#[test]
fn a_launched_plant_is_a_part_restarted_under_hold_with_its_own_count() {
    let p = Part::Plant(teleop_common::control::Role::Slave);
    let fake = Fake::new(&[
        (p, vec![killed_at(1.0), killed_at(2.0), done_at(6.0)]),
        (M, vec![done_at(6.0)]),
        (S, vec![killed_at(3.0), done_at(6.0)]),
        (C, vec![done_at(6.0)]),
    ]);
    let mut setup = setup(policy(OnFault::Hold, 2));
    setup.parts.insert(0, p);
    let (outcome, fake) = supervise(fake, setup);
    assert_eq!(outcome.ending, Ending::RanToEnd);
    let epoch = fake.epoch.expect("epoch");
    // The plant's restarts and the slave's are counted apart.
    assert_eq!(fake.started, vec![(p, (1, epoch)), (p, (2, epoch)), (S, (1, epoch))]);
    let causes: Vec<&str> = outcome.faults.iter().map(|f| f.cause.as_str()).collect();
    assert_eq!(
        causes,
        [
            "the slave-plant process ended with signal SIGKILL; restarted (1 of 2)",
            "the slave-plant process ended with signal SIGKILL; restarted (2 of 2)",
            "the slave process ended with signal SIGKILL; restarted (1 of 2)",
        ]
    );
    assert_eq!(outcome.faults[0].process, None, "a plant is no process of MODEL §7");
}

#[test]
fn a_restart_refused_stops_the_run_naming_why() {
    for (policy, why) in [
        (policy(OnFault::Stop, 2), "(on_fault = stop)"),
        (policy(OnFault::Hold, 1), "(not restarted: max_restarts = 1 used up)"),
        (
            RestartPolicy { clock: ClockMode::Virtual, ..policy(OnFault::Hold, 2) },
            "virtual clock cannot hold a run",
        ),
    ] {
        let lives = vec![killed_at(1.0), killed_at(2.0), done_at(6.0)];
        let fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, lives), (C, vec![done_at(6.0)])]);
        let (outcome, _) = supervise(fake, setup(policy));
        assert_eq!(outcome.ending, Ending::Stopped, "{why}");
        let last = outcome.faults.last().expect("a fault");
        assert!(last.cause.contains(why), "{} should say {why}", last.cause);
        assert_eq!(outcome.kind(), teleop_record::summary::RunOutcome::Faulted);
    }
}

#[test]
fn a_child_that_dies_before_start_is_not_restarted() {
    let mut early = killed_at(0.0);
    early.ready_after = None;
    let mut fake =
        Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![early, done_at(6.0)]), (C, vec![done_at(6.0)])]);
    // It dies at once, before START (there is no epoch yet).
    fake.epoch = Some(0);
    let (outcome, fake) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome.ending, Ending::Stopped);
    assert!(
        outcome.faults[0].cause.ends_with("(not restarted: the run had not started)"),
        "{:?}",
        outcome.faults
    );
    assert!(fake.started.is_empty());
}

#[test]
fn a_child_that_exits_without_done_or_reports_stopped_is_an_early_end() {
    let mut quiet = done_at(3.0);
    quiet.says = None;
    let mut stopped = done_at(3.0);
    stopped.says = Some(Report::Stopped);
    for (life, what) in
        [(quiet, "exited before the run ended"), (stopped, "stopped before the end of the run")]
    {
        let fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![done_at(6.0)]), (C, vec![life])]);
        let (outcome, _) = supervise(fake, setup(policy(OnFault::Stop, 0)));
        assert_eq!(outcome.ending, Ending::Stopped);
        assert!(
            outcome.faults[0].cause.starts_with(&format!("the channel process {what}")),
            "{:?}",
            outcome.faults
        );
    }
}

#[test]
fn an_interruption_ends_the_run_with_the_faults_so_far() {
    let mut fake = Fake::new(&[
        (M, vec![done_at(6.0)]),
        (S, vec![killed_at(1.0), done_at(6.0)]),
        (C, vec![done_at(6.0)]),
    ]);
    fake.interrupt_at = Some(T0 + 3_000_000_000);
    let (outcome, _) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome.ending, Ending::Interrupted);
    assert_eq!(outcome.faults.len(), 1, "the restart before the interruption is kept");
}

#[test]
fn not_ready_in_time_and_a_hung_child_are_faults_of_the_run() {
    let mut never = done_at(6.0);
    never.ready_after = None;
    let fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![never]), (C, vec![done_at(6.0)])]);
    let (outcome, fake) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome.ending, Ending::Stopped);
    assert!(
        outcome.faults[0].cause.starts_with(&format!("not every process was ready within {READY_TIMEOUT:?}"))
    );
    assert!(fake.epoch.is_none(), "no START without every READY");

    let mut hung = done_at(6.0);
    hung.ends_after_epoch = None;
    let fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![done_at(6.0)]), (C, vec![hung])]);
    let (outcome, _) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    let f = &outcome.faults[0];
    assert!(f.cause.contains("channel still running (stopped with SIGSTOP, or hung)"), "{}", f.cause);
    assert_eq!((f.process, f.t_s), (Some(Process::Channel), Some(6.0)));
}

#[test]
fn a_start_that_cannot_be_published_is_a_fault() {
    let mut fake = Fake::new(&[(M, vec![done_at(6.0)]), (S, vec![done_at(6.0)]), (C, vec![done_at(6.0)])]);
    fake.start_fails = true;
    let (outcome, _) = supervise(fake, setup(policy(OnFault::Hold, 2)));
    assert_eq!(outcome, Outcome::run_fault(&FaultCause::StartNotPublished));
}

fn slave_host(remote: Vec<(u64, RemoteCommand)>, bridge: Life) -> (Outcome, Fake) {
    let b = Part::Bridge;
    let mut fake = Fake::new(&[(C, vec![done_at(6.0)]), (S, vec![done_at(6.0)]), (b, vec![bridge])]);
    fake.remote = remote;
    let setup = Setup {
        parts: vec![C, S, b],
        start_from_remote: true,
        remote_wait: Duration::from_secs(30),
        ..setup(policy(OnFault::Hold, 2))
    };
    supervise(fake, setup)
}

#[test]
fn a_slave_host_takes_tick_0_from_the_master_host_and_its_stop() {
    let epoch = T0 + 5_000_000_000;
    let (outcome, fake) =
        slave_host(vec![(T0 + 2_000_000_000, RemoteCommand::Start { epoch_ns: epoch })], done_at(6.0));
    assert_eq!(outcome, Outcome::COMPLETED);
    assert_eq!(fake.epoch, Some(epoch), "the master host's epoch, not its own");

    let (outcome, _) = slave_host(vec![(T0 + 2_000_000_000, RemoteCommand::Stop)], done_at(6.0));
    assert_eq!(outcome, Outcome::run_fault(&FaultCause::StoppedBeforeStart));

    let (outcome, _) = slave_host(vec![], done_at(6.0));
    assert_eq!(outcome.faults[0].cause, "the master host did not start the run within 30s");

    // The other host's stop, relayed by the bridge, is an interruption here.
    let mut stopping = done_at(1.0);
    stopping.says = Some(Report::Stopped);
    let (outcome, fake) =
        slave_host(vec![(T0, RemoteCommand::Start { epoch_ns: T0 + 1_000_000_000 })], stopping);
    assert_eq!(outcome.ending, Ending::Interrupted);
    assert!(fake.said.iter().any(|l| l == "[launch] the other host stopped the run"));
}
