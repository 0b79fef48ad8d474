//! What a runtime process is told: one typed value, built by the launcher from
//! its command line and handed to every process it starts as a file in the run
//! directory (`process.json`), so each flag is declared once ([`RtArgs`] here,
//! the scenario overrides in `teleop_common::scenario::Overrides`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::scenario::{Overrides, Scenario, cpu_of};
use teleop_common::vocab::{ClockMode, Direction, Process};

use crate::RuntimeError;
use crate::rt::{DmaLatency, RtRequest};

/// The file in a run directory that holds the [`ProcessConfig`].
pub const CONFIG_FILE: &str = "process.json";

/// Real-time flags of `teleop run` and `teleop soak` (each also settable in a
/// scenario's `[realtime]`, which they override). Each falls back with one
/// warning where not permitted.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args, Serialize, Deserialize)]
pub struct RtArgs {
    /// SCHED_FIFO priority 1-99 for every loop.
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// CPU affinity: one CPU for all three, or master,slave,channel.
    #[arg(long, value_delimiter = ',')]
    pub cpu: Vec<usize>,
    /// Lock all memory (mlockall).
    #[arg(long)]
    pub mlock: bool,
    /// Spin this many µs before each deadline instead of sleeping through it.
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// The slave ticks half a period after the master, so that the two sides do
    /// not wake at the same instants; every sample then reaches its receiver
    /// exactly the delay plus half a period after it was sent, instead of
    /// exactly the delay (no longer the experiment `teleop sim` defines).
    #[arg(long)]
    pub stagger: bool,
    /// How early the channel hands each sample over before its due tick (µs);
    /// the receiver holds it until that tick, so the delay is exact and a late
    /// channel wake-up does not make it a period late. 0 releases at the due
    /// instant. Default: the scenario's `[realtime] release_lead_us`, else one
    /// and a half periods (1500 at 1 kHz), so that releases fall between ticks.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub release_lead_us: Option<u64>,
    /// PM QoS bound each process holds on /dev/cpu_dma_latency (µs), or `off`.
    /// The default is the scenario's (0: idle CPUs poll instead of sleeping,
    /// what cyclictest does too); needs root, else one warning.
    #[arg(long)]
    pub cpu_dma_latency: Option<DmaLatency>,
}

impl RtArgs {
    /// The real-time setup of `process`: the scenario's `[realtime]` with these
    /// flags on top.
    pub fn request(&self, sc: &Scenario, process: Process) -> RtRequest {
        RtRequest {
            fifo_priority: self.rt_priority.or(sc.realtime.rt_priority),
            cpu: cpu_of(&self.cpu, process).or_else(|| sc.realtime.cpu_of(process)),
            mlock: self.mlock || sc.realtime.mlock,
            spin_us: self.spin_us.unwrap_or(sc.realtime.spin_us),
            stagger: self.stagger || sc.realtime.stagger,
            release_lead_us: self
                .release_lead_us
                .or(sc.realtime.release_lead_us)
                .unwrap_or_else(|| teleop_common::scenario::default_release_lead_us(sc.timing.rate_hz)),
            cpu_dma_latency_us: self.cpu_dma_latency.map_or(sc.realtime.cpu_dma_latency_us, DmaLatency::us),
        }
    }
}

/// Everything a runtime process needs to know about its run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessConfig {
    /// The run this process belongs to (`teleop_common::run_id`): written into
    /// its log's header. Empty in a `process.json` written before run ids.
    #[serde(default)]
    pub run_id: String,
    /// The run instance (service names and shared-memory prefix).
    pub instance: String,
    /// The run directory (each process writes its telemetry log there).
    pub out: PathBuf,
    /// Scenario file (absolute); the paper's when `None`.
    pub scenario: Option<PathBuf>,
    /// SHA-256 of the scenario file's text at the launch; the launcher keeps
    /// a copy of it as `scenario.toml` in the run directory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_sha256: Option<String>,
    /// The command line's changes to the scenario.
    pub overrides: Overrides,
    /// Tick pacing.
    pub clock: ClockMode,
    /// Real-time flags.
    pub rt: RtArgs,
    /// Set only for a process the launcher restarted (`on_fault = "hold"`): it
    /// joins the running run instead of waiting for START.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejoin: Option<Rejoin>,
    /// Set on each host of a run across two hosts (`teleop run --role`): this
    /// host's side, and how its bridge reaches the other host.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<Split>,
}

/// One host's part of a run across two hosts: it runs its own side, a channel
/// for the direction it receives, and a bridge to the other host over Zenoh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Split {
    /// The side this host runs.
    pub role: Role,
    /// The name both hosts share: every Zenoh key is `teleop/<link>/…`.
    pub link: String,
    /// Zenoh endpoints this host listens on (e.g. `tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Zenoh endpoints this host connects to (e.g. `tcp/10.0.0.1:7447`).
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from; the endpoints above
    /// are set on top of it.
    pub zenoh_config: Option<PathBuf>,
    /// The link's keys (`teleop keys init`): the bridges run mutual TLS with
    /// this host's role's certificate (`None` only with `insecure`).
    #[serde(default)]
    pub keys: Option<PathBuf>,
    /// Plain TCP, no authentication (`--insecure`).
    #[serde(default)]
    pub insecure: bool,
    /// How the two hosts' clocks are related.
    pub clocks: ClockSync,
    /// How long to wait for the other host (s).
    pub wait_s: f64,
}

