//! Real-time setup of a process, every part optional with a graceful fallback:
//! SCHED_FIFO priority (or, under SCHED_OTHER, EEVDF's shortest slice), CPU
//! affinity, `mlockall`, minimal timer slack, a PM QoS bound on
//! `/dev/cpu_dma_latency`, and a spin window before each deadline. What could
//! not be applied is warned about once and the run goes on; what is actually in
//! force is recorded in the log header and so in the summary.
#![allow(unsafe_code)]

use std::fmt::Write as _;
use std::io::Write as _;
use std::sync::OnceLock;

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;

use crate::clock::{minimise_timer_slack, monotonic_ns, sleep_until_ns};

/// `--cpu-dma-latency`: a PM QoS bound in µs, or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DmaLatency {
    /// Leave power management alone.
    Off,
    /// Hold this bound (µs) for the life of the process.
    Us(u32),
}

impl DmaLatency {
    /// As an `Option` of µs.
    pub fn us(self) -> Option<u32> {
        match self {
            DmaLatency::Off => None,
            DmaLatency::Us(us) => Some(us),
        }
    }
}

impl std::str::FromStr for DmaLatency {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "off" => Ok(DmaLatency::Off),
            t => match t.parse::<u32>() {
                Ok(us) if us <= 1_000_000 => Ok(DmaLatency::Us(us)),
                _ => Err(format!(
                    "--cpu-dma-latency = {s:?}: allowed: a PM QoS bound from 0 to 1000000 µs, or off"
                )),
            },
        }
    }
}

impl std::fmt::Display for DmaLatency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DmaLatency::Off => f.write_str("off"),
            DmaLatency::Us(us) => write!(f, "{us}"),
        }
    }
}

/// The open `/dev/cpu_dma_latency`: the kernel keeps the request while it is
/// open, so it is held for the life of the process.
static CPU_DMA_LATENCY: OnceLock<(std::fs::File, u32)> = OnceLock::new();

/// Asks the kernel's PM QoS to keep every CPU's idle-state exit latency at or
/// under `us`: with 0 an idle CPU polls instead of halting (what cyclictest does
/// unless told otherwise; on a KVM guest a halt is a VM exit, and waking from it
/// costs tens of µs). Needs write access to `/dev/cpu_dma_latency` (root).
fn hold_cpu_dma_latency(us: u32) -> Result<u32, String> {
    if let Some((_, held)) = CPU_DMA_LATENCY.get() {
        return Ok(*held);
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("opening /dev/cpu_dma_latency: {e}"))?;
    f.write_all(&(us as i32).to_ne_bytes()).map_err(|e| format!("writing /dev/cpu_dma_latency: {e}"))?;
    let _ = CPU_DMA_LATENCY.set((f, us));
    Ok(us)
}

/// The slice (ns) a SCHED_OTHER loop asks EEVDF for: the shortest the kernel
/// accepts (Linux ≥ 6.12 clamps `sched_attr.sched_runtime` of a fair task to
/// 0.1-100 ms; its default is 0.7 ms × (1 + log₂ CPUs)). A task whose slice is
/// shorter than the running task's preempts it when it wakes (EEVDF's
/// `PREEMPT_SHORT`) instead of waiting out the other's slice: a loop waking at
/// its deadline no longer waits up to 1.4 ms behind a kernel thread or a helper
/// that happened to be running (MODEL §7 "Real time").
pub const FAIR_SLICE_NS: u64 = 100_000;

/// `struct sched_attr` (`SCHED_ATTR_SIZE_VER0`, 48 bytes) of `sched_setattr(2)`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
struct SchedAttr {
    size: u32,
    sched_policy: u32,
    sched_flags: u64,
    sched_nice: i32,
    sched_priority: u32,
    sched_runtime: u64,
    sched_deadline: u64,
    sched_period: u64,
}

