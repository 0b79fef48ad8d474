//! cyclictest's results as `teleop soak --baseline` reads them (the runner is
//! the launcher's `baseline`): its histogram, percentiles and late wake-ups,
//! and its verbose lines grouped into episodes exactly as Teleop's held ticks
//! are ([`crate::timeliness::stall_episodes`]). The lines are read as they
//! come, never held whole (a 10 min soak at 4 kHz is 7 M of them).

use std::io::{BufRead, BufReader, Read};

use serde::{Deserialize, Serialize};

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
    /// deadline (set by the launcher's runner, which knows the period).
    #[serde(default)]
    pub late_by_a_period: u64,
    /// The same per million wake-ups.
    #[serde(default)]
    pub late_by_a_period_per_million: f64,
    /// Its late wake-ups grouped as Teleop's stall episodes are: `None` from a
    /// cyclictest run without `-v` (a `soak.json` written before these counts).
    #[serde(default)]
    pub late_episodes: Option<LateEpisodes>,
}

/// cyclictest's wake-ups a period or more late, grouped into episodes the way
/// [`crate::timeliness::stall_episodes`] groups held ticks: late wake-ups at most
/// [`crate::timeliness::EPISODE_GAP_S`] apart, of any thread, are one episode.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct LateEpisodes {
    /// Episodes.
    pub count: u64,
    /// Of those, episodes in which two or more of its threads were late: the
    /// counterpart of Teleop's stalls shared by both sides.
    pub together: u64,
}

/// Groups late wake-ups `(cycle, thread)` into [`LateEpisodes`]; cycles at most
/// `gap_cycles` apart belong to one episode.
pub fn late_episodes(mut late: Vec<(u64, u32)>, gap_cycles: u64) -> LateEpisodes {
    late.sort_unstable();
    let mut out = LateEpisodes::default();
    // (last cycle, threads seen as a bit set) of the episode being built.
    let mut open: Option<(u64, u64)> = None;
    let close = |out: &mut LateEpisodes, threads: u64| {
        out.count += 1;
        out.together += u64::from(threads.count_ones() >= 2);
    };
    for (cycle, thread) in late {
        let bit = 1u64 << thread.min(63);
        open = match open {
            Some((end, threads)) if cycle <= end + gap_cycles => Some((end.max(cycle), threads | bit)),
            Some((_, threads)) => {
                close(&mut out, threads);
                Some((cycle, bit))
            }
            None => Some((cycle, bit)),
        };
    }
    if let Some((_, threads)) = open {
        close(&mut out, threads);
    }
    out
}

/// One `-v` line, `<thread>: <cycle>: <latency µs>`.
fn verbose_line(line: &str) -> Option<(u32, u64, u64)> {
    let mut parts = line.split(':').map(str::trim);
    let thread = parts.next()?.parse().ok()?;
    let cycle = parts.next()?.parse().ok()?;
    let latency = parts.next()?.parse().ok()?;
    parts.next().is_none().then_some((thread, cycle, latency))
}

/// Reads cyclictest's `-v -h` output as it comes: the late wake-ups of its
/// verbose lines (latency ≥ `period_us`) and every other line, for
/// [`parse_histogram`]. `None` for the late wake-ups when there was no verbose
/// line at all.
#[allow(clippy::type_complexity)]
pub fn read_output(out: impl Read, period_us: u64) -> std::io::Result<(String, Option<Vec<(u64, u32)>>)> {
    let mut rest = String::new();
    let mut late = Vec::new();
    let mut verbose = false;
    for line in BufReader::with_capacity(1 << 16, out).lines() {
        let line = line?;
        match verbose_line(&line) {
            Some((thread, cycle, latency)) => {
                verbose = true;
                if latency >= period_us {
                    late.push((cycle, thread));
                }
            }
            None => {
                rest.push_str(&line);
                rest.push('\n');
            }
        }
    }
    Ok((rest, verbose.then_some(late)))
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
        late_episodes: None,
    })
}

/// cyclictest's arguments for a soak of `duration_s` at `period_us` with the
/// soak's real-time flags: SCHED_FIFO at the same priority (SCHED_OTHER without
/// one), the same CPUs (`-a`), `-m` for `--mlock`, the same PM QoS bound, three
/// threads on the same period waking at the same instants (`-t3 -d0 -A0`).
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

    #[test]
    fn verbose_lines_give_late_episodes_and_threads_late_together() {
        // Period 1000 µs, gap 10 cycles. Thread 0 late at cycles 5-6 and thread 2
        // at 8: one episode, together. Thread 1 alone at 40: another. Thread 0 at
        // 100 and again at 111 (11 cycles on): two more, neither together.
        let mut text =
            String::from("Max CPUs = 2\n# /dev/cpu_dma_latency set to 0us\nThread 0 Interval: 1000\n");
        for cycle in 0..200u64 {
            for thread in 0..3u32 {
                let late = matches!((thread, cycle), (0, 5 | 6 | 100 | 111) | (2, 8) | (1, 40));
                text.push_str(&format!(
                    "{thread:>8}:{cycle:>8}:{:>8}\n",
                    if late { 1000 + cycle } else { 60 }
                ));
            }
        }
        text.push_str("000060 200 200 200\n001005 1 0 0\n# Max Latencies: 01111 01040 01008\n");
        let (rest, late) = read_output(text.as_bytes(), 1000).expect("read");
        let late = late.expect("verbose lines");
        assert_eq!(late.len(), 6);
        assert_eq!(late_episodes(late, 10), LateEpisodes { count: 4, together: 1 });
        let h = parse_histogram(&rest, "c").expect("the histogram survives the verbose lines");
        assert_eq!(h.max, 1111.0);
        // Without -v there are no episodes to compare with.
        let (_, late) = read_output("000060 3 3 3\n".as_bytes(), 1000).expect("read");
        assert!(late.is_none());
        assert_eq!(late_episodes(Vec::new(), 10), LateEpisodes::default());
    }
}
