//! `teleop soak --baseline`: cyclictest (Debian rt-tests) with the same period,
//! policy, priority, affinity and memory locking for the same duration, run after
//! the soak on the same machine, and Teleop's wake-latency percentiles as ratios
//! to it.
//!
//! cyclictest runs one thread per Teleop loop (`-t3`), all waking at the same
//! instants (`-d0`): the like-for-like of master, slave and channel sharing the
//! machine's cores, which is the limit the three loops are held to.

use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::cli::RtArgs;

/// Threads cyclictest runs: one per Teleop loop (master, slave, channel).
pub const THREADS: usize = 3;

/// cyclictest's latency percentiles (µs), over all its threads.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CyclictestResult {
    /// The command line that ran.
    pub command: String,
    /// Samples in the histogram.
    pub count: u64,
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// 99.9th percentile (µs).
    pub p999: f64,
    /// Largest (µs).
    pub max: f64,
    /// The histogram's non-empty rows, `[µs, samples]` summed over threads.
    #[serde(default)]
    pub histogram_us: Vec<(u64, u64)>,
    /// Samples beyond the histogram's range (`-h20000`: ≥ 20 ms).
    #[serde(default)]
    pub overflows: u64,
    /// Wake-ups a whole period or more late: what Teleop counts as a missed
    /// deadline (set by [`run`], which knows the period).
    #[serde(default)]
    pub late_by_a_period: u64,
    /// The same per million wake-ups.
    #[serde(default)]
    pub late_by_a_period_per_million: f64,
}

/// Parses cyclictest's `-h` output: `#`-comment lines (with `# Max Latencies:`
/// and `# Histogram Overflows:`) and rows of `<µs> <count per thread…>`.
/// Overflows count as samples at the largest latency.
pub fn parse_histogram(text: &str, command: &str) -> Option<CyclictestResult> {
    let mut rows: Vec<(u64, u64)> = Vec::new();
    let mut max = None;
    let mut overflows = 0;
    let sum = |v: &str| v.split_whitespace().filter_map(|x| x.parse::<u64>().ok()).sum::<u64>();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix('#') {
            let rest = rest.trim();
            if let Some(v) = rest.strip_prefix("Max Latencies:") {
                max = v.split_whitespace().filter_map(|x| x.parse::<u64>().ok()).max();
            } else if let Some(v) = rest.strip_prefix("Histogram Overflows:") {
                overflows = sum(v);
            }
            continue;
        }
        let mut parts = line.split_whitespace();
        let Some(Ok(us)) = parts.next().map(str::parse::<u64>) else { continue };
        let n: u64 = parts.filter_map(|x| x.parse::<u64>().ok()).sum();
        if n > 0 {
            rows.push((us, n));
        }
    }
    let total: u64 = rows.iter().map(|r| r.1).sum::<u64>() + overflows;
    if total == 0 {
        return None;
    }
    let largest = max.map_or_else(|| rows.last().map_or(0.0, |r| r.0 as f64), |m| m as f64);
    let pct = |q: f64| {
        let mut acc = 0;
        for (us, n) in &rows {
            acc += n;
            if acc as f64 >= q * total as f64 {
                return *us as f64;
            }
        }
        largest
    };
    Some(CyclictestResult {
        command: command.to_string(),
        count: total,
        p50: pct(0.5),
        p99: pct(0.99),
        p999: pct(0.999),
        max: largest,
        histogram_us: rows,
        overflows,
        late_by_a_period: 0,
        late_by_a_period_per_million: 0.0,
    })
}

/// cyclictest's arguments for a soak of `duration_s` at `period_us` with the
/// soak's real-time flags: SCHED_FIFO at the same priority (SCHED_OTHER without
/// one), the same CPUs (`-a`), `-m` for `--mlock`, the same PM QoS bound, three
/// threads on the same period waking at the same instants (`-t3 -d0 -A0`).
/// `--spin-us` and `--stagger` have no cyclictest counterpart: it always sleeps
/// to the deadline, all threads in phase. It inherits the launcher's timer slack,
/// which [`run`] sets to 1 ns as every Teleop loop does (cyclictest leaves it at
/// SCHED_OTHER's 50 µs otherwise).
pub fn arguments(duration_s: f64, period_us: u64, rt: &RtArgs) -> Vec<String> {
    let loops = ((duration_s * 1e6) / period_us as f64).round().max(1.0) as u64;
    let mut args = vec![
        format!("-t{THREADS}"),
        "-d0".to_string(),
        "-A0".to_string(),
        format!("-i{period_us}"),
        format!("-l{loops}"),
        "-q".into(),
        "-h20000".into(),
    ];
    match rt.rt_priority {
        Some(p) => args.extend(["--policy=fifo".to_string(), format!("-p{p}")]),
        None => args.push("--policy=other".into()),
    }
    if !rt.cpu.is_empty() {
        let mut cpus: Vec<usize> = rt.cpu.clone();
        cpus.sort_unstable();
        cpus.dedup();
        args.push(format!("-a{}", cpus.iter().map(ToString::to_string).collect::<Vec<_>>().join(",")));
    }
    if rt.mlock {
        args.push("-m".into());
    }
    // cyclictest holds /dev/cpu_dma_latency at 0 µs unless told another bound,
    // as Teleop does by default; it cannot be told to leave it alone.
    if let Some(teleop_runtime::rt::DmaLatency::Us(us)) = rt.cpu_dma_latency
        && us != 0
    {
        args.push(format!("--latency={us}"));
    }
    args
}