/// The calling thread's `sched_attr`.
fn sched_getattr() -> std::io::Result<SchedAttr> {
    let mut attr = SchedAttr::default();
    let size = std::mem::size_of::<SchedAttr>() as u32;
    // SAFETY: `attr` is a valid, writable sched_attr of `size` bytes that outlives
    // the call; tid 0 is the calling thread; flags must be 0.
    let rc =
        unsafe { nix::libc::syscall(nix::libc::SYS_sched_getattr, 0, &mut attr as *mut SchedAttr, size, 0) };
    if rc == 0 { Ok(attr) } else { Err(std::io::Error::last_os_error()) }
}

/// Sets the calling SCHED_OTHER thread's slice (`0`: the kernel's default),
/// keeping its policy and nice value. Returns the slice asked for as the kernel
/// reports it in force: `None` when asking for the default, or on a kernel that
/// ignores `sched_runtime` for fair tasks (before 6.12), where nothing changed.
pub fn set_fair_slice(ns: u64) -> std::io::Result<Option<u64>> {
    let mut attr = sched_getattr()?;
    if attr.sched_policy != nix::libc::SCHED_OTHER as u32 {
        return Ok(None);
    }
    attr.size = std::mem::size_of::<SchedAttr>() as u32;
    attr.sched_flags = 0;
    attr.sched_runtime = ns;
    // SAFETY: `attr` is a valid, initialised sched_attr that outlives the call;
    // tid 0 is the calling thread; the call only reads it; flags must be 0.
    let rc = unsafe { nix::libc::syscall(nix::libc::SYS_sched_setattr, 0, &attr as *const SchedAttr, 0) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // Linux ≥ 6.12 reports a fair task's slice as its runtime (the default one
    // too); an older kernel reports 0.
    let now = sched_getattr()?.sched_runtime;
    Ok((ns != 0 && now == ns.clamp(100_000, 100_000_000)).then_some(now))
}

/// What was asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtRequest {
    /// SCHED_FIFO at this priority (1-99).
    pub fifo_priority: Option<i32>,
    /// Pin the process to this CPU.
    pub cpu: Option<usize>,
    /// Lock all current and future memory.
    pub mlock: bool,
    /// Spin this long before each deadline instead of sleeping through it (µs).
    pub spin_us: u64,
    /// The slave ticks half a period after the master.
    pub stagger: bool,
    /// The channel's release lead (µs; MODEL §7 "Real time").
    pub release_lead_us: u64,
    /// PM QoS bound on `/dev/cpu_dma_latency` (µs), if any.
    pub cpu_dma_latency_us: Option<u32>,
}

/// What is in force.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtInForce {
    /// SCHED_FIFO priority, if applied.
    pub fifo_priority: Option<i32>,
    /// Under SCHED_OTHER, the EEVDF slice in force (ns; [`FAIR_SLICE_NS`]), if
    /// the kernel took it.
    pub fair_slice_ns: Option<u64>,
    /// The CPU the process is pinned to, if applied.
    pub cpu: Option<usize>,
    /// Memory locked.
    pub mlocked: bool,
    /// Timer slack set to 1 ns.
    pub timer_slack_min: bool,
    /// Spin window (µs).
    pub spin_us: u64,
    /// The slave ticks half a period after the master.
    pub stagger: bool,
    /// The channel's release lead (µs).
    pub release_lead_us: u64,
    /// The PM QoS bound held (µs).
    pub cpu_dma_latency_us: Option<u32>,
    /// One line per request that could not be applied.
    pub warnings: Vec<String>,
}

impl RtInForce {
    /// A one-line account, for logs and summaries.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = write!(
            s,
            "policy={}{} cpu={} mlock={} timer_slack={} spin_us={} stagger={} release_lead_us={} cpu_dma_latency={}",
            self.fifo_priority.map_or_else(|| "SCHED_OTHER".to_string(), |p| format!("SCHED_FIFO:{p}")),
            self.fair_slice_ns.map_or_else(String::new, |ns| format!(" slice={}us", ns / 1000)),
            self.cpu.map_or_else(|| "any".to_string(), |c| c.to_string()),
            self.mlocked,
            if self.timer_slack_min { "1ns" } else { "default" },
            self.spin_us,
            if self.stagger { "half-period" } else { "off" },
            self.release_lead_us,
            self.cpu_dma_latency_us.map_or_else(|| "off".to_string(), |us| format!("{us}us")),
        );
        s
    }
}

