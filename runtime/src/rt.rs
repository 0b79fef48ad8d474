//! Real-time setup of a process, every part optional with a graceful fallback:
//! SCHED_FIFO priority, CPU affinity, `mlockall`, minimal timer slack, and a spin
//! window before each deadline. What could not be applied is warned about once
//! and the run goes on; what is actually in force is recorded in the log header
//! and so in the summary.
#![allow(unsafe_code)]

use std::fmt::Write;

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;

use crate::clock::{minimise_timer_slack, monotonic_ns, sleep_until_ns};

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
}

/// What is in force.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtInForce {
    /// SCHED_FIFO priority, if applied.
    pub fifo_priority: Option<i32>,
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
    /// One line per request that could not be applied.
    pub warnings: Vec<String>,
}

impl RtInForce {
    /// A one-line account, for logs and summaries.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = write!(
            s,
            "policy={} cpu={} mlock={} timer_slack={} spin_us={} stagger={}",
            self.fifo_priority.map_or_else(|| "SCHED_OTHER".to_string(), |p| format!("SCHED_FIFO:{p}")),
            self.cpu.map_or_else(|| "any".to_string(), |c| c.to_string()),
            self.mlocked,
            if self.timer_slack_min { "1ns" } else { "default" },
            self.spin_us,
            if self.stagger { "half-period" } else { "off" },
        );
        s
    }
}

/// Applies `req` to the calling process and thread.
pub fn apply(req: &RtRequest) -> RtInForce {
    let mut f = RtInForce {
        spin_us: req.spin_us,
        stagger: req.stagger,
        timer_slack_min: minimise_timer_slack(),
        ..RtInForce::default()
    };
    if !f.timer_slack_min {
        f.warnings.push("could not set the timer slack to 1 ns (PR_SET_TIMERSLACK)".into());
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
    for w in &f.warnings {
        tracing::warn!("{w}");
    }
    f
}

/// Puts the calling helper thread (a telemetry writer) back to SCHED_OTHER on
/// every CPU, whatever its loop thread was given. Threads inherit their
/// creator's policy and affinity: left at the loop's SCHED_FIFO priority a
/// writer's encode-and-flush would hold off the loop sharing its CPU (a FIFO
/// thread is not preempted by another of the same priority), and pinned beside
/// the loop it could not move to a free CPU. Under SCHED_OTHER without `--cpu`
/// this changes nothing.
pub fn demote_helper_thread() {
    let param = nix::libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `apply`: a valid sched_param, pid 0 = the calling thread.
    // Leaving SCHED_FIFO for SCHED_OTHER is always permitted.
    let _ = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_OTHER, &param) };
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
    fn the_spin_window_never_returns_early() {
        let start = monotonic_ns();
        for k in 1..=10 {
            let d = start + k * 300_000;
            wait_until(d, 100_000);
            assert!(monotonic_ns() >= d);
        }
    }
}
