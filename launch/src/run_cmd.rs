//! `teleop run`: the three processes of a run, supervised.
//!
//! Start-up: the launcher refuses an instance that a live run holds (a lock file
//! and iceoryx2's list of live nodes), cleans what dead nodes of the instance left
//! behind (a SIGKILLed run), opens the control and status services, spawns the
//! channel, the master and the slave (`teleop process <role>`), waits until all
//! three report READY, and hands them one epoch: tick `k` of both sides is due at
//! `epoch + k · period`. It then supervises: a process that exits early or
//! crashes ends the run with its name and exit status or signal, and the other
//! two are stopped; SIGINT/SIGTERM stops all three. Whatever happened, the logs
//! written so far are converted into `master.csv`, `slave.csv` and `summary.json`.

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use nix::fcntl::{Flock, FlockArg};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use teleop_common::scenario::{OnFault, Scenario};
use teleop_common::theorem::predict;
use teleop_common::vocab::{ClockMode, PerProcess, PerRole, Process};
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::{Ipc, cleanup_dead_nodes, live_nodes};
use teleop_runtime::signals::StopFlag;
use teleop_runtime::wire::{BRIDGE_CODE, Control, Status, check_instance, process_from_code, services};

use crate::cli::RunArgs;
use teleop_record::convert::{Converted, Predictions, RunInputs};
use teleop_record::dir::fresh_run_dir;
use teleop_record::hosts::RemoteLogs;
use teleop_record::logs::read_side_logs;
use teleop_record::outcome::outcome_from_logs_of;
pub use teleop_record::outcome::{Ending, Outcome, Verdict};
use teleop_record::rows::write_side_csv;
use teleop_record::summary::{Fault, RunReport, comparison_table, runtime_table};

/// The highest tick rate the runtime accepts (Hz).
pub const MAX_RUNTIME_RATE_HZ: f64 = 10_000.0;
/// How long the three get to report READY.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// Margin between START and tick 0, so every process is asleep before it.
const EPOCH_MARGIN_NS: u64 = 100_000_000;
/// How often the launcher checks its children and the status service.
const SUPERVISE_EVERY: Duration = Duration::from_millis(10);
/// Across hosts: margin between START and tick 0 (the START crosses the
/// network to the slave host first).
const SPLIT_EPOCH_MARGIN_NS: u64 = 1_000_000_000;
/// How long a stopped process may take before it is killed.
const STOP_GRACE: Duration = Duration::from_millis(800);

/// Holds `<tmp>/teleop/<instance>.lock` (flock) for the life of a run.
#[derive(Debug)]
pub struct InstanceLock {
    _lock: Flock<std::fs::File>,
}

impl InstanceLock {
    /// Takes the lock, or explains who holds it.
    pub fn acquire(instance: &str) -> Result<Self> {
        let dir = std::env::temp_dir().join("teleop");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!("{instance}.lock"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
            Ok(lock) => {
                let _ = std::fs::write(&path, format!("{}\n", std::process::id()));
                Ok(Self { _lock: lock })
            }
            Err((_, _)) => {
                let pid = std::fs::read_to_string(&path).unwrap_or_default();
                bail!(
                    "instance {instance:?} is in use by a live run (launcher pid {}); pick another --instance",
                    pid.trim()
                )
            }
        }
    }
}

/// What the launcher starts: one of the three processes, or (on a host of a
/// run across two hosts) the bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Master, slave or channel.
    Process(Process),
    /// The bridge to the other host (`teleop_bridge`).
    Bridge,
}

impl Part {
    /// `master`, `slave`, `channel` or `bridge`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Process(p) => p.name(),
            Self::Bridge => "bridge",
        }
    }

    /// The process, if it is one of the three.
    pub fn process(self) -> Option<Process> {
        match self {
            Self::Process(p) => Some(p),
            Self::Bridge => None,
        }
    }

    /// Who sent a status (`Status::process`).
    fn of_code(code: u32) -> Option<Self> {
        if code == BRIDGE_CODE { Some(Self::Bridge) } else { process_from_code(code).map(Self::Process) }
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Part {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bridge" => Ok(Self::Bridge),
            other => other
                .parse::<Process>()
                .map(Self::Process)
                .map_err(|_| format!("{other:?}: allowed: master, slave, channel or bridge")),
        }
    }
}

struct Running {
    process: Part,
    child: Child,
    exit: Option<ExitStatus>,
    forwarders: Vec<std::thread::JoinHandle<()>>,
    /// The last error line the process printed (its own account of why it
    /// ended: `telemetry: No space left on device`), for the fault's cause.
    last_error: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

impl Running {
    /// `exit status 1` with the process's own last error, if it printed one.
    fn ended_with(&self, st: ExitStatus) -> String {
        let last = self.last_error.lock().ok().and_then(|l| l.clone());
        match last {
            Some(e) => format!("ended with {}: {e}", describe(st)),
            None => format!("ended with {}", describe(st)),
        }
    }
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!(
            "signal {}",
            Signal::try_from(s).map_or_else(|_| s.to_string(), |sig| sig.as_str().to_string())
        ),
        _ => "an unknown status".into(),
    }
}