/// Runs cyclictest with [`arguments`]. `Err` says why it could not run, with how
/// to install it when it is missing.
pub fn run(duration_s: f64, period_us: u64, rt: &RtArgs) -> Result<CyclictestResult, String> {
    let args = arguments(duration_s, period_us, rt);
    // Inherited across fork and exec: cyclictest's threads get the same 1 ns
    // slack as Teleop's loops.
    let _ = teleop_runtime::clock::minimise_timer_slack();
    let command = format!("cyclictest {}", args.join(" "));
    let out = Command::new("cyclictest").args(&args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            "cyclictest not found: install it with `apt-get install rt-tests` (Debian/Ubuntu); continuing without the baseline".to_string()
        } else {
            format!("cyclictest could not start ({e}); continuing without the baseline")
        }
    })?;
    let mut r = parse_histogram(&String::from_utf8_lossy(&out.stdout), &command).ok_or_else(|| {
        format!(
            "{command} produced no histogram ({}); continuing without the baseline",
            String::from_utf8_lossy(&out.stderr).trim()
        )
    })?;
    r.count_late(period_us);
    Ok(r)
}

impl CyclictestResult {
    /// Fills `late_by_a_period*`: rows at or past `period_us`, and every overflow
    /// (past the histogram's range, so past any period it can hold).
    pub fn count_late(&mut self, period_us: u64) {
        self.late_by_a_period =
            self.histogram_us.iter().filter(|r| r.0 >= period_us).map(|r| r.1).sum::<u64>() + self.overflows;
        self.late_by_a_period_per_million = self.late_by_a_period as f64 * 1e6 / self.count.max(1) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_gives_percentiles_and_the_max_line_wins() {
        let text = "# /dev/cpu_dma_latency set to 0us\n000040 50\n000050 40\n000090 9\n000200 1\n# Total: 000000100\n# Max Latencies: 00321\n";
        let r = parse_histogram(text, "cyclictest x").expect("histogram");
        assert_eq!((r.count, r.p50, r.p99, r.max), (100, 40.0, 90.0, 321.0));
        assert_eq!(r.histogram_us, vec![(40, 50), (50, 40), (90, 9), (200, 1)]);
        assert!(parse_histogram("# nothing\n", "c").is_none());
    }

    #[test]
    fn three_threads_on_the_runs_cpus_with_its_policy_and_locking() {
        let rt = RtArgs {
            rt_priority: Some(80),
            cpu: vec![1, 0, 1],
            mlock: true,
            spin_us: Some(30),
            stagger: true,
            release_lead_us: Some(500),
            cpu_dma_latency: Some(teleop_runtime::rt::DmaLatency::Us(5)),
        };
        let a = arguments(600.0, 250, &rt).join(" ");
        assert_eq!(a, "-t3 -d0 -A0 -i250 -l2400000 -q -h20000 --policy=fifo -p80 -a0,1 -m --latency=5");
        let a = arguments(2.0, 1000, &RtArgs::default()).join(" ");
        assert_eq!(a, "-t3 -d0 -A0 -i1000 -l2000 -q -h20000 --policy=other");
    }

    #[test]
    fn overflows_count_as_samples_and_as_late() {
        let text =
            "000010 90 90\n000300 5 0\n# Max Latencies: 00300 25000\n# Histogram Overflows: 00000 00005\n";
        let mut r = parse_histogram(text, "c").expect("histogram");
        assert_eq!((r.count, r.overflows, r.max), (190, 5, 25000.0));
        r.count_late(250);
        assert_eq!(r.late_by_a_period, 10);
        assert!((r.late_by_a_period_per_million - 10.0 * 1e6 / 190.0).abs() < 1e-9);
    }

    #[test]
    fn rows_are_summed_over_threads() {
        let text = "000010 3 4 5\n000011 0 0 0\n000020 1 0 0\n# Max Latencies: 00020 00010 00012\n";
        let r = parse_histogram(text, "c").expect("histogram");
        assert_eq!(r.histogram_us, vec![(10, 12), (20, 1)]);
        assert_eq!((r.count, r.max), (13, 20.0));
    }
}
