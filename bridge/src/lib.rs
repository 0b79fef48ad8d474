//! Teleop across two hosts: the bridge process, one per host.
//!
//! Each host of a run across two hosts runs its own side (master or slave), a
//! channel for the direction it receives, and this bridge. The sides and the
//! channel are the same-host processes, on iceoryx2 as ever; the bridge carries
//! what must cross between the hosts over Zenoh (keys `teleop/<link>/…`,
//! [`message::Keys`]):
//!
//! - **the sample streams**: the local side's samples (its `*_to_channel`
//!   service, which this host's channel does not read: it does not hold the
//!   outgoing direction) are put on `data/<direction>` as they
//!   are published, waking on `bridge_wake` (which the side notifies across
//!   hosts instead of this host's channel's `channel_wake`); the other
//!   host's samples arrive on the other key (a callback on Zenoh's thread),
//!   their times moved into this host's clock ([`clock::to_local_ns`]), and
//!   are published into this host's
//!   `*_to_channel` service as if the remote side were here, so this host's
//!   channel holds each until its send time plus the target delay (MODEL §2)
//!   in this host's clock. The end of a stream follows its last sample on the
//!   same key;
//! - **time**: the slave host's bridge estimates the offset of the two
//!   CLOCK_MONOTONICs NTP-style against the master host's `clock` queryable
//!   ([`clock::ClockOffset::estimate`]), or derives it from synchronised
//!   realtime clocks (`trust`);
//! - **start-up**: the master host's bridge asks the slave host's `ready`
//!   until the slave host's side and channel are ready and the clocks are
//!   known, checks it is the same run ([`message::Hello`]), and only then
//!   reports READY to its launcher; the launcher's START (epoch in the master
//!   host's clock) is served on `start`, which the slave host's bridge asks
//!   for and publishes to its own processes as START with the epoch in its own
//!   clock;
//! - **stop**: a STOP on either host is put on `stop/<role>`, and the other
//!   host's bridge publishes it to its own processes;
//! - **the end**: the other side's end reaches this host's channel as that
//!   side's DONE; the slave host serves its logs on `files`, and the master
//!   host's bridge fetches them into `remote/` of its run directory, from
//!   which its launcher writes the merged results.
//!
//! A lost link (a cut network, a dead host or bridge) is what the sides'
//! watchdogs already detect: no fresh sample within `link_timeout_ms`. The
//! bridge is not a real-time loop (Zenoh allocates per message); the sides'
//! loops are untouched by it. What it saw is written to `bridge.json`.

/// The clocks of two hosts (the arithmetic lives in the runtime, beside [`teleop_runtime::args::ClockSync`]).
pub use teleop_runtime::clock_offset as clock;
pub mod message;

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use teleop_common::control::Role;
use teleop_common::vocab::Process;
use teleop_runtime::RuntimeError;
use teleop_runtime::args::{ClockSync, ProcessConfig, Split};
use teleop_runtime::clock::monotonic_ns;
use teleop_runtime::ipc::{Ipc, ThreadSafeIpc};
use teleop_runtime::signals::StopFlag;
use teleop_runtime::wake::EventWaiter;
use teleop_runtime::wire::{
    BRIDGE_CODE, Control, Status, WIRE_LAYOUT_VERSION, WireSample, process_code, process_from_code, services,
};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::qos::{CongestionControl, Priority};

use crate::clock::{ClockOffset, Exchange, realtime_minus_monotonic_ns, to_local_ns};
use crate::message::{DataMessage, FileList, Hello, Keys, Ready, SAMPLE_BYTES, Start};

/// The bridge's report in the run directory.
pub const REPORT_FILE: &str = teleop_record::dir::BRIDGE_REPORT;
/// Where the master host's bridge puts the slave host's logs.
pub const REMOTE_DIR: &str = teleop_record::dir::REMOTE;
pub use teleop_record::hosts::BridgeReport;
/// Clock exchanges at start-up (the one with the least round trip is kept).
pub const CLOCK_EXCHANGES: usize = 200;
/// How often start-up asks the other host again.
const PROBE_EVERY: Duration = Duration::from_millis(20);
/// How long a single question to the other host may take.
const QUERY_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the slave host serves its logs after its end, if nobody fetches them.
pub const SERVE_FILES_FOR: Duration = Duration::from_secs(60);
/// A stopped slave host waits this long for the master host to begin fetching.
const FIRST_FETCH_WITHIN: Duration = Duration::from_secs(10);
/// How long the master host tries to fetch the slave host's logs.
const FETCH_FOR: Duration = Duration::from_secs(30);

/// What can end a bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Zenoh refused something.
    #[error("zenoh: {what}: {message}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's error.
        message: String,
    },
    /// The shared-memory side.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// The other host did not answer in time.
    #[error(
        "the {remote} host did not answer on {key} within {waited_s} s (is it started, with the same --link, and can it reach this host?)"
    )]
    NoAnswer {
        /// The other host's role.
        remote: &'static str,
        /// The key asked.
        key: String,
        /// How long it was asked (s).
        waited_s: f64,
    },
    /// The other host runs another run.
    #[error("the {remote} host's run is not this run: {why}")]
    Mismatch {
        /// The other host's role.
        remote: &'static str,
        /// What differs.
        why: String,
    },
    /// A file.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// This process is not a host of a run across two hosts.
    #[error("process.json has no `split`: a bridge runs only on a host of a run across two hosts")]
    NotSplit,
}

