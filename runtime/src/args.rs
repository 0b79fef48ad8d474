//! The command line every runtime process takes (the launcher builds it).

use std::path::PathBuf;

use clap::{Args, ValueEnum};

/// How ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockMode {
    /// CLOCK_MONOTONIC, absolute deadlines `epoch + k · period`.
    Realtime,
    /// Lockstep: each tick runs when the channel grants it, as fast as possible;
    /// bit-identical to `teleop sim`.
    Virtual,
}

impl ClockMode {
    /// `realtime` or `virtual`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Virtual => "virtual",
        }
    }
}

/// Arguments of `teleop process <master|slave|channel>`.
#[derive(Debug, Clone, Args)]
pub struct ProcessArgs {
    /// The run instance (service names and shared-memory prefix).
    #[arg(long)]
    pub instance: String,
    /// Directory for this process's telemetry log.
    #[arg(long)]
    pub out: PathBuf,
    /// Scenario file; the paper's when left out.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Controller on both sides (overrides the scenario).
    #[arg(long)]
    pub controller: Option<String>,
    /// T_m override (s).
    #[arg(long, allow_negative_numbers = true)]
    pub tm: Option<f64>,
    /// T_s override (s).
    #[arg(long, allow_negative_numbers = true)]
    pub ts: Option<f64>,
    /// Tick pacing.
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: ClockMode,
    /// Delay profile on both directions (library name or file).
    #[arg(long)]
    pub profile: Option<String>,
    /// SCHED_FIFO priority (1-99), overriding the scenario's `[realtime]`.
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// CPU for this process.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// mlockall.
    #[arg(long)]
    pub mlock: bool,
    /// Spin window before each deadline (µs).
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// The slave ticks half a period after the master.
    #[arg(long)]
    pub stagger: bool,
    /// PM QoS bound on /dev/cpu_dma_latency (µs) or `off`, overriding the
    /// scenario.
    #[arg(long)]
    pub cpu_dma_latency: Option<crate::rt::DmaLatency>,
    /// Soak: run this long (s), the human's push repeating, and log timing only.
    #[arg(long)]
    pub soak_s: Option<f64>,
    /// Tick rate override (Hz).
    #[arg(long)]
    pub rate: Option<f64>,
}

impl ProcessArgs {
    /// The real-time setup for process `index` (0 master, 1 slave, 2 channel):
    /// the scenario's `[realtime]` with the command line on top.
    pub fn rt_request(&self, sc: &teleop_common::scenario::Scenario, index: usize) -> crate::rt::RtRequest {
        crate::rt::RtRequest {
            fifo_priority: self.rt_priority.or(sc.realtime.rt_priority),
            cpu: self.cpu.or_else(|| sc.realtime.cpu_of(index)),
            mlock: self.mlock || sc.realtime.mlock,
            spin_us: self.spin_us.unwrap_or(sc.realtime.spin_us),
            stagger: self.stagger || sc.realtime.stagger,
            cpu_dma_latency_us: self.cpu_dma_latency.map_or(sc.realtime.cpu_dma_latency_us, |d| d.us()),
        }
    }

    /// The scenario these arguments name, with every override applied.
    pub fn scenario(&self) -> Result<teleop_common::scenario::Scenario, crate::RuntimeError> {
        let mut sc = teleop_common::scenario::Scenario::load(self.scenario.as_deref(), self.tm, self.ts)?;
        if let Some(p) = &self.profile {
            sc = sc.with_profile(p)?;
        }
        if let Some(r) = self.rate {
            if !(r.is_finite() && r > 0.0) {
                return Err(crate::RuntimeError::Usage(format!("--rate = {r}: allowed: a rate > 0 Hz")));
            }
            sc.timing.rate_hz = r;
        }
        if let Some(d) = self.soak_s {
            sc = sc.for_soak(d);
        }
        if let Some(k) = &self.controller {
            let kind = k.parse().map_err(crate::RuntimeError::Usage)?;
            sc = sc.with_controller(kind);
        }
        Ok(sc)
    }
}
