//! Quantiles of latencies and delays, from HdrHistogram (3 significant
//! digits), with the extremes kept exactly: figures of a constant are exact.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Percentiles of a latency or a delay (the unit is the field's: `_us`, `_ms`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

impl Quantiles {
    /// The same figures divided by `by` (µs to ms: 1000).
    pub fn scaled(&self, by: f64) -> Self {
        Self {
            p50: self.p50 / by,
            p99: self.p99 / by,
            p999: self.p999 / by,
            max: self.max / by,
            count: self.count,
        }
    }
}

/// Quantiles in µs of values in ns (negative values count as 0).
pub fn quantiles_us(values_ns: impl IntoIterator<Item = i64>) -> Option<Quantiles> {
    let mut h = Histogram::<u64>::new(3).ok()?;
    let (mut lo, mut hi) = (u64::MAX, 0u64);
    for v in values_ns {
        let v = v.max(0) as u64;
        (lo, hi) = (lo.min(v), hi.max(v));
        // `record` grows the auto-resizing histogram; `saturating_record` would clamp
        // to its initial range.
        let _ = h.record(v);
    }
    clamped_quantiles_us(&h, lo, hi)
}

/// Quantiles in µs of a histogram of ns whose exact extremes are `lo` and `hi`
/// (ns): the histogram keeps 3 significant digits, the extremes are exact, and
/// no quantile lies outside them (a constant 600 ms delay is 600000.0 µs at
/// every quantile, not 600309.759).
pub fn clamped_quantiles_us(h: &Histogram<u64>, lo: u64, hi: u64) -> Option<Quantiles> {
    histogram_quantiles(h).map(|q| {
        let us = |ns: u64| ns as f64 / 1000.0;
        let clamp = |x: f64| x.clamp(us(lo), us(hi));
        Quantiles { p50: clamp(q.p50), p99: clamp(q.p99), p999: clamp(q.p999), max: us(hi), count: q.count }
    })
}

/// Quantiles in µs of a histogram of ns (`None` when it is empty).
pub fn histogram_quantiles(h: &Histogram<u64>) -> Option<Quantiles> {
    let us = |ns: u64| ns as f64 / 1000.0;
    (!h.is_empty()).then(|| Quantiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
        count: h.len(),
    })
}

/// A histogram of delays (ns) that never allocates once made: values beyond
/// its range (two hours) are clamped, and its exact extremes are kept.
#[derive(Debug, Clone)]
pub struct DelayHistogram {
    h: Histogram<u64>,
    lo: u64,
    hi: u64,
}

impl Default for DelayHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl DelayHistogram {
    /// The longest delay it resolves (ns): two hours, far beyond any delay a
    /// scenario accepts (60 s plus jitter).
    pub const MAX_NS: u64 = 7_200_000_000_000;

    /// An empty histogram (allocates its buckets now, once).
    pub fn new() -> Self {
        let h = Histogram::new_with_bounds(1, Self::MAX_NS, 3).unwrap_or_else(|_| {
            // The bounds are constants that hdrhistogram accepts.
            unreachable!("1..{} ns at 3 digits is a valid histogram", Self::MAX_NS)
        });
        Self { h, lo: u64::MAX, hi: 0 }
    }

    /// Records one delay (ns); never allocates.
    #[inline]
    pub fn record(&mut self, ns: u64) {
        let ns = ns.min(Self::MAX_NS);
        self.lo = self.lo.min(ns);
        self.hi = self.hi.max(ns);
        self.h.saturating_record(ns);
    }

    /// Its quantiles in ms (`None` when empty).
    pub fn quantiles_ms(&self) -> Option<Quantiles> {
        clamped_quantiles_us(&self.h, self.lo, self.hi).map(|q| q.scaled(1e3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_delay_is_exact_and_a_spread_one_is_within_three_digits() {
        let mut d = DelayHistogram::new();
        for _ in 0..1000 {
            d.record(600_000_000);
        }
        let q = d.quantiles_ms().expect("values");
        assert_eq!((q.p50, q.p99, q.max, q.count), (600.0, 600.0, 600.0, 1000));
        let mut d = DelayHistogram::new();
        (1..=1000u64).for_each(|ms| d.record(ms * 1_000_000));
        let q = d.quantiles_ms().expect("values");
        assert!((q.p50 - 500.0).abs() < 1.0 && (q.p99 - 990.0).abs() < 1.0 && q.max == 1000.0, "{q:?}");
        assert!(DelayHistogram::new().quantiles_ms().is_none());
    }
}
