//! The real children: the processes the launcher starts (`teleop process
//! <part>`, their output forwarded line by line to the console), the iceoryx2
//! status and control services, the stop flag, and the instance's lock.

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc::Service;
use nix::fcntl::{Flock, FlockArg};
use nix::sys::signal::Signal;
use teleop_common::vocab::Process;
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::{cleanup_dead_nodes, live_nodes};
use teleop_runtime::signals::StopFlag;
use teleop_runtime::wire::{Control, Status};

use super::policy::STOP_GRACE;
use super::{Children, Exit, Part, RemoteCommand, Report};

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

pub(super) struct Running {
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

pub(super) fn spawn(process: Part, config: &Path, restart: Option<(u32, u64)>) -> Result<Running> {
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

fn stop_all(children: &mut [Running], control: &Publisher<Service, Control, ()>) {
    let _ = control.send_copy(Control { command: Control::STOP, reserved: 0, epoch_ns: 0 });
    for c in children.iter().filter(|c| c.exit.is_none()) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(c.child.id() as i32), Signal::SIGTERM);
    }
    // A bridge hands over the logs before it exits (the slave host's until the
    // master host fetched them): it gets that long.
    let grace = |p: Part| match p {
        Part::Bridge => teleop_bridge::SERVE_FILES_FOR + Duration::from_secs(5),
        Part::Process(_) | Part::Plant(_) => STOP_GRACE,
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

/// Takes the instance for this run: its lock, no live Teleop node of another
/// run, and the leftovers of dead ones (a SIGKILLed run) cleaned. Foreign
/// nodes (taps waiting for the run) are welcome and listed.
pub fn claim_instance(instance: &str) -> Result<InstanceLock> {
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

/// The real children of a run: its processes, the status and control
/// services, and the launcher's stop flag.
pub struct Processes {
    children: Vec<Running>,
    /// Processes that died and were replaced (their output forwarders).
    retired: Vec<Running>,
    /// `process.json`, for restarts.
    config: PathBuf,
    statuses: Subscriber<Service, Status, ()>,
    control: Publisher<Service, Control, ()>,
    /// On a slave host: START comes from the master host (through the bridge).
    control_in: Option<Subscriber<Service, Control, ()>>,
    stop: StopFlag,
}

impl std::fmt::Debug for Processes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Processes").field("children", &self.children.len()).finish_non_exhaustive()
    }
}

/// The services [`Processes`] talk through.
pub struct Services {
    /// The processes' READY, DONE and STOPPED.
    pub statuses: Subscriber<Service, Status, ()>,
    /// START and STOP to the processes.
    pub control: Publisher<Service, Control, ()>,
    /// On a slave host: the master host's START and STOP, through the bridge.
    pub control_in: Option<Subscriber<Service, Control, ()>>,
}

impl std::fmt::Debug for Services {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Services").field("control_in", &self.control_in.is_some()).finish_non_exhaustive()
    }
}

impl Processes {
    /// Starts `parts` with `config` (`process.json`); if one cannot start,
    /// stops those already started and says why.
    pub fn start(parts: &[Part], config: &Path, services: Services, stop: StopFlag) -> Result<Self> {
        let mut children = Vec::new();
        for p in parts.iter().copied() {
            match spawn(p, config, None) {
                Ok(r) => children.push(r),
                Err(e) => {
                    stop_all(&mut children, &services.control);
                    return Err(e);
                }
            }
        }
        Ok(Self {
            children,
            retired: Vec::new(),
            config: config.to_path_buf(),
            statuses: services.statuses,
            control: services.control,
            control_in: services.control_in,
            stop,
        })
    }

    /// Stops every child still running: STOP, then SIGTERM, then after its
    /// grace SIGKILL.
    pub fn stop_all(&mut self) {
        stop_all(&mut self.children, &self.control);
    }

    /// Waits for every child's output to be forwarded (after their ends).
    pub fn join_output(&mut self) {
        for c in self.children.iter_mut().chain(self.retired.iter_mut()) {
            for f in c.forwarders.drain(..) {
                let _ = f.join();
            }
        }
    }
}

impl Children for Processes {
    fn restart(&mut self, part: Part, restart: (u32, u64)) -> Result<()> {
        let new = spawn(part, &self.config, Some(restart))?;
        if let Some(i) = self.children.iter().position(|c| c.process == part) {
            let old = std::mem::replace(&mut self.children[i], new);
            self.retired.push(old);
        }
        Ok(())
    }

    fn exit_of(&mut self, part: Part) -> Option<Exit> {
        poll(&mut self.children);
        let c = self.children.iter().find(|c| c.process == part)?;
        let st = c.exit?;
        Some(Exit { success: st.success(), signalled: st.signal().is_some(), described: c.ended_with(st) })
    }

    fn reports(&mut self) -> Vec<(Part, Report)> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.statuses.receive() {
            let Some(p) = Part::of_code(s.payload().process) else { continue };
            let r = match s.payload().state {
                Status::READY => Report::Ready,
                Status::DONE => Report::Done,
                Status::STOPPED => Report::Stopped,
                _ => continue,
            };
            out.push((p, r));
        }
        out
    }

    fn publish_start(&mut self, epoch_ns: u64) -> bool {
        self.control.send_copy(Control { command: Control::START, reserved: 0, epoch_ns }).is_ok()
    }

    fn record_start(&mut self, epoch_ns: u64) {
        let kept = ProcessConfig::read(&self.config).map_err(anyhow::Error::from).and_then(|c| {
            teleop_record::dir::StartRecord::at(&c.run_id, epoch_ns, monotonic_ns()).write(&c.out)
        });
        if let Err(e) = kept {
            crate::console::err(&format!("[launch] tick 0's wall-clock instant not kept: {e:#}"));
        }
    }

    fn remote_command(&mut self) -> Option<RemoteCommand> {
        let control_in = self.control_in.as_ref()?;
        while let Ok(Some(c)) = control_in.receive() {
            match c.payload().command {
                Control::START => return Some(RemoteCommand::Start { epoch_ns: c.payload().epoch_ns }),
                Control::STOP => return Some(RemoteCommand::Stop),
                _ => {}
            }
        }
        None
    }

    fn pids(&self) -> Vec<(Process, u32)> {
        self.children.iter().filter_map(|c| Some((c.process.process()?, c.child.id()))).collect()
    }

    fn interrupted(&self) -> bool {
        self.stop.is_set()
    }

    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }

    fn say(&mut self, line: &str) {
        crate::console::err(line);
    }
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