/// Applies `req` to the calling process and thread.
pub fn apply(req: &RtRequest) -> RtInForce {
    let mut f = RtInForce {
        spin_us: req.spin_us,
        stagger: req.stagger,
        release_lead_us: req.release_lead_us,
        timer_slack_min: minimise_timer_slack(),
        ..RtInForce::default()
    };
    if !f.timer_slack_min {
        f.warnings.push("could not set the timer slack to 1 ns (PR_SET_TIMERSLACK)".into());
    }
    if let Some(us) = req.cpu_dma_latency_us {
        match hold_cpu_dma_latency(us) {
            Ok(held) => f.cpu_dma_latency_us = Some(held),
            Err(e) => f.warnings.push(format!(
                "--cpu-dma-latency {us}: not applied ({e}); idle CPUs may sleep deeply (needs root)"
            )),
        }
    }
    if let Some(cpu) = req.cpu {
        let mut set = CpuSet::new();
        match set.set(cpu).and_then(|()| sched_setaffinity(Pid::from_raw(0), &set)) {
            Ok(()) => f.cpu = Some(cpu),
            Err(e) => f.warnings.push(format!("--cpu {cpu}: not applied ({e})")),
        }
    }
    if req.mlock {
        match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => f.mlocked = true,
            Err(e) => f
                .warnings
                .push(format!("--mlock: not applied ({e}); raise RLIMIT_MEMLOCK or run with CAP_IPC_LOCK")),
        }
    }
    if let Some(p) = req.fifo_priority {
        let param = nix::libc::sched_param { sched_priority: p };
        // SAFETY: `param` is a valid, initialised sched_param that outlives the
        // call; pid 0 is the calling thread; the call only reads it.
        let rc = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_FIFO, &param) };
        if rc == 0 {
            f.fifo_priority = Some(p);
        } else {
            let e = std::io::Error::last_os_error();
            f.warnings.push(format!(
                "--rt-priority {p}: SCHED_FIFO not permitted ({e}); running SCHED_OTHER (needs CAP_SYS_NICE or an rtprio limit)"
            ));
        }
    }
    if f.fifo_priority.is_none() {
        // Best effort: an older kernel keeps its default slice, and says so by
        // reporting none.
        f.fair_slice_ns = set_fair_slice(FAIR_SLICE_NS).ok().flatten();
    }
    for w in &f.warnings {
        tracing::warn!("{w}");
    }
    f
}

/// True if this process may run a thread at SCHED_FIFO priority `priority`:
/// tried on a short-lived thread of its own, so the caller's policy is untouched.
pub fn fifo_permitted(priority: i32) -> bool {
    std::thread::spawn(move || {
        let param = nix::libc::sched_param { sched_priority: priority };
        // SAFETY: `param` is a valid, initialised sched_param that outlives the
        // call; pid 0 is this short-lived thread; the call only reads it.
        unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_FIFO, &param) == 0 }
    })
    .join()
    .unwrap_or(false)
}

/// Puts the calling helper thread (a telemetry writer) back to SCHED_OTHER on
/// every CPU, whatever its loop thread was given. Threads inherit their
/// creator's policy and affinity: left at the loop's SCHED_FIFO priority a
/// writer's encode-and-flush would hold off the loop sharing its CPU (a FIFO
/// thread is not preempted by another of the same priority), and pinned beside
/// the loop it could not move to a free CPU. Under SCHED_OTHER it gets the
/// kernel's default slice back, so that the loop's shorter one preempts it.
pub fn demote_helper_thread() {
    let param = nix::libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `apply`: a valid sched_param, pid 0 = the calling thread.
    // Leaving SCHED_FIFO for SCHED_OTHER is always permitted.
    let _ = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_OTHER, &param) };
    let _ = set_fair_slice(0);
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut set = CpuSet::new();
    for cpu in 0..n.min(CpuSet::count()) {
        let _ = set.set(cpu);
    }
    // Within a cpuset the kernel keeps the allowed part; nothing to do on error.
    let _ = sched_setaffinity(Pid::from_raw(0), &set);
}