fn z<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> BridgeError + '_ {
    move |e| BridgeError::Zenoh { what: what.to_string(), message: e.to_string() }
}

/// Writes a bridge's report to `dir/bridge.json` atomically.
fn write_report(report: &BridgeReport, dir: &Path) -> Result<(), BridgeError> {
    let path = dir.join(REPORT_FILE);
    let text = serde_json::to_string_pretty(report).unwrap_or_default() + "\n";
    teleop_record::dir::write_atomic(&path, text)
        .map_err(|source| BridgeError::Io { what: format!("writing {}", path.display()), source })
}

/// The variable that configures Zenoh's runtime (its thread pools).
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// The runtime the launcher gives a bridge in [`ZENOH_RUNTIME_ENV`] unless the
/// user set one: every Zenoh task (receive, transmit, accept, network) handed
/// over to one worker thread. With the low-latency transport this cut Zenoh's
/// own one-way time on this machine from about 130 to 61 µs and its CPU per
/// sample each way from 13 % to 7 % of a core (`zenoh_floor`, BENCHMARKS.md):
/// a bridge carries one small sample each way a tick, and the thread hops of
/// the default pools cost more than the work.
pub const ZENOH_RUNTIME: &str = "(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app), app: (worker_threads: 1))";

/// The Zenoh configuration of this host: the file's, if any (else peer mode,
/// multicast scouting off), with the command line's endpoints on top.
pub fn zenoh_config(split: &Split) -> Result<zenoh::Config, BridgeError> {
    let mut cfg = match &split.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(z("reading the Zenoh configuration"))?,
        None => {
            let mut c = zenoh::Config::default();
            c.insert_json5("mode", "\"peer\"").map_err(z("mode"))?;
            c.insert_json5("scouting/multicast/enabled", "false").map_err(z("scouting"))?;
            // Reconnect soon after a cut (Zenoh's default waits up to 4 s).
            c.insert_json5(
                "connect/retry",
                "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }",
            )
            .map_err(z("retry"))?;
            // Zenoh's low-latency unicast transport: each message written at
            // once, no transmission pipeline (which needs QoS off, and every
            // message within one batch: the logs go in chunks). On this
            // machine it halves what Zenoh costs (BENCHMARKS.md).
            c.insert_json5("transport/unicast/lowlatency", "true").map_err(z("lowlatency"))?;
            c.insert_json5("transport/unicast/qos/enabled", "false").map_err(z("qos"))?;
            c
        }
    };
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    if !split.listen.is_empty() {
        cfg.insert_json5("listen/endpoints", &list(&split.listen)).map_err(z("listen endpoints"))?;
    }
    if !split.connect.is_empty() {
        cfg.insert_json5("connect/endpoints", &list(&split.connect)).map_err(z("connect endpoints"))?;
    }
    Ok(cfg)
}

/// The other role.
fn other(role: Role) -> Role {
    match role {
        Role::Master => Role::Slave,
        Role::Slave => Role::Master,
    }
}

/// The service a side publishes into (`master_to_channel`, `slave_to_channel`).
fn to_channel(role: Role) -> &'static str {
    match role {
        Role::Master => services::MASTER_TO_CHANNEL,
        Role::Slave => services::SLAVE_TO_CHANNEL,
    }
}

/// End codes shared between the threads.
const RUNNING: u8 = 0;
const ENDED_DONE: u8 = 1;
const ENDED_STOPPED: u8 = 2;

/// What the threads share.
#[derive(Debug, Default)]
struct Shared {
    /// The master host's epoch (master clock, ns; 0: not yet).
    master_epoch_ns: AtomicU64,
    /// Slave host: its side and channel are READY and the clocks known.
    ready: AtomicBool,
    /// How this host's side ended.
    local_side: AtomicU8,
    /// How the other side's stream ended.
    remote_side: AtomicU8,
    /// Slave host: everything it will serve is written.
    files_ready: AtomicBool,
    /// Master host: it fetched the files.
    fetched: AtomicBool,
    /// Slave host: the master host asked for the files (list or a piece).
    fetching: AtomicBool,
    /// Slave host: the clocks' offset, once measured (for `ready`).
    clock: std::sync::Mutex<Option<ClockOffset>>,
}

fn hello(config: &ProcessConfig) -> Result<Hello, BridgeError> {
    let sc = config.scenario()?;
    Ok(Hello {
        wire_layout: WIRE_LAYOUT_VERSION,
        scenario: sc.name.clone(),
        rate_hz: sc.timing.rate_hz,
        ticks: sc.ticks(),
        controllers: [sc.master.controller.kind.name().into(), sc.slave.controller.kind.name().into()],
        run_id: config.run_id.clone(),
    })
}