fn forward<R: std::io::Read + Send + 'static>(
    name: &'static str,
    r: R,
    last_error: std::sync::Arc<std::sync::Mutex<Option<String>>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            crate::console::err(&format!("[{name}] {line}"));
            // The processes log as `ERROR message` (runtime::init_logging).
            if let Some(msg) = line.trim_start().strip_prefix("ERROR ")
                && let Ok(mut l) = last_error.lock()
            {
                *l = Some(msg.trim().to_string());
            }
        }
    })
}

fn spawn(process: Part, config: &Path, restart: Option<(u32, u64)>) -> Result<Running> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("process").arg(process.name()).arg("--config").arg(config);
    if let Some((count, epoch_ns)) = restart {
        cmd.arg("--restart").arg(count.to_string()).arg("--epoch-ns").arg(epoch_ns.to_string());
    }
    if matches!(process, Part::Bridge) && std::env::var_os(teleop_bridge::ZENOH_RUNTIME_ENV).is_none() {
        cmd.env(teleop_bridge::ZENOH_RUNTIME_ENV, teleop_bridge::ZENOH_RUNTIME);
    }
    cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd.spawn().with_context(|| format!("starting the {} process", process.name()))?;
    let mut forwarders = Vec::new();
    let last_error = std::sync::Arc::new(std::sync::Mutex::new(None));
    if let Some(o) = child.stdout.take() {
        forwarders.push(forward(process.name(), o, std::sync::Arc::clone(&last_error)));
    }
    if let Some(e) = child.stderr.take() {
        forwarders.push(forward(process.name(), e, std::sync::Arc::clone(&last_error)));
    }
    crate::console::err(&format!("[launch] {} pid {}", process.name(), child.id()));
    Ok(Running { process, child, exit: None, forwarders, last_error })
}

fn poll(children: &mut [Running]) {
    for c in children.iter_mut().filter(|c| c.exit.is_none()) {
        if let Ok(Some(st)) = c.child.try_wait() {
            c.exit = Some(st);
        }
    }
}

fn stop_all(
    children: &mut [Running],
    control: &iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, Control, ()>,
) {
    let _ = control.send_copy(Control { command: Control::STOP, reserved: 0, epoch_ns: 0 });
    for c in children.iter().filter(|c| c.exit.is_none()) {
        let _ = kill(Pid::from_raw(c.child.id() as i32), Signal::SIGTERM);
    }
    // A bridge hands over the logs before it exits (the slave host's until the
    // master host fetched them): it gets that long.
    let grace = |p: Part| match p {
        Part::Bridge => teleop_bridge::SERVE_FILES_FOR + Duration::from_secs(5),
        Part::Process(_) => STOP_GRACE,
    };
    let t0 = Instant::now();
    while children.iter().any(|c| c.exit.is_none() && t0.elapsed() < grace(c.process)) {
        poll(children);
        std::thread::sleep(Duration::from_millis(5));
    }
    for c in children.iter_mut().filter(|c| c.exit.is_none()) {
        crate::console::err(&format!(
            "[launch] {} did not stop within {:?}; killing it",
            c.process.name(),
            grace(c.process)
        ));
        let _ = c.child.kill();
        c.exit = c.child.wait().ok();
    }
}

/// `teleop run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    use std::io::IsTerminal;
    // A one-line live status on a terminal (a tap on the run; --quiet: none).
    let live = std::cell::RefCell::new(
        (!args.quiet && std::io::stderr().is_terminal())
            .then(|| crate::live::LiveStatus::new(&args.instance)),
    );
    let result = execute(
        args,
        &mut |_, _| {
            if let Some(l) = live.borrow_mut().as_mut() {
                l.poll();
            }
        },
        &mut |out, sc, args, outcome| {
            if let Some(l) = live.borrow_mut().as_mut() {
                l.finish();
            }
            let pages = (!args.no_plots).then(|| {
                let path =
                    args.scenario.scenario.as_deref().map(|p| std::fs::canonicalize(p).unwrap_or(p.into()));
                crate::pages::scenario_sections(path.as_deref(), &args.overrides())
            });
            let report = match args.split.role {
                None => convert(out, sc, args.clock, &args.instance, outcome, pages)?,
                Some(role) => match split_results(out, sc, role, &args.instance, outcome, pages)? {
                    Some(report) => report,
                    None => return Ok(Verdict::of(outcome)),
                },
            };
            if args.mcap {
                crate::mcap_export::export_beside(out)?;
            }
            crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
            crate::console::out(&runtime_table(&report));
            for line in report.summary.hosts.iter().flat_map(|h| h.lines()) {
                crate::console::out(&line);
            }
            Ok(Verdict::of_summary(&report.summary, outcome.ending))
        },
    );
    if let Some(l) = live.borrow_mut().as_mut() {
        l.finish();
    }
    result
}

