//! The offset between two hosts' CLOCK_MONOTONICs, estimated NTP-style
//! (RFC 5905 §8's on-wire arithmetic): the client stamps `t1` when it asks,
//! the server `t2` when the question arrives and `t3` when it answers, the
//! client `t4` when the answer arrives. With `θ` the server's clock minus the
//! client's and a path that takes as long each way,
//! `θ = ((t2 − t1) + (t3 − t4)) / 2`, and the round trip is
//! `δ = (t4 − t1) − (t3 − t2)`. Whatever the asymmetry, the true offset lies
//! within `δ / 2` of the estimate; the exchange with the least `δ` is kept
//! (NTP's minimum filter), so that bound is as tight as the network allows.

use crate::args::ClockSync;
use serde::{Deserialize, Serialize};

/// One request and its answer: four timestamps (ns), `t1` and `t4` in the
/// client's clock, `t2` and `t3` in the server's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exchange {
    /// The client sent the request.
    pub t1: u64,
    /// The server received it.
    pub t2: u64,
    /// The server sent its answer.
    pub t3: u64,
    /// The client received the answer.
    pub t4: u64,
}

impl Exchange {
    /// `δ`: the time the exchange spent on the network (ns), the server's
    /// own time taken out.
    pub fn round_trip_ns(&self) -> i64 {
        (self.t4 as i64 - self.t1 as i64) - (self.t3 as i64 - self.t2 as i64)
    }

    /// `θ`: the server's clock minus the client's (ns), for a symmetric path.
    pub fn offset_ns(&self) -> i64 {
        let a = self.t2 as i128 - self.t1 as i128;
        let b = self.t3 as i128 - self.t4 as i128;
        ((a + b) / 2) as i64
    }
}

/// What one host knows of the other host's clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockOffset {
    /// How it was found.
    pub method: ClockSync,
    /// The master host's CLOCK_MONOTONIC minus the slave host's (ns).
    pub master_minus_slave_ns: i64,
    /// The true offset lies within this of the estimate (ns): half the least
    /// round trip (`estimate`), or the figure the user vouched for (`trust`: 0).
    pub uncertainty_ns: u64,
    /// The least round trip (ns; `estimate` only).
    pub round_trip_ns: Option<u64>,
    /// The exchanges made (`estimate` only).
    pub exchanges: usize,
}

impl ClockOffset {
    /// The estimate from exchanges where the slave host asked and the master
    /// host answered: the exchange with the least round trip (`None` if there
    /// was none, or none with a round trip of at least 0).
    pub fn estimate(exchanges: &[Exchange]) -> Option<Self> {
        let best = exchanges.iter().filter(|e| e.round_trip_ns() >= 0).min_by_key(|e| e.round_trip_ns())?;
        let rtt = best.round_trip_ns() as u64;
        Some(Self {
            method: ClockSync::Estimate,
            master_minus_slave_ns: best.offset_ns(),
            uncertainty_ns: rtt.div_ceil(2),
            round_trip_ns: Some(rtt),
            exchanges: exchanges.len(),
        })
    }

    /// The offset of two hosts whose CLOCK_REALTIMEs agree: each host's
    /// realtime minus monotonic (ns), read on each host.
    pub fn trusted(master_realtime_minus_monotonic_ns: i64, slave_realtime_minus_monotonic_ns: i64) -> Self {
        Self {
            method: ClockSync::Trust,
            // R = M_m + a_m = M_s + a_s  ⇒  M_m − M_s = a_s − a_m.
            master_minus_slave_ns: slave_realtime_minus_monotonic_ns - master_realtime_minus_monotonic_ns,
            uncertainty_ns: 0,
            round_trip_ns: None,
            exchanges: 0,
        }
    }

    /// The other host's clock minus this host's (ns), for the host of `role`.
    pub fn remote_minus_local_ns(&self, role: teleop_common::control::Role) -> i64 {
        match role {
            teleop_common::control::Role::Slave => self.master_minus_slave_ns,
            teleop_common::control::Role::Master => -self.master_minus_slave_ns,
        }
    }
}

