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
mod files;
mod handshake;
pub mod keys;
pub mod message;
pub mod refusals;
mod report;
mod streams;

pub use files::{FILE_CHUNK_BYTES, served_files};
use files::{hand_over_logs, serve};
use handshake::{LocalPorts, ask, hello, measure_clock};
use report::write_report;
use streams::{Inbound, send_local};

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
    #[error("zenoh: {what}: {source}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's error, kept as the source (printed once by
        /// `teleop_runtime::chain`).
        source: zenoh::Error,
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
    /// The link's keys.
    #[error("--keys: {0}")]
    Keys(String),
    /// This process is not a host of a run across two hosts.
    #[error("process.json has no `split`: a bridge runs only on a host of a run across two hosts")]
    NotSplit,
}

fn z<E: Into<zenoh::Error>>(what: &str) -> impl FnOnce(E) -> BridgeError + '_ {
    move |e| BridgeError::Zenoh { what: what.to_string(), source: e.into() }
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

/// The Zenoh transport lease on the QUIC link (ms): how long a silent peer
/// keeps its transport.
pub const QUIC_LEASE_MS: u64 = 1000;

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
    if let Some(dir) = &split.keys {
        let files = keys::TlsFiles::check(
            dir,
            split.role,
            &split.link,
            (teleop_common::run_id::unix_now_ns() / 1_000_000_000) as i64,
        )
        .map_err(|e| BridgeError::Keys(e.to_string()))?;
        let path = |p: &Path| serde_json::to_string(&p.to_string_lossy()).unwrap_or_default();
        let (ca, cert, key) = (path(&files.ca), path(&files.cert), path(&files.key));
        let tls = format!(
            "{{ root_ca_certificate: {ca}, listen_certificate: {cert}, listen_private_key: {key}, \
             connect_certificate: {cert}, connect_private_key: {key}, enable_mtls: true, \
             verify_name_on_connect: false, close_link_on_expiration: false }}"
        );
        // The server's name is not an address either host knows at `keys
        // init`: its certificate's name is checked by access control instead
        // (a peer of any other name gets nothing through). Expiry is checked
        // before the run (its certificates must outlast it): Zenoh 1.10.2's
        // close_link_on_expiration panics at the session's close ("handle
        // should be set", zenoh-link-commons tls.rs:192).
        cfg.insert_json5("transport/link/tls", &tls).map_err(z("TLS"))?;
        // QUIC runs on UDP: a dead peer (a killed bridge) sends no reset,
        // and until its transport's lease ends the other host's puts go to
        // its stale subscriptions and the restarted bridge gets nothing (seen
        // with the default 10 s: the killed-bridge test never rejoined).
        // A lease of 1 s, four keep-alives in it, ends it within a second.
        // (Over tls/ a dead peer's kernel resets the TCP connection.)
        if split.listen.iter().chain(&split.connect).any(|ep| ep.starts_with("quic/")) {
            cfg.insert_json5("transport/link/tx/lease", &QUIC_LEASE_MS.to_string()).map_err(z("lease"))?;
        }
        cfg.insert_json5("access_control", &keys::access_control(split.role, &split.link).to_string())
            .map_err(z("access control"))?;
    }
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    if !split.listen.is_empty() {
        cfg.insert_json5("listen/endpoints", &list(&split.listen)).map_err(z("listen endpoints"))?;
    }
    if !split.connect.is_empty() {
        cfg.insert_json5("connect/endpoints", &list(&split.connect)).map_err(z("connect endpoints"))?;
    }
    Ok(cfg)
}

/// How this host's link is secured, for `bridge.json`.
fn security(split: &Split) -> Result<teleop_record::hosts::LinkSecurity, BridgeError> {
    use teleop_record::hosts::LinkSecurity;
    match &split.keys {
        Some(dir) => {
            let f = keys::TlsFiles::check(
                dir,
                split.role,
                &split.link,
                (teleop_common::run_id::unix_now_ns() / 1_000_000_000) as i64,
            )
            .map_err(|e| BridgeError::Keys(e.to_string()))?;
            Ok(LinkSecurity::MutualTls { ca_sha256: f.ca_sha256, expires_unix_s: f.expires_unix_s })
        }
        None => Ok(LinkSecurity::Insecure),
    }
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

/// How a side ended, as the bridge's threads share it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum SideEnd {
    /// Still running.
    Running = 0,
    /// Ran to its end (DONE).
    Done = 1,
    /// Ended early (STOPPED).
    Stopped = 2,
}

/// A side's end as the threads share it: an [`SideEnd`] in an atomic.
#[derive(Debug, Default)]
struct AtomicSideEnd(AtomicU8);

impl AtomicSideEnd {
    fn load(&self) -> SideEnd {
        match self.0.load(Ordering::Acquire) {
            1 => SideEnd::Done,
            2 => SideEnd::Stopped,
            _ => SideEnd::Running,
        }
    }

    fn store(&self, end: SideEnd) {
        self.0.store(end as u8, Ordering::Release);
    }
}

/// What the threads share.
#[derive(Debug, Default)]
struct Shared {
    /// The master host's epoch (master clock, ns; 0: not yet).
    master_epoch_ns: AtomicU64,
    /// Slave host: its side and channel are READY and the clocks known.
    ready: AtomicBool,
    /// How this host's side ended.
    local_side: AtomicSideEnd,
    /// How the other side's stream ended.
    remote_side: AtomicSideEnd,
    /// Slave host: everything it will serve is written.
    files_ready: AtomicBool,
    /// Master host: it fetched the files.
    fetched: AtomicBool,
    /// Slave host: the master host asked for the files (list or a piece).
    fetching: AtomicBool,
    /// Slave host: the clocks' offset, once measured (for `ready`).
    clock: std::sync::Mutex<Option<ClockOffset>>,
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
    report.security = Some(security(&split)?);
    // A restarted bridge goes on counting from its last life's refusals.
    refusals::start_from(&report.refused.clone().unwrap_or_default());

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
        write_report(&mut report, &config.out)?;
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
        write_report(&mut report, &config.out)?;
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
    report.remote_completed = match shared.remote_side.load() {
        SideEnd::Done => Some(true),
        SideEnd::Stopped => Some(false),
        _ => None,
    };
    hand_over_logs(&session, &keys, role, &shared, &config.out, &mut report, stop)?;
    write_report(&mut report, &config.out)?;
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
                shared.local_side.store(if st.state == Status::DONE {
                    SideEnd::Done
                } else {
                    SideEnd::Stopped
                });
            }
            if ended && (p == Process::Channel || p.role() == Some(role)) && !local.contains(&p) {
                local.push(p);
            }
        }
        let remote_end = shared.remote_side.load();
        if remote_end != SideEnd::Running && !remote_told {
            // The channel closes the direction on the sender's DONE (after its
            // last sample, which the receiving callback published first).
            let state = if remote_end == SideEnd::Done { Status::DONE } else { Status::STOPPED };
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Zenoh's error stays the source of a `BridgeError::Zenoh`, and the
    /// chain the process logs names it once.
    #[test]
    fn a_zenoh_error_keeps_its_source_and_is_printed_once() {
        let e = z::<String>("opening the session")("no route to tcp/10.0.0.1:7447".into());
        let source = std::error::Error::source(&e).expect("a source");
        assert_eq!(source.to_string(), "no route to tcp/10.0.0.1:7447");
        assert_eq!(teleop_runtime::chain(&e), "zenoh: opening the session: no route to tcp/10.0.0.1:7447");
    }
}