/// What a caller of [`execute`] sees while the run goes: the children's pids and
/// the output directory, about every 10 ms.
pub type Poll<'a> = dyn FnMut(&[(Process, u32)], &Path) + 'a;
/// What a caller of [`execute`] does with the logs once the processes ended,
/// and what the run then says of itself.
pub type Finish<'a> = dyn FnMut(&Path, &Scenario, &RunArgs, &Outcome) -> Result<Verdict> + 'a;

/// Refuses real-time flags and rates the runtime cannot honour, before anything
/// starts.
fn check_runtime_args(args: &RunArgs, sc: &Scenario) -> Result<()> {
    if let Some(p) = args.rt.rt_priority
        && !(1..=99).contains(&p)
    {
        bail!("--rt-priority = {p}: allowed: a SCHED_FIFO priority from 1 to 99");
    }
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    if !matches!(args.rt.cpu.len(), 0 | 1 | 3) || args.rt.cpu.iter().any(|c| *c >= ncpu) {
        bail!(
            "--cpu = {}: allowed: one CPU (all three processes on it) or three (master,slave,channel), each \
             from 0 to {}",
            args.rt.cpu.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(","),
            ncpu - 1
        );
    }
    // The same bound as `[realtime] spin_us` in a scenario.
    if let Some(s) = args.rt.spin_us
        && s > teleop_common::scenario::limits::MAX_SPIN_US
    {
        bail!(
            "--spin-us = {s}: allowed: a spin window from 0 to {} µs",
            teleop_common::scenario::limits::MAX_SPIN_US
        );
    }
    // The receiver holds what comes early in a fixed number of slots: the lead
    // is bounded in periods at the run's rate (the scenario's, or --rate's).
    let (lead_us, what) = match (args.rt.release_lead_us, sc.realtime.release_lead_us) {
        (Some(l), _) => (l, "--release-lead-us"),
        (None, Some(l)) => (l, "realtime.release_lead_us"),
        (None, None) => {
            (teleop_common::scenario::default_release_lead_us(sc.timing.rate_hz), "the default release lead")
        }
    };
    if let Some(allowed) = teleop_common::scenario::release_lead_error(lead_us as i64, sc.timing.rate_hz) {
        bail!("{what} = {lead_us}: allowed: {allowed}");
    }
    if sc.timing.rate_hz > MAX_RUNTIME_RATE_HZ {
        bail!(
            "rate_hz = {}: allowed for teleop run: up to {MAX_RUNTIME_RATE_HZ} Hz (teleop sim takes any rate)",
            sc.timing.rate_hz
        );
    }
    Ok(())
}

/// This host's part of a run across two hosts, checked (`None`: a same-host run).
fn split_of(args: &RunArgs) -> Result<Option<teleop_runtime::args::Split>> {
    let a = &args.split;
    let Some(role) = a.role else { return Ok(None) };
    if a.listen.is_empty() && a.connect.is_empty() {
        bail!(
            "--role {}: allowed with --listen ENDPOINT (e.g. tcp/0.0.0.0:7447) or --connect ENDPOINT (e.g. tcp/10.0.0.1:7447), or both",
            role.name()
        );
    }
    for (flag, eps) in [("--listen", &a.listen), ("--connect", &a.connect)] {
        for ep in eps.iter() {
            let ok = ep.split_once('/').is_some_and(|(proto, addr)| proto == "tcp" && addr.contains(':'));
            if !ok {
                bail!("{flag} = {ep:?}: allowed: a Zenoh TCP endpoint tcp/HOST:PORT (e.g. tcp/0.0.0.0:7447)");
            }
        }
    }
    if args.clock != ClockMode::Realtime {
        bail!(
            "--clock = {}: allowed across hosts: realtime (the virtual clock is one host's lockstep)",
            args.clock.name()
        );
    }
    if args.soak_s.is_some() {
        bail!("--role: a soak runs on one host (teleop soak has no --role)");
    }
    if !(a.wait_s.is_finite() && a.wait_s > 0.0 && a.wait_s <= 3600.0) {
        bail!("--wait-s = {}: allowed: more than 0 and at most 3600 s", a.wait_s);
    }
    let link = a.link.clone().unwrap_or_else(|| args.instance.clone());
    check_instance(&link).map_err(|e| anyhow!("--link: {}", e.replace("instance", "link")))?;
    if let Some(f) = &a.zenoh_config
        && !f.is_file()
    {
        bail!("--zenoh-config = {}: no such file (allowed: a Zenoh JSON5 configuration file)", f.display());
    }
    Ok(Some(teleop_runtime::args::Split {
        role,
        link,
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        zenoh_config: a.zenoh_config.as_deref().map(|p| std::fs::canonicalize(p).unwrap_or(p.into())),
        clocks: a.clocks,
        wait_s: a.wait_s,
    }))
}

