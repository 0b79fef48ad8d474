//! A run's plan, built once from the command line (ripgrep's `LowArgs →
//! HiArgs`): the scenario loaded with every override applied, the runtime
//! settings checked, this host's part of a run across two hosts. The
//! supervisor (`supervise::execute`), the soak and the hosts path take
//! a plan, never clap's structs.

use std::path::PathBuf;

use anyhow::{Result, anyhow, bail};
use teleop_common::scenario::{Overrides, Scenario};
use teleop_common::vocab::ClockMode;
use teleop_runtime::args::{RtArgs, Split};
use teleop_runtime::wire::check_instance;

use crate::cli::{RunArgs, SplitArgs};

/// The highest tick rate the runtime accepts (Hz).
pub const MAX_RUNTIME_RATE_HZ: f64 = 10_000.0;

/// What a run was asked for, checked.
#[derive(Debug, Clone)]
pub struct RunPlan {
    /// The scenario, loaded with [`Self::overrides`].
    pub scenario: Scenario,
    /// The scenario file as given (`None`: the paper's).
    pub scenario_path: Option<PathBuf>,
    /// The command line's changes to the scenario.
    pub overrides: Overrides,
    /// The iceoryx2 instance.
    pub instance: String,
    /// `--out` (`None`: a fresh directory under `runs/`).
    pub out: Option<PathBuf>,
    /// `--force`: write into a directory that is not empty.
    pub force: bool,
    /// The clock.
    pub clock: ClockMode,
    /// The real-time settings handed to the processes.
    pub rt: RtArgs,
    /// This host's part of a run across two hosts (`None`: a same-host run).
    pub split: Option<Split>,
    /// A soak (timing-only logs, no CSVs).
    pub soak: bool,
    /// Figures and `report.html` after the run.
    pub pages: bool,
    /// `recording.mcap` after the run.
    pub mcap: bool,
    /// No live status line.
    pub quiet: bool,
}

/// What both `teleop run` and `teleop soak` give a plan.
#[derive(Debug, Clone)]
pub struct PlanRequest<'a> {
    /// The scenario file as given.
    pub scenario_path: Option<PathBuf>,
    /// Every change to the scenario (the soak's duration and rate among them).
    pub overrides: Overrides,
    /// The iceoryx2 instance.
    pub instance: &'a str,
    /// `--out`.
    pub out: Option<PathBuf>,
    /// `--force`.
    pub force: bool,
    /// The clock.
    pub clock: ClockMode,
    /// The real-time flags.
    pub rt: &'a RtArgs,
    /// The flags of a run across two hosts.
    pub split: &'a SplitArgs,
    /// Figures and pages.
    pub pages: bool,
    /// MCAP.
    pub mcap: bool,
    /// No live status.
    pub quiet: bool,
}

impl RunPlan {
    /// The plan of `teleop run ARGS`.
    pub fn of_run(args: &RunArgs) -> Result<Self> {
        Self::new(PlanRequest {
            scenario_path: args.scenario.scenario.clone(),
            overrides: args.overrides(),
            instance: &args.instance,
            out: args.out.clone(),
            force: args.force,
            clock: args.clock,
            rt: &args.rt,
            split: &args.split,
            pages: !args.no_plots,
            mcap: args.mcap,
            quiet: args.quiet,
        })
    }

    /// Checks a request in the order the launcher always has (the instance's
    /// name, the scenario, the runtime flags, the channel's queues, the hosts'
    /// flags), so that the first problem is the one named.
    pub fn new(req: PlanRequest<'_>) -> Result<Self> {
        check_instance(req.instance).map_err(|e| anyhow!(e))?;
        let scenario = req.overrides.load(req.scenario_path.as_deref())?;
        check_runtime_args(req.rt, &scenario)?;
        // The channel's queues hold what any profile of the run can have in
        // flight; one that would be too large is refused before anything starts.
        for d in teleop_common::vocab::Direction::ALL {
            teleop_channel::queue_capacity(&scenario, d).map_err(anyhow::Error::msg)?;
        }
        let soak = req.overrides.soak_s.is_some();
        let split = split_of(req.split, req.instance, req.clock, soak, scenario.duration_s)?;
        Ok(Self {
            scenario,
            scenario_path: req.scenario_path,
            overrides: req.overrides,
            instance: req.instance.to_string(),
            out: req.out,
            force: req.force,
            clock: req.clock,
            rt: req.rt.clone(),
            split,
            soak,
            pages: req.pages,
            mcap: req.mcap,
            quiet: req.quiet,
        })
    }

    /// The scenario file, absolute (as `process.json` records it).
    pub fn scenario_file(&self) -> Option<PathBuf> {
        self.scenario_path.as_deref().map(|p| std::fs::canonicalize(p).unwrap_or(p.into()))
    }
}

