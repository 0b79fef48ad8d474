//! Each process's memory and CPU over a soak, sampled from `/proc` once a second.

use serde::{Deserialize, Serialize};

/// RSS (KiB) and CPU time (s) of a process from /proc, if it is alive.
pub fn proc_sample(pid: u32) -> Option<(u64, f64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss =
        status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.split_whitespace().next()?.parse().ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start after ')'.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks_per_s = 100.0; // USER_HZ on Linux
    let cpu = (fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / ticks_per_s;
    Some((rss, cpu))
}

/// Memory and CPU of one process over the soak.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Resources {
    /// `[t_s, rss_kib, cpu_s]` once a second.
    pub samples: Vec<(f64, u64, f64)>,
    /// RSS at the first sample after warm-up (5 s) (KiB).
    pub rss_after_warmup_kib: Option<u64>,
    /// RSS at the last sample (KiB).
    pub rss_end_kib: Option<u64>,
    /// Growth from warm-up to the end (KiB).
    pub rss_growth_kib: Option<i64>,
    /// CPU time at the first and last sample (s).
    pub cpu_s: (f64, f64),
}

impl Resources {
    /// Fills the summary fields from the samples.
    pub(crate) fn summarise(mut self) -> Self {
        self.rss_after_warmup_kib =
            self.samples.iter().find(|s| s.0 >= 5.0).or(self.samples.first()).map(|s| s.1);
        self.rss_end_kib = self.samples.last().map(|s| s.1);
        self.rss_growth_kib =
            self.rss_after_warmup_kib.zip(self.rss_end_kib).map(|(a, b)| b as i64 - a as i64);
        self.cpu_s = (self.samples.first().map_or(0.0, |s| s.2), self.samples.last().map_or(0.0, |s| s.2));
        self
    }
}

#[cfg(test)]
mod roundtrip {
    use super::Resources;

    #[test]
    fn resource_samples_read_back_bit_for_bit() {
        // Times as the soak samples them: seconds since start with ns digits.
        let samples: Vec<(f64, u64, f64)> = (0..20_000u64)
            .map(|i| (i as f64 * 1.000_123_457 + 0.063_558_904, 17_996, i as f64 * 0.07))
            .collect();
        let r = Resources { samples, ..Resources::default() };
        let text = serde_json::to_string(&r).expect("json");
        let back: Resources = serde_json::from_str(&text).expect("parse");
        for (a, b) in r.samples.iter().zip(&back.samples) {
            assert_eq!(
                (a.0.to_bits(), a.2.to_bits()),
                (b.0.to_bits(), b.2.to_bits()),
                "{a:?} read back as {b:?}"
            );
        }
    }
}