/// What a run writes: the sides' logs and CSVs (a soak: timing-only logs and
/// no CSVs) and the channel's log.
fn disk_needs(sc: &Scenario, soak: bool) -> Vec<teleop_record::dir::DiskNeed> {
    use teleop_record::dir::{CHANNEL_LOG_BYTES, CSV_ROW_BYTES, DiskNeed, TICK_LOG_BYTES, TIMING_LOG_BYTES};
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

/// Takes the instance for this run: its lock, no live Teleop node of another
/// run, and the leftovers of dead ones (a SIGKILLed run) cleaned. Foreign
/// nodes (taps waiting for the run) are welcome and listed.
fn claim_instance(instance: &str) -> Result<InstanceLock> {
    let lock = InstanceLock::acquire(instance)?;
    let (own, taps): (Vec<_>, Vec<_>) = live_nodes(instance)?.into_iter().partition(|n| n.is_teleop());
    if let Some(first) = own.first() {
        bail!(
            "instance {instance:?} has {} live Teleop node(s) of another run (e.g. {:?}, pid {}, {}; a run started outside this launcher?); stop it or pick another --instance",
            own.len(),
            first.name,
            first.pid,
            first.executable
        );
    }
    for tap in &taps {
        let name = if tap.name.is_empty() { "(unnamed)" } else { &tap.name };
        crate::console::err(&format!(
            "[launch] tap attached to instance {instance:?}: node {name}, pid {}, {}",
            tap.pid, tap.executable
        ));
    }
    let cleaned = cleanup_dead_nodes(instance)?;
    if cleaned > 0 {
        crate::console::err(&format!(
            "[launch] cleaned the resources of {cleaned} dead node(s) of instance {instance:?}"
        ));
    }
    Ok(lock)
}

/// Starts, supervises and stops the three processes; `poll` runs while they
/// do, `finish` turns their logs into results whatever the outcome.
pub fn execute(args: &RunArgs, poll: &mut Poll<'_>, finish: &mut Finish<'_>) -> Result<ExitCode> {
    check_instance(&args.instance).map_err(|e| anyhow!(e))?;
    let overrides = args.overrides();
    let sc = overrides.load(args.scenario.scenario.as_deref())?;
    check_runtime_args(args, &sc)?;
    // The channel's queues hold what any profile of the run can have in
    // flight; one that would be too large is refused before anything starts.
    for d in teleop_common::vocab::Direction::ALL {
        teleop_channel::queue_capacity(&sc, d).map_err(anyhow::Error::msg)?;
    }
    let split = split_of(args)?;
    teleop_record::dir::check_disk(
        args.out.as_deref().unwrap_or(Path::new("runs")),
        &disk_needs(&sc, args.soak_s.is_some()),
    )?;
    let _lock = claim_instance(&args.instance)?;
    let out = match &args.out {
        Some(d) => {
            teleop_record::dir::check_out_dir(d, args.force)?;
            if args.force {
                teleop_record::dir::remove_run_logs(d)?;
            }
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => fresh_run_dir(&format!("run-{}", sc.name))?,
    };
    crate::console::log_to(&out)
        .with_context(|| format!("creating {}", out.join(crate::console::LAUNCH_LOG).display()))?;
    let stop = StopFlag::install().context("installing signal handlers")?;
    let ipc = Ipc::new(&args.instance, "launch")?;
    let control = ipc.publisher::<Control>(services::CONTROL)?;
    let statuses = ipc.subscriber::<Status>(services::STATUS)?;
    let scenario = args.scenario.scenario.as_deref().map(|p| std::fs::canonicalize(p).unwrap_or(p.into()));
    let config = ProcessConfig {
        run_id: teleop_common::run_id::new_run_id(),
        instance: args.instance.clone(),
        out: std::fs::canonicalize(&out).unwrap_or_else(|_| out.clone()),
        scenario_sha256: {
            crate::sim_cmd::keep_profiles_record(&sc, &out)?;
            crate::sim_cmd::keep_scenario_copy(scenario.as_deref(), &out)?
        },
        scenario,
        overrides,
        clock: args.clock,
        rt: args.rt.clone(),
        rejoin: None,
        split: split.clone(),
    }
    .write(&out)?;
    let parts: Vec<Part> = match &split {
        None => Process::ALL.into_iter().map(Part::Process).collect(),
        Some(s) => vec![Part::Process(Process::Channel), Part::Process(s.role.into()), Part::Bridge],
    };
    if let Some(s) = &split {
        crate::console::err(&format!(
            "[launch] {} host of link {:?}: {} (listen {:?}, connect {:?}); waiting up to {} s for the other host",
            s.role.name(),
            s.link,
            "side, channel for the incoming direction, bridge",
            s.listen,
            s.connect,
            s.wait_s
        ));
    }
    let start_from = match &split {
        Some(s) if s.role == teleop_common::control::Role::Slave => {
            Some(ipc.subscriber::<Control>(services::CONTROL)?)
        }
        _ => None,
    };
    let mut children = Vec::new();
    for p in parts.iter().copied() {
        match spawn(p, &config, None) {
            Ok(r) => children.push(r),
            Err(e) => {
                stop_all(&mut children, &control);
                return Err(e);
            }
        }
    }
    let mut supervisor = Supervisor {
        children,
        retired: Vec::new(),
        statuses,
        stop,
        parts,
        ready: Vec::new(),
        done: Vec::new(),
        stopped: Vec::new(),
        start_from,
        remote_wait: split.as_ref().map_or(Duration::ZERO, |s| Duration::from_secs_f64(s.wait_s)),
        epoch_ns: None,
        config,
        on_fault: sc.safety.on_fault,
        max_restarts: sc.safety.max_restarts,
        clock: args.clock,
        duration_s: sc.duration_s,
        restarts: PerProcess::default(),
        bridge_restarts: 0,
        faults: Vec::new(),
    };
    let outcome = supervisor.run(&control, &sc, &mut |pids| poll(pids, &out));
    let mut children = supervisor.children;
    if outcome.ending != Ending::RanToEnd {
        stop_all(&mut children, &control);
    }
    for c in children.iter_mut().chain(supervisor.retired.iter_mut()) {
        for f in c.forwarders.drain(..) {
            let _ = f.join();
        }
    }
    let verdict = finish(&out, &sc, args, &outcome)?;
    crate::console::out(&format!("results in {}", out.display()));
    Ok(report_outcome(&verdict, &out))
}

/// The exit code of a run ([`Verdict::exit_code`]), with the line that says
/// why ([`Verdict::message`]) on stderr.
pub fn report_outcome(verdict: &Verdict, out: &Path) -> ExitCode {
    if let Some(line) = verdict.message(out) {
        crate::console::err(&line);
    }
    ExitCode::from(verdict.exit_code())
}

/// What the supervisor calls about every 10 ms with the children's pids.
type OnPoll<'a> = dyn FnMut(&[(Process, u32)]) + 'a;

/// The launcher's view of its three children while a run goes.
struct Supervisor {
    children: Vec<Running>,
    /// Processes that died and were replaced (their output forwarders).
    retired: Vec<Running>,
    statuses: iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, Status, ()>,
    stop: StopFlag,
    /// What this launcher started (all three; on a host of a run across two
    /// hosts its side, its channel and the bridge).
    parts: Vec<Part>,
    /// Who reported READY, who DONE, and who STOPPED (ended early).
    ready: Vec<Part>,
    done: Vec<Part>,
    stopped: Vec<Part>,
    /// On a slave host: START comes from the master host (through the bridge).
    start_from: Option<iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, Control, ()>>,
    /// Across hosts: how long to wait for the other host.
    remote_wait: Duration,
    /// Tick 0's time, once START went out.
    epoch_ns: Option<u64>,
    /// `process.json`, for restarts.
    config: std::path::PathBuf,
    on_fault: OnFault,
    max_restarts: u32,
    clock: ClockMode,
    duration_s: f64,
    restarts: PerProcess<u32>,
    bridge_restarts: u32,
    faults: Vec<Fault>,
}

impl Supervisor {
    fn restarts_of(&mut self, part: Part) -> &mut u32 {
        match part {
            Part::Process(p) => &mut self.restarts[p],
            Part::Bridge => &mut self.bridge_restarts,
        }
    }

    /// Waits for READY from all three, hands them one epoch, and follows them to
    /// the end.
    fn run(
        &mut self,
        control: &iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, Control, ()>,
        sc: &Scenario,
        on_poll: &mut OnPoll<'_>,
    ) -> Outcome {
        if let Err(outcome) = self.wait_for_ready() {
            return outcome;
        }
        let epoch_ns = match self.start_from.take() {
            // A slave host: the master host's START, through the bridge.
            Some(control_in) => match self.wait_for_start(&control_in) {
                Ok(e) => e,
                Err(outcome) => return outcome,
            },
            None => {
                // Across hosts the START must cross the network before tick 0.
                let margin = if self.remote_wait.is_zero() { EPOCH_MARGIN_NS } else { SPLIT_EPOCH_MARGIN_NS };
                let epoch_ns = match self.clock {
                    ClockMode::Realtime => monotonic_ns() + margin,
                    ClockMode::Virtual => 0,
                };
                if control.send_copy(Control { command: Control::START, reserved: 0, epoch_ns }).is_err() {
                    return Outcome::run_fault("cannot publish the start command".into());
                }
                epoch_ns
            }
        };
        self.epoch_ns = Some(epoch_ns);
        crate::console::err(&format!("[launch] start: tick 0 at CLOCK_MONOTONIC {epoch_ns} ns"));
        let max_delay = sc.network.tm_s.max(sc.network.ts_s);
        // Across hosts the end waits for the other host and the logs' fetch.
        let across = if self.remote_wait.is_zero() { 0.0 } else { 90.0 };
        let limit = match self.clock {
            ClockMode::Realtime => Duration::from_secs_f64(sc.duration_s + max_delay + 10.0 + across),
            ClockMode::Virtual => Duration::from_secs_f64(60.0 + sc.duration_s * 20.0),
        };
        let started = Instant::now();
        loop {
            if let Err(outcome) = self.check() {
                return outcome;
            }
            if self.children.iter().all(|c| c.exit.is_some()) {
                return Outcome { ending: Ending::RanToEnd, faults: std::mem::take(&mut self.faults) };
            }
            if started.elapsed() > limit {
                // Name what is still running (a stopped or frozen process).
                let running: Vec<&Running> = self.children.iter().filter(|c| c.exit.is_none()).collect();
                let names: Vec<&str> = running.iter().map(|c| c.process.name()).collect();
                let mut o = Outcome::run_fault(format!(
                    "the run did not end within {limit:?}: {} still running (stopped with SIGSTOP, or hung)",
                    names.join(", ")
                ));
                if let Some(f) = o.faults.first_mut() {
                    f.process = running.first().and_then(|c| c.process.process());
                    f.t_s = Some(sc.duration_s);
                }
                o.faults.splice(0..0, std::mem::take(&mut self.faults));
                return o;
            }
            let pids: Vec<(Process, u32)> =
                self.children.iter().filter_map(|c| Some((c.process.process()?, c.child.id()))).collect();
            on_poll(&pids);
            std::thread::sleep(SUPERVISE_EVERY);
        }
    }

    /// Until every part is READY (across hosts the bridge is ready once the
    /// other host is).
    fn wait_for_ready(&mut self) -> Result<(), Outcome> {
        let t0 = Instant::now();
        let timeout = READY_TIMEOUT + self.remote_wait;
        while !self.parts.iter().all(|p| self.ready.contains(p)) {
            self.check()?;
            if t0.elapsed() > timeout {
                let ready: Vec<&str> = self.ready.iter().map(|p| p.name()).collect();
                return Err(Outcome::run_fault(format!(
                    "not every process was ready within {timeout:?} (ready: {ready:?})"
                )));
            }
            std::thread::sleep(SUPERVISE_EVERY);
        }
        Ok(())
    }

    /// A slave host: until the master host's START arrives (the bridge
    /// publishes it with the epoch in this host's clock).
    fn wait_for_start(
        &mut self,
        control_in: &iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, Control, ()>,
    ) -> Result<u64, Outcome> {
        let t0 = Instant::now();
        loop {
            self.check()?;
            while let Ok(Some(c)) = control_in.receive() {
                match c.payload().command {
                    Control::START => return Ok(c.payload().epoch_ns),
                    Control::STOP => {
                        return Err(Outcome::run_fault(
                            "the master host stopped the run before it started".into(),
                        ));
                    }
                    _ => {}
                }
            }
            if t0.elapsed() > self.remote_wait {
                return Err(Outcome::run_fault(format!(
                    "the master host did not start the run within {:?}",
                    self.remote_wait
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Takes statuses and exits. A child that failed or ended early (whatever
    /// its exit status) is a fault: under `on_fault = "hold"` it is restarted
    /// (at most `max_restarts` times, realtime clock only) and the run goes on;
    /// otherwise the run ends. A stop request ends the run.
    fn check(&mut self) -> Result<(), Outcome> {
        if self.stop.is_set() {
            return Err(self.ended(Ending::Interrupted, None));
        }
        while let Ok(Some(s)) = self.statuses.receive() {
            let Some(p) = Part::of_code(s.payload().process) else { continue };
            let list = match s.payload().state {
                Status::READY => &mut self.ready,
                Status::DONE => &mut self.done,
                Status::STOPPED => &mut self.stopped,
                _ => continue,
            };
            if !list.contains(&p) {
                list.push(p);
            }
        }
        if self.stopped.contains(&Part::Bridge) {
            // Across hosts: the other host stopped the run (its Ctrl-C, its
            // fault), and the bridge stopped this host's processes: an
            // interruption here too, not faults to restart.
            crate::console::err("[launch] the other host stopped the run");
            return Err(self.ended(Ending::Interrupted, None));
        }
        poll(&mut self.children);
        let Some((process, cause, signalled)) = self.early_end() else { return Ok(()) };
        // A Ctrl-C reaches every process of the terminal at once: a child may
        // report its stop before the launcher's own flag is seen. (A child a
        // signal killed was not stopped by a Ctrl-C: no need to wait.)
        for _ in 0..if signalled { 0 } else { 20 } {
            if self.stop.is_set() {
                return Err(self.ended(Ending::Interrupted, None));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let t_s = self.epoch_ns.map(|e| monotonic_ns().saturating_sub(e) as f64 * 1e-9);
        let cause = format!("the {process} process {cause}");
        let restart = self.restart_refused(process, t_s);
        let Some(epoch_ns) = self.epoch_ns.filter(|_| restart.is_none()) else {
            let why = restart.unwrap_or_else(|| "not restarted: the run had not started".into());
            let fault = Fault { t_s, process: process.process(), cause: format!("{cause} ({why})") };
            return Err(self.ended(Ending::Stopped, Some(fault)));
        };
        let n = *self.restarts_of(process) + 1;
        match spawn(process, &self.config, Some((n, epoch_ns))) {
            Ok(new) => {
                *self.restarts_of(process) = n;
                let of = self.max_restarts;
                self.faults.push(Fault {
                    t_s,
                    process: process.process(),
                    cause: format!("{cause}; restarted ({n} of {of})"),
                });
                crate::console::err(&format!("[launch] {cause}: restarting it ({n} of {of})"));
                self.stopped.retain(|p| *p != process);
                self.done.retain(|p| *p != process);
                if let Some(i) = self.children.iter().position(|c| c.process == process) {
                    let old = std::mem::replace(&mut self.children[i], new);
                    self.retired.push(old);
                }
                Ok(())
            }
            Err(e) => {
                let fault = Fault {
                    t_s,
                    process: process.process(),
                    cause: format!("{cause} (restart failed: {e:#})"),
                };
                Err(self.ended(Ending::Stopped, Some(fault)))
            }
        }
    }

    /// Why a dead process may not be restarted now, or `None` if it may.
    fn restart_refused(&mut self, process: Part, t_s: Option<f64>) -> Option<String> {
        if self.on_fault == OnFault::Stop {
            return Some("on_fault = stop".into());
        }
        if self.clock == ClockMode::Virtual {
            return Some("not restarted: the virtual clock cannot hold a run".into());
        }
        if t_s.is_some_and(|t| t >= self.duration_s) {
            return Some("not restarted: the run was over".into());
        }
        if *self.restarts_of(process) >= self.max_restarts {
            return Some(format!("not restarted: max_restarts = {} used up", self.max_restarts));
        }
        None
    }

    fn ended(&mut self, ending: Ending, last: Option<Fault>) -> Outcome {
        let mut faults = std::mem::take(&mut self.faults);
        faults.extend(last);
        Outcome { ending, faults }
    }

    /// The first child that failed, or exited before its DONE, and what it
    /// did. A child that reported STOPPED counts once it has exited (its log
    /// is then complete, and a restart reads it whole).
    /// The third value is true if a signal killed it.
    fn early_end(&self) -> Option<(Part, String, bool)> {
        self.children.iter().find_map(|c| match c.exit {
            Some(st) if !st.success() => Some((c.process, c.ended_with(st), st.signal().is_some())),
            Some(_) if self.stopped.contains(&c.process) => {
                Some((c.process, "stopped before the end of the run (it was sent a signal)".into(), false))
            }
            Some(_) if !self.done.contains(&c.process) => {
                Some((c.process, "exited before the run ended".into(), false))
            }
            _ => None,
        })
    }
}

/// Reads the logs in `out` (each process's, and its restarts') and writes the
/// `sim` outputs plus timing and safety; with `pages` (the scenario's sections
/// of the page), also the figures and `report.html`.
pub fn convert(
    out: &Path,
    sc: &Scenario,
    clock: ClockMode,
    instance: &str,
    outcome: &Outcome,
    pages: Option<Vec<crate::plots::Section>>,
) -> Result<RunReport> {
    convert_from(out, None, sc, clock, instance, outcome, pages)
}

/// The results of one host of a run across two hosts. The master host with
/// the slave host's logs (fetched by its bridge) writes the merged results of
/// the run, as a same-host run does; otherwise a host writes its own side's
/// CSV and says where the rest is (`None`).
pub fn split_results(
    out: &Path,
    sc: &Scenario,
    role: teleop_common::control::Role,
    instance: &str,
    outcome: &Outcome,
    pages: Option<Vec<crate::plots::Section>>,
) -> Result<Option<RunReport>> {
    let config = ProcessConfig::read(&out.join(teleop_runtime::args::CONFIG_FILE))?;
    let link = config.split.as_ref().map_or(instance.to_string(), |s| s.link.clone());
    if role == teleop_common::control::Role::Master
        && let Some(remote) = RemoteLogs::of(out, &link)
    {
        let outcome = with_remote_outcome(outcome, &remote.dir, sc)?;
        return convert_from(out, Some(&remote), sc, ClockMode::Realtime, instance, &outcome, pages)
            .map(Some);
    }
    let process = Process::from(role);
    let log = read_side_logs(out, process)?;
    let csv = out.join(format!("{}.csv", process.name()));
    write_side_csv(&csv, &log.records())?;
    let bridge = teleop_record::hosts::BridgeReport::read(out);
    crate::console::out(&format!("this host's side: {}", csv.display()));
    if let Some(b) = &bridge {
        crate::console::out(&format!(
            "bridge: sent {}, received {} (seq gaps {}){}",
            b.sent,
            b.received,
            b.seq_gaps,
            b.fetch_error
                .as_ref()
                .map_or_else(String::new, |e| format!("; the slave host's logs were not fetched: {e}"))
        ));
    }
    crate::console::out(&match role {
        teleop_common::control::Role::Slave => {
            "the merged results of the run are written on the master host (or: teleop merge MASTER_DIR SLAVE_DIR)".to_string()
        }
        teleop_common::control::Role::Master => format!(
            "the slave host's logs are missing: copy its run directory here and run teleop merge {} SLAVE_DIR",
            out.display()
        ),
    });
    Ok(None)
}

/// The supervisor's outcome on the master host with the slave host's own
/// (read from its logs: a process there that died or stopped early).
fn with_remote_outcome(outcome: &Outcome, remote: &Path, sc: &Scenario) -> Result<Outcome> {
    // Interrupted on either host, the stop was relayed to the slave host:
    // its processes' early ends are that stop.
    let stop_asked = outcome.ending == Ending::Interrupted;
    let theirs = outcome_from_logs_of(remote, sc, &[Process::Slave, Process::Channel], stop_asked)?;
    Ok(outcome.with_remote(theirs))
}

/// `teleop merge MASTER_DIR SLAVE_DIR`: the merged results of a run across
/// two hosts from both hosts' run directories.
pub fn merge(args: &crate::cli::MergeArgs) -> Result<ExitCode> {
    use teleop_common::control::Role;
    let read = |dir: &Path, role: Role| -> Result<ProcessConfig> {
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
    };
    let config = read(&args.master_dir, Role::Master)?;
    let theirs = read(&args.slave_dir, Role::Slave)?;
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
    let sc = config.scenario()?;
    let Some(remote) = RemoteLogs::of(&args.master_dir, &link) else {
        bail!("{}: no slave.tlog: not the slave host's run directory", args.slave_dir.display());
    };
    let local = outcome_from_logs_of(&args.master_dir, &sc, &[Process::Master, Process::Channel], false)?;
    let outcome = with_remote_outcome(&local, &remote.dir, &sc)?;
    let pages = crate::pages::scenario_sections(config.scenario.as_deref(), &config.overrides);
    let report = convert_from(
        &args.master_dir,
        Some(&remote),
        &sc,
        config.clock,
        &config.instance,
        &outcome,
        Some(pages),
    )?;
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    for line in report.summary.hosts.iter().flat_map(|h| h.lines()) {
        crate::console::out(&line);
    }
    crate::console::out(&format!("results in {}", args.master_dir.display()));
    Ok(report_outcome(&Verdict::of_summary(&report.summary, outcome.ending), &args.master_dir))
}

/// Theorem 2's predictions for the controllers `sc` builds (MODEL §9).
pub fn predictions(sc: &Scenario) -> Predictions {
    let sim = crate::sim_cmd::simulation(sc);
    Predictions {
        pair: predict(sim.master(), sim.slave()),
        per_side: PerRole {
            master: teleop_common::theorem::predict_side(sim.master()),
            slave: teleop_common::theorem::predict_side(sim.slave()),
        },
    }
}

fn convert_from(
    out: &Path,
    remote: Option<&RemoteLogs>,
    sc: &Scenario,
    clock: ClockMode,
    instance: &str,
    outcome: &Outcome,
    pages: Option<Vec<crate::plots::Section>>,
) -> Result<RunReport> {
    let predictions = predictions(sc);
    let inputs =
        RunInputs { dir: out, remote, scenario: sc, clock, instance, outcome, predictions: &predictions };
    let Converted { report, records, channel } = teleop_record::convert::convert(&inputs)?;
    let (mr, sr) = (records.master, records.slave);
    if let Some(scenario) = pages {
        let mut traces = crate::figures::Traces::new(sc.ticks());
        mr.iter().for_each(|r| traces.master.observe(r));
        sr.iter().for_each(|r| traces.slave.observe(r));
        traces.finish();
        let mut figs = crate::figures::run_figures(&traces, true);
        let rate = sc.timing.rate_hz;
        let delays = |d: teleop_common::vocab::Direction| -> Vec<(f64, f64)> {
            channel
                .samples
                .iter()
                .filter(|s| s.direction == d)
                .map(|s| (s.seq as f64 / rate, s.usable_ns().saturating_sub(s.tick_mono_ns) as f64 / 1e6))
                .collect()
        };
        figs.extend(crate::figures::channel_delay_figure(
            [
                ("m2s", delays(teleop_common::vocab::Direction::MasterToSlave)),
                ("s2m", delays(teleop_common::vocab::Direction::SlaveToMaster)),
            ],
            sc.ticks(),
        ));
        let figures = crate::figures::write(out, &figs)?;
        crate::pages::single(
            out,
            &format!(
                "teleop run: {} ({}, {} clock)",
                report.summary.scenario,
                report.summary.controller_label(),
                clock.name()
            ),
            &report.summary,
            Some(teleop_record::summary::runtime_table(&report)),
            scenario,
            figures,
        )?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_s_last_error_line_is_kept_for_its_fault() {
        let last = std::sync::Arc::new(std::sync::Mutex::new(None));
        let out: &'static [u8] =
            b" INFO ready ticks=6000\nERROR telemetry writer: No space left on device (os error 28)\n INFO done\n";
        forward("master", out, std::sync::Arc::clone(&last)).join().expect("forwarder");
        assert_eq!(
            last.lock().expect("lock").as_deref(),
            Some("telemetry writer: No space left on device (os error 28)")
        );
    }
}