/// Waits for the absolute deadline: sleeps until `spin_ns` before it, then
/// spins. With `spin_ns = 0` this is a plain absolute sleep.
#[inline]
pub fn wait_until(deadline_ns: u64, spin_ns: u64) {
    if spin_ns == 0 {
        sleep_until_ns(deadline_ns);
        return;
    }
    sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
    while monotonic_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_priority_is_reported_not_fatal() {
        // Priority 100 is out of range everywhere: it must fail gracefully.
        let f = apply(&RtRequest { fifo_priority: Some(100), ..RtRequest::default() });
        assert_eq!(f.fifo_priority, None);
        assert!(f.warnings.iter().any(|w| w.contains("--rt-priority 100")), "{:?}", f.warnings);
        assert!(f.describe().contains("SCHED_OTHER"));
    }

    #[test]
    fn the_pm_qos_bound_parses_and_is_held_or_refused_with_a_reason() {
        assert_eq!("0".parse::<DmaLatency>(), Ok(DmaLatency::Us(0)));
        assert_eq!("off".parse::<DmaLatency>(), Ok(DmaLatency::Off));
        let e = "-3".parse::<DmaLatency>().expect_err("negative");
        assert!(e.contains("--cpu-dma-latency = \"-3\"") && e.contains("or off"), "{e}");
        let f = apply(&RtRequest { cpu_dma_latency_us: Some(0), ..RtRequest::default() });
        match f.cpu_dma_latency_us {
            Some(0) => assert!(f.describe().contains("cpu_dma_latency=0us")),
            None => {
                assert!(f.warnings.iter().any(|w| w.contains("/dev/cpu_dma_latency")), "{:?}", f.warnings)
            }
            Some(other) => panic!("held {other}"),
        }
        let off = apply(&RtRequest::default());
        assert!(off.describe().contains("cpu_dma_latency=off"));
    }

    /// `se.slice` of the calling thread, from `/proc/thread-self/sched`.
    fn slice_in_proc() -> Option<u64> {
        let text = std::fs::read_to_string("/proc/thread-self/sched").ok()?;
        let line = text.lines().find(|l| l.starts_with("se.slice"))?;
        line.split(':').nth(1)?.trim().parse().ok()
    }

    #[test]
    fn a_sched_other_loop_gets_the_short_slice_and_a_helper_gives_it_back() {
        std::thread::spawn(|| {
            let default = slice_in_proc();
            match set_fair_slice(FAIR_SLICE_NS).expect("sched_setattr") {
                Some(ns) => {
                    assert_eq!(ns, FAIR_SLICE_NS);
                    if let Some(now) = slice_in_proc() {
                        assert_eq!(now, FAIR_SLICE_NS, "the scheduler's own account");
                    }
                    demote_helper_thread();
                    assert_eq!(slice_in_proc(), default, "the default slice is back");
                    if let Some(d) = default {
                        assert_eq!(sched_getattr().expect("getattr").sched_runtime, d);
                    }
                }
                // A kernel before 6.12: nothing changed, and it says so.
                None => assert_eq!(slice_in_proc(), default),
            }
            let f = apply(&RtRequest::default());
            match f.fair_slice_ns {
                Some(ns) => {
                    assert!(f.describe().contains(&format!("policy=SCHED_OTHER slice={}us", ns / 1000)))
                }
                None => assert!(f.describe().contains("policy=SCHED_OTHER cpu=")),
            }
        })
        .join()
        .expect("thread");
    }

    #[test]
    fn the_spin_window_never_returns_early() {
        let start = monotonic_ns();
        for k in 1..=10 {
            let d = start + k * 300_000;
            wait_until(d, 100_000);
            assert!(monotonic_ns() >= d);
        }
    }
}