/// Refuses real-time flags and rates the runtime cannot honour, before anything
/// starts.
fn check_runtime_args(rt: &RtArgs, sc: &Scenario) -> Result<()> {
    if let Some(p) = rt.rt_priority
        && !(1..=99).contains(&p)
    {
        bail!("--rt-priority = {p}: allowed: a SCHED_FIFO priority from 1 to 99");
    }
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    if !matches!(rt.cpu.len(), 0 | 1 | 3) || rt.cpu.iter().any(|c| *c >= ncpu) {
        bail!(
            "--cpu = {}: allowed: one CPU (all three processes on it) or three (master,slave,channel), each \
             from 0 to {}",
            rt.cpu.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(","),
            ncpu - 1
        );
    }
    // The same bound as `[realtime] spin_us` in a scenario.
    if let Some(s) = rt.spin_us
        && s > teleop_common::scenario::limits::MAX_SPIN_US
    {
        bail!(
            "--spin-us = {s}: allowed: a spin window from 0 to {} µs",
            teleop_common::scenario::limits::MAX_SPIN_US
        );
    }
    // The receiver holds what comes early in a fixed number of slots: the lead
    // is bounded in periods at the run's rate (the scenario's, or --rate's).
    let (lead_us, what) = match (rt.release_lead_us, sc.realtime.release_lead_us) {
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

/// This host's part of a run across two hosts, checked (`None`: a same-host
/// run). Mutual TLS unless `--insecure`: the keys are checked here, before
/// anything starts, each problem naming its file.
fn split_of(
    a: &SplitArgs,
    instance: &str,
    clock: ClockMode,
    soak: bool,
    duration_s: f64,
) -> Result<Option<Split>> {
    let Some(role) = a.role else { return Ok(None) };
    let scheme = if a.insecure { "tcp" } else { "tls" };
    if a.listen.is_empty() && a.connect.is_empty() {
        bail!(
            "--role {}: allowed with --listen ENDPOINT (e.g. {scheme}/0.0.0.0:7447) or --connect ENDPOINT (e.g. {scheme}/10.0.0.1:7447), or both",
            role.name()
        );
    }
    if a.keys.is_none() && !a.insecure {
        bail!(
            "--role {}: allowed with --keys DIR (the link's keys for mutual TLS: `teleop keys init DIR --link LINK`), or --insecure for plain TCP with no authentication",
            role.name()
        );
    }
    check_endpoints(a, scheme)?;
    if clock != ClockMode::Realtime {
        bail!(
            "--clock = {}: allowed across hosts: realtime (the virtual clock is one host's lockstep)",
            clock.name()
        );
    }
    if soak {
        bail!("--role: a soak runs on one host (teleop soak has no --role)");
    }
    if !(a.wait_s.is_finite() && a.wait_s > 0.0 && a.wait_s <= 3600.0) {
        bail!("--wait-s = {}: allowed: more than 0 and at most 3600 s", a.wait_s);
    }
    let link = a.link.clone().unwrap_or_else(|| instance.to_string());
    check_instance(&link).map_err(|e| anyhow!("--link: {}", e.replace("instance", "link")))?;
    let keys =
        a.keys.as_deref().map(|dir| checked_keys(dir, role, &link, a.wait_s + duration_s)).transpose()?;
    if let Some(f) = &a.zenoh_config
        && !f.is_file()
    {
        bail!("--zenoh-config = {}: no such file (allowed: a Zenoh JSON5 configuration file)", f.display());
    }
    Ok(Some(Split {
        role,
        link,
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        zenoh_config: a.zenoh_config.as_deref().map(|p| std::fs::canonicalize(p).unwrap_or(p.into())),
        keys,
        insecure: a.insecure,
        clocks: a.clocks,
        wait_s: a.wait_s,
    }))
}

/// Each `--listen` and `--connect` endpoint is of `scheme`: `tcp` with
/// `--insecure`; with keys `tls` (mutual TLS 1.3 over TCP) or `quic` (the
/// same over QUIC).
fn check_endpoints(a: &SplitArgs, scheme: &str) -> Result<()> {
    for (flag, eps) in [("--listen", &a.listen), ("--connect", &a.connect)] {
        for ep in eps.iter() {
            let proto = ep.split_once('/').filter(|(_, addr)| addr.contains(':')).map(|(p, _)| p);
            match proto {
                Some(p) if p == scheme || (scheme == "tls" && p == "quic") => {}
                Some("tcp") => bail!(
                    "{flag} = {ep:?}: plain TCP has no authentication: allowed: tls/HOST:PORT or quic/HOST:PORT (mutual TLS) with --keys DIR, or tcp/HOST:PORT with --insecure"
                ),
                Some("tls" | "quic") => bail!(
                    "{flag} = {ep:?}: allowed with --insecure: a Zenoh TCP endpoint tcp/HOST:PORT (e.g. tcp/0.0.0.0:7447)"
                ),
                _ => bail!(
                    "{flag} = {ep:?}: allowed: {}",
                    if a.insecure {
                        "a Zenoh TCP endpoint tcp/HOST:PORT (e.g. tcp/0.0.0.0:7447)"
                    } else {
                        "a Zenoh mutual-TLS endpoint tls/HOST:PORT (over TCP, e.g. tls/0.0.0.0:7447) or quic/HOST:PORT (over QUIC)"
                    }
                ),
            }
        }
    }
    Ok(())
}

/// `--keys DIR` checked for `role` of `link` (each problem naming its file),
/// and valid for `run_s` more seconds; its canonical path.
fn checked_keys(
    dir: &std::path::Path,
    role: teleop_common::control::Role,
    link: &str,
    run_s: f64,
) -> Result<PathBuf> {
    let now = (teleop_common::run_id::unix_now_ns() / 1_000_000_000) as i64;
    let files =
        teleop_bridge::keys::TlsFiles::check(dir, role, link, now).map_err(|e| anyhow!("--keys: {e}"))?;
    // Certificates that outlast the run: the link never runs on an
    // expired one.
    let end = now + run_s.ceil() as i64 + 60;
    if files.expires_unix_s < end {
        bail!(
            "--keys: {}: expires on {}, before this run can end: allowed: keys valid to its end (`teleop keys init DIR --link {link} --force`)",
            files.cert.display(),
            teleop_bridge::keys::utc(files.expires_unix_s)
        );
    }
    Ok(std::fs::canonicalize(dir).unwrap_or(dir.to_path_buf()))
}