impl Split {
    /// The direction this host receives (and its channel delays).
    pub fn incoming(&self) -> Direction {
        Direction::to_receiver(self.role)
    }

    /// The direction this host sends (its bridge carries it away as it is).
    pub fn outgoing(&self) -> Direction {
        Direction::from_sender(self.role)
    }
}

/// How the clocks of two hosts are related (MODEL §2's delays need one time
/// base: each sample's send time in the receiver's clock).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ClockSync {
    /// Estimate the offset of the two CLOCK_MONOTONICs NTP-style over Zenoh
    /// (four timestamps, repeated, the round trip with the least delay kept).
    #[default]
    Estimate,
    /// The hosts' CLOCK_REALTIMEs are synchronised (PTP, chrony): the offset
    /// of the monotonic clocks follows from each host's realtime minus
    /// monotonic, exchanged once.
    Trust,
}

impl ClockSync {
    /// `"estimate"` or `"trust"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Estimate => "estimate",
            Self::Trust => "trust",
        }
    }
}

/// How a restarted process joins a run that is going on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejoin {
    /// Restarts of this process so far (1 for the first); its log is
    /// `<process>.r<count>.tlog`.
    pub count: u32,
    /// The run's tick 0 (ns, CLOCK_MONOTONIC).
    pub epoch_ns: u64,
}

/// The log file of `process` in a run directory: `<process>.tlog`, and
/// `<process>.r<n>.tlog` for its `n`-th restart.
pub fn log_name(process: Process, restart: u32) -> String {
    match restart {
        0 => format!("{}.tlog", process.name()),
        n => format!("{}.r{n}.tlog", process.name()),
    }
}

impl ProcessConfig {
    /// How long a process waits for START after its READY: longer on a host
    /// of a run across two hosts, which waits for the other host too.
    pub fn start_timeout(&self) -> std::time::Duration {
        crate::control::START_TIMEOUT
            + self
                .split
                .as_ref()
                .map_or(std::time::Duration::ZERO, |s| std::time::Duration::from_secs_f64(s.wait_s))
    }

    /// The scenario, with every override applied exactly as the launcher did.
    pub fn scenario(&self) -> Result<Scenario, RuntimeError> {
        Ok(self.overrides.load(self.scenario.as_deref())?)
    }

    /// Writes the configuration to `dir/process.json`; returns the path.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, RuntimeError> {
        let path = dir.join(CONFIG_FILE);
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| RuntimeError::Config { path: path.clone(), message: e.to_string() })?;
        std::fs::write(&path, text + "\n")
            .map_err(|source| RuntimeError::Io { what: format!("writing {}", path.display()), source })?;
        Ok(path)
    }

    /// Reads a configuration written by [`ProcessConfig::write`].
    pub fn read(path: &Path) -> Result<Self, RuntimeError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| RuntimeError::Io { what: format!("reading {}", path.display()), source })?;
        serde_json::from_str(&text)
            .map_err(|e| RuntimeError::Config { path: path.to_path_buf(), message: e.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_configuration_reads_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let c = ProcessConfig {
            run_id: "20261216T163512Z-3f9a1c2b".into(),
            instance: "x".into(),
            out: dir.path().into(),
            scenario: None,
            scenario_sha256: None,
            overrides: Overrides { tm_s: Some(0.25), profile: Some("lan".into()), ..Overrides::default() },
            clock: ClockMode::Virtual,
            rt: RtArgs { cpu: vec![0, 1, 1], cpu_dma_latency: Some(DmaLatency::Off), ..RtArgs::default() },
            rejoin: Some(Rejoin { count: 2, epoch_ns: 123 }),
            split: Some(Split {
                role: Role::Slave,
                link: "lab".into(),
                listen: vec![],
                connect: vec!["quic/10.0.0.1:7447".into()],
                zenoh_config: None,
                keys: Some("/etc/teleop/lab".into()),
                insecure: false,
                clocks: ClockSync::Estimate,
                wait_s: 60.0,
            }),
        };
        let path = c.write(dir.path()).unwrap();
        assert_eq!(ProcessConfig::read(&path).unwrap(), c);
    }

    #[test]
    fn each_process_gets_its_own_cpu_and_the_flags_override_the_scenario() {
        let mut sc = Scenario::paper();
        sc.realtime.cpu = vec![1];
        sc.realtime.spin_us = 7;
        let rt = RtArgs { cpu: vec![0, 1, 0], ..RtArgs::default() };
        assert_eq!(rt.request(&sc, Process::Slave).cpu, Some(1));
        assert_eq!(rt.request(&sc, Process::Channel).cpu, Some(0));
        assert_eq!(RtArgs::default().request(&sc, Process::Channel).cpu, Some(1));
        assert_eq!(rt.request(&sc, Process::Master).spin_us, 7);
    }
}