/// Asks `key` until an answer decodes as `T`, for at most `wait`.
fn ask<T: serde::de::DeserializeOwned>(
    session: &zenoh::Session,
    key: &str,
    remote: Role,
    wait: Duration,
    stop: &StopFlag,
) -> Result<Option<T>, BridgeError> {
    let t0 = Instant::now();
    while t0.elapsed() < wait {
        if stop.is_set() {
            return Ok(None);
        }
        let replies = session.get(key).timeout(QUERY_TIMEOUT).wait().map_err(z("asking the other host"))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Ok(v) = serde_json::from_slice::<T>(&sample.payload().to_bytes())
            {
                return Ok(Some(v));
            }
        }
        std::thread::sleep(PROBE_EVERY);
    }
    Err(BridgeError::NoAnswer { remote: remote.name(), key: key.into(), waited_s: wait.as_secs_f64() })
}

/// The slave host's estimate of the clocks' offset against the master host's
/// `clock` queryable.
fn measure_clock(
    session: &zenoh::Session,
    keys: &Keys,
    method: ClockSync,
    wait: Duration,
    stop: &StopFlag,
) -> Result<Option<ClockOffset>, BridgeError> {
    let mut exchanges = Vec::with_capacity(CLOCK_EXCHANGES);
    let mut master_realtime = None;
    let t0 = Instant::now();
    while exchanges.len() < CLOCK_EXCHANGES {
        if stop.is_set() {
            return Ok(None);
        }
        if t0.elapsed() > wait {
            return Err(BridgeError::NoAnswer {
                remote: Role::Master.name(),
                key: keys.clock(),
                waited_s: wait.as_secs_f64(),
            });
        }
        let t1 = monotonic_ns();
        let replies =
            session.get(keys.clock()).timeout(QUERY_TIMEOUT).wait().map_err(z("asking the clock"))?;
        let Ok(reply) = replies.recv() else {
            // No answer (the master host not reachable yet): ask again soon,
            // not at once.
            std::thread::sleep(PROBE_EVERY);
            continue;
        };
        let t4 = monotonic_ns();
        let Ok(sample) = reply.result() else {
            std::thread::sleep(PROBE_EVERY);
            continue;
        };
        let bytes = sample.payload().to_bytes();
        if bytes.len() != 24 {
            continue;
        }
        let word = |i: usize| u64::from_le_bytes(bytes[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
        exchanges.push(Exchange { t1, t2: word(0), t3: word(1), t4 });
        master_realtime = Some(word(2) as i64);
    }
    Ok(match method {
        ClockSync::Estimate => ClockOffset::estimate(&exchanges),
        ClockSync::Trust => master_realtime.map(|m| ClockOffset::trusted(m, realtime_minus_monotonic_ns())),
    })
}

/// The bridge's ports on this host's iceoryx2 services.
#[derive(Debug)]
struct LocalPorts {
    /// READY and DONE (its own, and the other side's DONE for the channel).
    status: iceoryx2::port::publisher::Publisher<ipc::Service, Status, ()>,
    /// This host's processes' READY, DONE, STOPPED.
    statuses: iceoryx2::port::subscriber::Subscriber<ipc::Service, Status, ()>,
    /// The launcher's START and STOP.
    control_in: iceoryx2::port::subscriber::Subscriber<ipc::Service, Control, ()>,
    /// The other host's START (slave host) and STOP.
    control_out: iceoryx2::port::publisher::Publisher<ipc::Service, Control, ()>,
}

impl LocalPorts {
    fn open(ipc: &Ipc) -> Result<Self, BridgeError> {
        Ok(Self {
            status: ipc.publisher::<Status>(services::STATUS)?,
            statuses: ipc.subscriber::<Status>(services::STATUS)?,
            control_in: ipc.subscriber::<Control>(services::CONTROL)?,
            control_out: ipc.publisher::<Control>(services::CONTROL)?,
        })
    }

    fn announce(&self, process: u32, state: u32) {
        let _ = self.status.send_copy(Status { process, state, pid: u64::from(std::process::id()) });
    }

    fn command(&self, command: u32, epoch_ns: u64) {
        let _ = self.control_out.send_copy(Control { command, reserved: 0, epoch_ns });
    }

    /// Slave host: until its side and channel are READY (false: stopped).
    fn wait_for_ready(&self, wait: Duration, stop: &StopFlag) -> Result<bool, BridgeError> {
        let mut seen = Vec::new();
        let t0 = Instant::now();
        while !(seen.contains(&Process::Slave) && seen.contains(&Process::Channel)) {
            if stop.is_set() {
                return Ok(false);
            }
            if t0.elapsed() > wait {
                return Err(BridgeError::Runtime(RuntimeError::StartTimeout(wait.as_secs())));
            }
            while let Ok(Some(s)) = self.statuses.receive() {
                if s.payload().state == Status::READY
                    && let Some(p) = process_from_code(s.payload().process)
                {
                    seen.push(p);
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(true)
    }

    /// Master host: the launcher's START epoch (`None`: stopped first).
    fn wait_for_start(&self, stop: &StopFlag) -> Option<u64> {
        while !stop.is_set() {
            if let Ok(Some(c)) = self.control_in.receive() {
                match c.payload().command {
                    Control::START => return Some(c.payload().epoch_ns),
                    Control::STOP => stop.set(),
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }
}

/// Runs the bridge of this host to the end of the run.
pub fn run(config: &ProcessConfig, stop: &StopFlag) -> Result<(), BridgeError> {
    let split = config.split.clone().ok_or(BridgeError::NotSplit)?;
    let (role, remote) = (split.role, other(split.role));
    let keys = Keys::new(&split.link);
    let hello = hello(config)?;
    let wait = Duration::from_secs_f64(split.wait_s);
    let restart = config.rejoin.map_or(0, |r| r.count);
    let mut report = match config.rejoin {
        Some(_) => BridgeReport::read(&config.out).unwrap_or_default(),
        None => BridgeReport::default(),
    };
    report.role = Some(role);
    report.link = split.link.clone();
    report.run_id = config.run_id.clone();
    report.restarts = restart;

    let session = zenoh::open(zenoh_config(&split)?).wait().map_err(z("opening the session"))?;
    let _alive = session
        .liveliness()
        .declare_token(keys.alive(role))
        .wait()
        .map_err(z("declaring the bridge alive"))?;
    let ipc = Ipc::new(&config.instance, "bridge")?;
    let ports = LocalPorts::open(&ipc)?;
    let shared = Arc::new(Shared::default());

    // What this host answers.
    let _queryables = serve(&session, &keys, role, &hello, &shared, &config.out)?;
    // The other host's stops, declared before anyone starts (its samples:
    // below, once the clock offset is known, still before this host is READY
    // and so before any START).
    let remote_stop = session
        .declare_subscriber(keys.stop(remote))
        .wait()
        .map_err(z("subscribing to the other host's stop"))?;
    let stop_pub = session.declare_publisher(keys.stop(role)).wait().map_err(z("declaring the stop"))?;

    // Start-up: the clocks and the other host's readiness.
    if config.rejoin.is_none() {
        match role {
            Role::Slave => {
                let Some(clock) = measure_clock(&session, &keys, split.clocks, wait, stop)? else {
                    return Ok(());
                };
                tracing::info!(
                    offset_ns = clock.master_minus_slave_ns,
                    uncertainty_ns = clock.uncertainty_ns,
                    method = clock.method.name(),
                    "clocks"
                );
                report.clock = Some(clock);
                *shared.clock.lock().unwrap_or_else(|e| e.into_inner()) = Some(clock);
                // Ready once this host's side and channel are.
                if !ports.wait_for_ready(wait, stop)? {
                    return Ok(());
                }
                shared.ready.store(true, Ordering::Release);
            }
            Role::Master => {
                let Some(ready) = ask::<Ready>(&session, &keys.ready(), remote, wait, stop)? else {
                    return Ok(());
                };
                if let Some(why) = hello.mismatch(&ready.hello) {
                    return Err(BridgeError::Mismatch { remote: remote.name(), why });
                }
                report.clock = Some(ready.clock);
                report.peer_run_id = ready.hello.run_id.clone();
            }
        }
        write_report(&report, &config.out)?;
    }
    let Some(clock) = report.clock else {
        return Err(BridgeError::Io {
            what: format!("a restarted bridge reading {}", config.out.join(REPORT_FILE).display()),
            source: std::io::Error::other("no clock offset recorded"),
        });
    };
    let offset = clock.remote_minus_local_ns(role);
    if config.rejoin.is_some() {
        // A restart answers as the bridge before it did.
        *shared.clock.lock().unwrap_or_else(|e| e.into_inner()) = Some(clock);
        shared.ready.store(true, Ordering::Release);
        if role == Role::Master {
            shared.master_epoch_ns.store(config.rejoin.map_or(0, |r| r.epoch_ns), Ordering::Release);
        }
        tracing::warn!(restart, "restarted: rejoining the run with the clock offset it measured");
    }

    // The two streams.
    let outbound = {
        let (session, keys, stop, shared, instance) =
            (session.clone(), keys.clone(), stop.clone(), Arc::clone(&shared), config.instance.clone());
        let direction = split.outgoing();
        std::thread::Builder::new()
            .name("bridge-out".into())
            .spawn(move || send_local(&instance, role, &session, &keys.data(direction), &stop, &shared))
            .map_err(|source| BridgeError::Io { what: "starting the sending thread".into(), source })?
    };
    let inbound = Arc::new(Inbound::open(&config.instance, remote, offset, Arc::clone(&shared))?);
    let inbox = {
        let inbound = Arc::clone(&inbound);
        session
            .declare_subscriber(keys.data(split.incoming()))
            .callback(move |sample| inbound.on_sample(&sample))
            .wait()
            .map_err(z("subscribing to the other host's samples"))?
    };
    ports.announce(BRIDGE_CODE, Status::READY);
    tracing::info!(role = role.name(), link = split.link.as_str(), restart, "ready");

    // The epoch.
    if config.rejoin.is_none() {
        match role {
            Role::Master => {
                if let Some(epoch) = ports.wait_for_start(stop) {
                    report.epoch_ns = Some(epoch);
                    shared.master_epoch_ns.store(epoch, Ordering::Release);
                }
            }
            Role::Slave => {
                if let Some((start, theirs)) =
                    ask::<(Start, Hello)>(&session, &keys.start(), remote, wait, stop)?
                {
                    if let Some(why) = hello.mismatch(&theirs) {
                        return Err(BridgeError::Mismatch { remote: remote.name(), why });
                    }
                    report.peer_run_id = theirs.run_id.clone();
                    let epoch = to_local_ns(start.epoch_ns, offset);
                    report.epoch_ns = Some(epoch);
                    ports.command(Control::START, epoch);
                    tracing::info!(epoch_ns = epoch, master_epoch_ns = start.epoch_ns, "start");
                }
            }
        }
        write_report(&report, &config.out)?;
    }

    // The run: relay stops, tell the channel of the other side's end, wait
    // for both ends.
    let started = (Instant::now(), teleop_runtime::clock::process_cpu_ns());
    follow_run(&ports, role, &remote_stop, &stop_pub, &shared, stop);
    stop.set();
    let out = outbound.join().unwrap_or_default();
    // No sample after this: the counts are final.
    if let Err(e) = inbox.undeclare().wait() {
        tracing::warn!("undeclaring the sample subscriber: {e}");
    }
    let inb = inbound.counts();
    report.sent += out.sent;
    report.send_failures += out.failures;
    report.received += inb.received;
    report.seq_gaps += inb.missing;
    report.republish_failures += inb.failures;
    report.one_way_us = teleop_common::stats::histogram_quantiles(&inb.one_way_ns);
    let wall_ns = started.0.elapsed().as_nanos().max(1) as f64;
    report.cpu_percent =
        Some(teleop_runtime::clock::process_cpu_ns().saturating_sub(started.1) as f64 / wall_ns * 100.0);
    report.remote_completed = match shared.remote_side.load(Ordering::Acquire) {
        ENDED_DONE => Some(true),
        ENDED_STOPPED => Some(false),
        _ => None,
    };
    hand_over_logs(&session, &keys, role, &shared, &config.out, &mut report, stop)?;
    write_report(&report, &config.out)?;
    ports.announce(BRIDGE_CODE, Status::DONE);
    tracing::info!(
        sent = report.sent,
        received = report.received,
        seq_gaps = report.seq_gaps,
        one_way_p50_us = report.one_way_us.as_ref().map_or(0.0, |q| q.p50),
        "done"
    );
    Ok(())
}

/// From START to this host's end: relays stops both ways, tells this host's
/// channel of the other side's end, and returns once this host's side and
/// channel have ended and the other side's stream too (or a stop: the other
/// host may never send its end).
fn follow_run(
    ports: &LocalPorts,
    role: Role,
    remote_stop: &zenoh::pubsub::Subscriber<FifoChannelHandler<zenoh::sample::Sample>>,
    stop_pub: &zenoh::pubsub::Publisher<'_>,
    shared: &Shared,
    stop: &StopFlag,
) {
    let remote = other(role);
    let mut local = Vec::new();
    let mut remote_told = false;
    let mut stop_sent = false;
    let mut ended_at = None;
    loop {
        while let Ok(Some(c)) = ports.control_in.receive() {
            if c.payload().command == Control::STOP && !stop_sent {
                // This host's launcher stops the run: so must the other host.
                let _ = stop_pub.put(vec![1u8]).wait();
                stop_sent = true;
            }
        }
        if let Ok(Some(_)) = remote_stop.try_recv()
            && !stop_sent
        {
            tracing::warn!("the {} host stopped the run", remote.name());
            // The launcher first (an interruption, not faults to restart),
            // then this host's processes.
            ports.announce(BRIDGE_CODE, Status::STOPPED);
            ports.command(Control::STOP, 0);
            stop_sent = true;
        }
        while let Ok(Some(s)) = ports.statuses.receive() {
            let st = *s.payload();
            let Some(p) = process_from_code(st.process) else { continue };
            let ended = st.state == Status::DONE || st.state == Status::STOPPED;
            if ended && p.role() == Some(role) {
                let code = if st.state == Status::DONE { ENDED_DONE } else { ENDED_STOPPED };
                shared.local_side.store(code, Ordering::Release);
            }
            if ended && (p == Process::Channel || p.role() == Some(role)) && !local.contains(&p) {
                local.push(p);
            }
        }
        let remote_end = shared.remote_side.load(Ordering::Acquire);
        if remote_end != RUNNING && !remote_told {
            // The channel closes the direction on the sender's DONE (after its
            // last sample, which the receiving callback published first).
            let state = if remote_end == ENDED_DONE { Status::DONE } else { Status::STOPPED };
            let process = match remote {
                Role::Master => process_code(Process::Master),
                Role::Slave => process_code(Process::Slave),
            };
            ports.announce(process, state);
            remote_told = true;
        }
        // This host's side and channel ended, and the other side's stream
        // (or a stop: the other host may never send its end).
        let local_ended = local.len() == 2;
        if local_ended && ended_at.is_none() {
            ended_at = Some(Instant::now());
        }
        if let Some(at) = ended_at
            && (remote_told || stop.is_set() || stop_sent || at.elapsed() > SERVE_FILES_FOR)
        {
            break;
        }
        if stop.is_set() && !stop_sent {
            let _ = stop_pub.put(vec![1u8]).wait();
            stop_sent = true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The end: the slave host serves its logs (its report written first) until
/// the master host fetched them; the master host fetches them into
/// `remote/` and says so.
fn hand_over_logs(
    session: &zenoh::Session,
    keys: &Keys,
    role: Role,
    shared: &Shared,
    out: &Path,
    report: &mut BridgeReport,
    stop: &StopFlag,
) -> Result<(), BridgeError> {
    if role == Role::Slave {
        // Complete before it is served: the master host fetches it too.
        write_report(report, out)?;
        shared.files_ready.store(true, Ordering::Release);
        let t0 = Instant::now();
        // Stopped here (Ctrl-C), a master host that does not start fetching
        // soon is gone: do not keep the user waiting for it.
        let gone =
            || stop.is_set() && !shared.fetching.load(Ordering::Acquire) && t0.elapsed() > FIRST_FETCH_WITHIN;
        while !shared.fetched.load(Ordering::Acquire) && t0.elapsed() < SERVE_FILES_FOR && !gone() {
            std::thread::sleep(Duration::from_millis(10));
        }
        if !shared.fetched.load(Ordering::Acquire) {
            tracing::warn!("the master host did not fetch this host's logs within {SERVE_FILES_FOR:?}");
        }
    }
    if role == Role::Master {
        match fetch_files(session, keys, &out.join(REMOTE_DIR)) {
            Ok(files) => report.fetched = files,
            Err(e) => {
                tracing::warn!("the slave host's logs were not fetched: {e}");
                report.fetch_error = Some(e.to_string());
            }
        }
        let _ = session.put(format!("{}/fetched", keys.files()), vec![1u8]).wait();
    }
    Ok(())
}

/// Declares what this host answers: the master host its `clock` and `start`,
/// the slave host its `ready` and `files` (and hears `files/fetched`).
fn serve(
    session: &zenoh::Session,
    keys: &Keys,
    role: Role,
    hello: &Hello,
    shared: &Arc<Shared>,
    out: &Path,
) -> Result<Vec<Box<dyn std::any::Any + Send>>, BridgeError> {
    let mut held: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
    match role {
        Role::Master => {
            let clock = session
                .declare_queryable(keys.clock())
                .callback(|query| {
                    let t2 = monotonic_ns();
                    let mut bytes = Vec::with_capacity(24);
                    bytes.extend_from_slice(&t2.to_le_bytes());
                    let real = realtime_minus_monotonic_ns();
                    let t3 = monotonic_ns();
                    bytes.extend_from_slice(&t3.to_le_bytes());
                    bytes.extend_from_slice(&real.to_le_bytes());
                    answer(&query, Ok(bytes));
                })
                .wait()
                .map_err(z("serving the clock"))?;
            held.push(Box::new(clock));
            let (shared, hello) = (Arc::clone(shared), hello.clone());
            let start = session
                .declare_queryable(keys.start())
                .callback(move |query| {
                    let epoch_ns = shared.master_epoch_ns.load(Ordering::Acquire);
                    answer(
                        &query,
                        match epoch_ns {
                            0 => Err("not started yet".into()),
                            _ => Ok(serde_json::to_vec(&(Start { epoch_ns }, &hello)).unwrap_or_default()),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the start"))?;
            held.push(Box::new(start));
        }
        Role::Slave => {
            let (s, hello) = (Arc::clone(shared), hello.clone());
            let ready = session
                .declare_queryable(keys.ready())
                .callback(move |query| {
                    let clock = *s.clock.lock().unwrap_or_else(|e| e.into_inner());
                    answer(
                        &query,
                        match clock.filter(|_| s.ready.load(Ordering::Acquire)) {
                            Some(clock) => Ok(serde_json::to_vec(&Ready { hello: hello.clone(), clock })
                                .unwrap_or_default()),
                            None => Err("not ready yet".into()),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the readiness"))?;
            held.push(Box::new(ready));
            let (s, dir) = (Arc::clone(shared), out.to_path_buf());
            let files = session
                .declare_queryable(keys.files())
                .callback(move |query| {
                    s.fetching.store(true, Ordering::Release);
                    if !s.files_ready.load(Ordering::Acquire) {
                        answer(&query, Err("the run has not ended here yet".into()));
                        return;
                    }
                    let list = served_files(&dir);
                    let params = query.parameters();
                    answer(
                        &query,
                        match (params.get("name"), params.get("offset").map(str::parse::<u64>)) {
                            (None, _) => {
                                Ok(serde_json::to_vec(&FileList { files: list }).unwrap_or_default())
                            }
                            (Some(name), Some(Ok(offset))) if list.iter().any(|(n, _)| n == name) => {
                                file_chunk(&dir.join(name), offset)
                                    .map_err(|e| format!("reading {name}: {e}"))
                            }
                            (Some(name), _) => Err(format!("no file {name:?} served (or no offset=N)")),
                        },
                    );
                })
                .wait()
                .map_err(z("serving the logs"))?;
            held.push(Box::new(files));
            let s = Arc::clone(shared);
            let fetched = session
                .declare_subscriber(format!("{}/fetched", keys.files()))
                .callback(move |_| s.fetched.store(true, Ordering::Release))
                .wait()
                .map_err(z("hearing the fetch"))?;
            held.push(Box::new(fetched));
        }
    }
    Ok(held)
}

/// Answers a query: a reply, or an error reply with the reason.
fn answer(query: &zenoh::query::Query, body: Result<Vec<u8>, String>) {
    let _ = match body {
        Ok(bytes) => query.reply(query.key_expr().clone(), bytes).wait(),
        Err(why) => query.reply_err(why.into_bytes()).wait(),
    };
}

/// The logs travel in pieces of this size: every message of the low-latency
/// transport must fit in one batch (64 KiB).
pub const FILE_CHUNK_BYTES: u64 = 32 * 1024;

/// `path`'s bytes from `offset`, at most [`FILE_CHUNK_BYTES`].
fn file_chunk(path: &Path, offset: u64) -> std::io::Result<Vec<u8>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path)?;
    f.seek(SeekFrom::Start(offset))?;
    let mut chunk = Vec::with_capacity(FILE_CHUNK_BYTES as usize);
    f.take(FILE_CHUNK_BYTES).read_to_end(&mut chunk)?;
    Ok(chunk)
}

/// The slave host's files the master host needs for the merged results: the
/// slave's and the channel's logs (restarts included), the channel's swaps and
/// the bridge's report.
pub fn served_files(dir: &Path) -> Vec<(String, u64)> {
    let mut files: Vec<(String, u64)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let wanted = ((name.starts_with("slave.") || name.starts_with("channel."))
                && name.ends_with(".tlog"))
                || name == "channel.swaps.jsonl"
                || name == REPORT_FILE;
            let size = e.metadata().ok()?.len();
            wanted.then_some((name, size))
        })
        .collect();
    files.sort();
    files
}

/// Master host: fetches the slave host's [`served_files`] into `dir`.
fn fetch_files(session: &zenoh::Session, keys: &Keys, dir: &Path) -> Result<Vec<String>, BridgeError> {
    std::fs::create_dir_all(dir)
        .map_err(|source| BridgeError::Io { what: format!("creating {}", dir.display()), source })?;
    let never = StopFlag::manual();
    let Some(list) = ask::<FileList>(session, &keys.files(), Role::Slave, FETCH_FOR, &never)? else {
        return Ok(Vec::new());
    };
    let mut fetched = Vec::new();
    for (name, size) in list.files {
        let mut bytes = Vec::with_capacity(size as usize);
        while (bytes.len() as u64) < size {
            let selector = format!("{}?name={name};offset={}", keys.files(), bytes.len());
            let replies =
                session.get(selector.as_str()).timeout(FETCH_FOR).wait().map_err(z("fetching a log"))?;
            let reply = replies.recv().map_err(z("fetching a log"))?;
            let sample = reply.result().map_err(|e| BridgeError::Zenoh {
                what: format!("fetching {name}"),
                message: String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
            })?;
            let chunk = sample.payload().to_bytes();
            if chunk.is_empty() {
                break;
            }
            bytes.extend_from_slice(&chunk);
        }
        if bytes.len() as u64 != size {
            return Err(BridgeError::Zenoh {
                what: format!("fetching {name}"),
                message: format!("{} bytes arrived, {size} listed", bytes.len()),
            });
        }
        let path = dir.join(&name);
        std::fs::write(&path, &bytes)
            .map_err(|source| BridgeError::Io { what: format!("writing {}", path.display()), source })?;
        fetched.push(name);
    }
    Ok(fetched)
}

/// What the sending thread counted.
#[derive(Debug, Default)]
struct Sent {
    sent: u64,
    failures: u64,
}

/// This host's side's samples onto Zenoh, as they are published (woken by
/// `bridge_wake`, which the side notifies across hosts instead of
/// `channel_wake`), then the stream's end.
fn send_local(
    instance: &str,
    role: Role,
    session: &zenoh::Session,
    key: &str,
    stop: &StopFlag,
    shared: &Shared,
) -> Sent {
    let run = || -> Result<Sent, BridgeError> {
        let ipc = Ipc::new(instance, "bridge")?;
        let samples = ipc.subscriber::<WireSample>(to_channel(role))?;
        let wake = EventWaiter::new(ipc.listener(services::BRIDGE_WAKE)?);
        let publisher = session
            .declare_publisher(key.to_string())
            // Block, not drop: no sample is lost while the link is up (this
            // thread waits instead; the side's loop never does, and what it
            // publishes meanwhile waits in the iceoryx2 queue, whose overflow
            // is safe: the oldest goes first).
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(z("declaring the sample publisher"))?;
        let mut counts = Sent::default();
        let mut buf = [0u8; SAMPLE_BYTES];
        loop {
            // The end first: what was published before it is drained below.
            let end = shared.local_side.load(Ordering::Acquire);
            while let Ok(Some(s)) = samples.receive() {
                let n = DataMessage::Sample(*s.payload()).encode(&mut buf);
                match publisher.put(buf[..n].to_vec()).wait() {
                    Ok(()) => counts.sent += 1,
                    Err(_) => counts.failures += 1,
                }
            }
            if end != RUNNING {
                let n = DataMessage::End { completed: end == ENDED_DONE }.encode(&mut buf);
                let _ = publisher.put(buf[..n].to_vec()).wait();
                return Ok(counts);
            }
            if stop.is_set() {
                return Ok(counts);
            }
            wake.wait_for(Duration::from_millis(10));
        }
    };
    run().unwrap_or_else(|e| {
        tracing::error!("sending this host's samples: {e}");
        Sent::default()
    })
}

/// What the receiving callback counted.
#[derive(Debug)]
struct Received {
    received: u64,
    missing: u64,
    failures: u64,
    one_way_ns: Histogram<u64>,
}

impl Default for Received {
    fn default() -> Self {
        Self {
            received: 0,
            missing: 0,
            failures: 0,
            one_way_ns: Histogram::new(3)
                .unwrap_or_else(|_| unreachable!("3 significant digits are allowed")),
        }
    }
}

/// The other host's samples into this host's shared memory, their times in
/// this host's clock, as if the other side published them here: a Zenoh
/// callback, on Zenoh's own thread as each sample arrives (no hop to a
/// thread of the bridge's: 15-20 µs one way and about 1 % of a core less per
/// bridge on the test machine, BENCHMARKS.md), through ports of a thread-safe
/// iceoryx2 node.
struct Inbound {
    remote_minus_local_ns: i64,
    shared: Arc<Shared>,
    state: std::sync::Mutex<InboundState>,
}

/// What [`Inbound`] publishes with and counts.
struct InboundState {
    publisher: Publisher<ipc_threadsafe::Service, WireSample, ()>,
    wake: iceoryx2::port::notifier::Notifier<ipc_threadsafe::Service>,
    counts: Received,
    last_seq: Option<u64>,
    /// The other side's stream has ended: later samples are not its.
    ended: bool,
    /// Kept alive with its ports.
    _node: ThreadSafeIpc,
}

impl Inbound {
    /// Opens the ports into this host's `*_to_channel` of `remote` (its
    /// channel's input, as if the remote side were here) and `channel_wake`.
    fn open(
        instance: &str,
        remote: Role,
        remote_minus_local_ns: i64,
        shared: Arc<Shared>,
    ) -> Result<Self, BridgeError> {
        let node = ThreadSafeIpc::new(instance, "bridge-in")?;
        let publisher = node.publisher::<WireSample>(to_channel(remote))?;
        let wake = node.notifier(services::CHANNEL_WAKE)?;
        Ok(Self {
            remote_minus_local_ns,
            shared,
            state: std::sync::Mutex::new(InboundState {
                publisher,
                wake,
                counts: Received::default(),
                last_seq: None,
                ended: false,
                _node: node,
            }),
        })
    }

    /// One message from the other host: a sample (published here, the
    /// channel woken) or the stream's end (told to the channel by
    /// [`follow_run`]).
    fn on_sample(&self, sample: &zenoh::sample::Sample) {
        let arrival = monotonic_ns();
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if st.ended {
            return;
        }
        match DataMessage::decode(&sample.payload().to_bytes()) {
            Ok(DataMessage::Sample(mut w)) => {
                w.tick_mono_ns = to_local_ns(w.tick_mono_ns, self.remote_minus_local_ns);
                w.publish_ns = to_local_ns(w.publish_ns, self.remote_minus_local_ns);
                let _ = st.counts.one_way_ns.record(arrival.saturating_sub(w.publish_ns));
                if let Some(l) = st.last_seq
                    && w.seq > l + 1
                {
                    st.counts.missing += w.seq - l - 1;
                }
                st.last_seq = Some(st.last_seq.map_or(w.seq, |l| l.max(w.seq)));
                st.counts.received += 1;
                if st.publisher.send_copy(w).is_err() {
                    st.counts.failures += 1;
                }
                let _ = st.wake.notify();
            }
            Ok(DataMessage::End { completed }) => {
                let code = if completed { ENDED_DONE } else { ENDED_STOPPED };
                self.shared.remote_side.store(code, Ordering::Release);
                st.ended = true;
            }
            Err(e) => tracing::warn!("from the other host: {e}"),
        }
    }

    /// What arrived so far.
    fn counts(&self) -> Received {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        std::mem::take(&mut st.counts)
    }
}
