//! A loop's counters over a run. They become the log's [`RunEnd`] once, when the
//! loop finishes, whichever loop it is.

use teleop_common::alloc_count::thread_allocations;
use teleop_common::telemetry::RunEnd;

use crate::clock::{monotonic_ns, process_cpu_ns};

/// What a loop counts while it runs.
#[derive(Debug, Clone, Copy)]
pub struct LoopCounters {
    /// The thread's allocation count when warm-up ended (`None` before).
    allocs_at_warmup: Option<u64>,
    /// Allocations inside transport calls after warm-up.
    pub transport_allocations: u64,
    /// Sides: deadlines missed (whole periods held).
    pub missed: u64,
    /// Sides: remote samples ignored as older than one already used.
    pub stale_dropped: u64,
    /// Samples the transport refused to publish or deliver.
    pub publish_failures: u64,
    /// A stop request ended the loop before its end.
    pub stopped_early: bool,
    started_ns: u64,
}

impl LoopCounters {
    /// Counters of a loop starting now.
    pub fn start() -> Self {
        Self {
            allocs_at_warmup: None,
            transport_allocations: 0,
            missed: 0,
            stale_dropped: 0,
            publish_failures: 0,
            stopped_early: false,
            started_ns: monotonic_ns(),
        }
    }

    /// Warm-up is over: allocations count from now on.
    pub fn end_warm_up(&mut self) {
        self.allocs_at_warmup = Some(thread_allocations());
    }

    /// Runs a transport call, counting the allocations it makes after warm-up
    /// apart (iceoryx2 0.10 allocates one small `Rc` per loaned sample).
    #[inline]
    pub fn transport<R>(&mut self, call: impl FnOnce() -> R) -> R {
        let before = thread_allocations();
        let r = call();
        if self.allocs_at_warmup.is_some() {
            self.transport_allocations += thread_allocations() - before;
        }
        r
    }

    /// The run's end: `count` ticks run (sides) or samples released (channel),
    /// `dropped_entries` telemetry entries the queue could not take.
    pub fn into_end(self, count: u64, dropped_entries: u64) -> RunEnd {
        RunEnd {
            count,
            missed: self.missed,
            dropped_entries,
            stopped_early: self.stopped_early,
            loop_allocations: self.allocs_at_warmup.map_or(0, |a| thread_allocations() - a),
            transport_allocations: self.transport_allocations,
            cpu_time_ns: process_cpu_ns(),
            wall_ns: monotonic_ns().saturating_sub(self.started_ns),
            stale_dropped: self.stale_dropped,
        }
    }
}