/// A time of the other host's clock in this host's (ns): `remote − offset`,
/// with `remote_minus_local_ns` from [`ClockOffset::remote_minus_local_ns`].
/// Saturates at 0 (a time before this host's boot).
#[inline]
pub fn to_local_ns(remote_ns: u64, remote_minus_local_ns: i64) -> u64 {
    (remote_ns as i128 - remote_minus_local_ns as i128).clamp(0, u64::MAX as i128) as u64
}

/// CLOCK_REALTIME minus CLOCK_MONOTONIC on this host (ns).
pub fn realtime_minus_monotonic_ns() -> i64 {
    let mono = crate::clock::monotonic_ns() as i128;
    let real = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    (real - mono) as i64
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// An exchange over a path of `up` and `down` ns with a server `theta` ns
    /// ahead, asked at client time `t1`, the server taking `hold` ns.
    fn exchange(theta: i64, t1: u64, up: u64, hold: u64, down: u64) -> Exchange {
        let t2 = (t1 as i64 + up as i64 + theta) as u64;
        let t3 = t2 + hold;
        let t4 = (t3 as i64 - theta) as u64 + down;
        Exchange { t1, t2, t3, t4 }
    }

    #[test]
    fn a_symmetric_path_gives_the_offset_exactly() {
        let e = exchange(-123_456_789, 10_000_000_000, 40_000, 7_000, 40_000);
        assert_eq!(e.offset_ns(), -123_456_789);
        assert_eq!(e.round_trip_ns(), 80_000);
    }

    #[test]
    fn the_least_round_trip_is_kept() {
        let theta = 5_000_000;
        let xs = [
            exchange(theta, 1_000_000_000, 900_000, 10_000, 100_000),
            exchange(theta, 2_000_000_000, 30_000, 10_000, 32_000),
            exchange(theta, 3_000_000_000, 100_000, 10_000, 700_000),
        ];
        let c = ClockOffset::estimate(&xs).unwrap();
        assert_eq!(c.round_trip_ns, Some(62_000));
        assert_eq!(c.uncertainty_ns, 31_000);
        assert_eq!(c.master_minus_slave_ns, theta - 1_000);
        assert_eq!(c.exchanges, 3);
        assert!(ClockOffset::estimate(&[]).is_none());
    }

    #[test]
    fn trusted_clocks_give_the_offset_of_their_monotonic_clocks() {
        // Master booted 100 s before the slave (its monotonic clock is 100 s ahead).
        let real = 1_700_000_000_000_000_000i64;
        let (m, s) = (500_000_000_000i64, 400_000_000_000i64);
        let c = ClockOffset::trusted(real - m, real - s);
        assert_eq!(c.master_minus_slave_ns, m - s);
        assert_eq!(c.remote_minus_local_ns(teleop_common::control::Role::Master), s - m);
        assert_eq!(
            to_local_ns(s as u64, c.remote_minus_local_ns(teleop_common::control::Role::Master)),
            m as u64
        );
    }

    proptest! {
        /// Whatever the asymmetry, the true offset lies within the
        /// uncertainty of the estimate.
        #[test]
        fn the_true_offset_lies_within_the_uncertainty(
            theta in -1_000_000_000_000i64..1_000_000_000_000,
            paths in proptest::collection::vec((0u64..5_000_000, 0u64..100_000, 0u64..5_000_000), 1..40),
        ) {
            let xs: Vec<Exchange> = paths
                .iter()
                .enumerate()
                .map(|(i, (up, hold, down))| exchange(theta, 2_000_000_000_000 + i as u64 * 1_000_000, *up, *hold, *down))
                .collect();
            let c = ClockOffset::estimate(&xs).unwrap();
            prop_assert!((c.master_minus_slave_ns - theta).unsigned_abs() <= c.uncertainty_ns);
            // And back: a remote time converted to local and back is unchanged.
            let t = 3_000_000_000_000u64;
            let off = c.remote_minus_local_ns(teleop_common::control::Role::Slave);
            prop_assert_eq!(to_local_ns(t, off) as i128 + off as i128, t as i128);
        }
    }
}
