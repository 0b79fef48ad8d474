//! `teleop profile from-ping`: a delay trace from the output of `ping`.
//!
//! Each reply line (`64 bytes from …: icmp_seq=N ttl=… time=12.3 ms`) gives one
//! row with the one-way delay estimated as half the round trip. Sequence numbers
//! that never answered become lost rows. Times come from `ping -D`'s
//! `[1700000000.123]` prefix when present, else from `icmp_seq × interval`.

use std::collections::BTreeMap;

use super::trace::Trace;

/// Why a ping log could not be converted.
#[derive(Debug, thiserror::Error)]
pub enum PingError {
    /// No reply line was found.
    #[error("no ping replies (lines with icmp_seq=… and time=… ms) in the input")]
    NoReplies,
    /// A round trip that is not a finite number ≥ 0.
    #[error("line {line}: time={value} ms; allowed: a round trip >= 0 ms")]
    BadRoundTrip {
        /// 1-based line of the input.
        line: usize,
        /// What it said.
        value: String,
    },
    /// A `ping -D` time stamp earlier than (or equal to) an earlier sequence number's.
    #[error(
        "line {line}: icmp_seq={seq} is stamped at {stamp} s, not after icmp_seq={prev_seq} at {prev_stamp} s; \
         a trace is a function of time (was the clock stepped? convert without -D stamps, or split the log)"
    )]
    TimeGoesBack {
        /// 1-based line of the input.
        line: usize,
        /// Its sequence number.
        seq: u64,
        /// Its stamp (s).
        stamp: f64,
        /// The earlier sequence number.
        prev_seq: u64,
        /// Its stamp (s).
        prev_stamp: f64,
    },
    /// The trace written would not load (a bug guard: the loader's own check).
    #[error("the converted trace does not load: {0}")]
    Invalid(String),
}

/// Converts ping output into trace CSV text (`t_s,delay_ms,lost`), one row per
/// sequence number from the first reply to the last. `interval_s` is ping's `-i`.
/// A duplicate reply (`DUP!`) is ignored; a missing sequence number is a lost
/// row at the previous row's time plus `interval_s` (never past the next
/// stamped reply). What it writes is checked by the trace loader itself
/// ([`Trace::parse`]), so `teleop profile from-ping` never writes a trace a
/// profile then refuses.
pub fn trace_from_ping(text: &str, interval_s: f64) -> Result<String, PingError> {
    // By sequence number: (line, stamp, rtt); the first reply of each wins.
    let mut replies: BTreeMap<u64, (usize, Option<f64>, f64)> = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let field = |key: &str| {
            line.split_whitespace()
                .find_map(|w| w.strip_prefix(key))
                .map(|v| v.trim_end_matches(|c: char| !c.is_ascii_digit()))
        };
        let (Some(seq), Some(time)) = (field("icmp_seq="), field("time=")) else { continue };
        let Ok(seq) = seq.parse::<u64>() else { continue };
        let rtt_ms = time.parse::<f64>().ok().filter(|r| r.is_finite() && *r >= 0.0);
        let Some(rtt_ms) = rtt_ms else {
            return Err(PingError::BadRoundTrip { line: i + 1, value: time.to_string() });
        };
        let stamp =
            line.strip_prefix('[').and_then(|r| r.split(']').next()).and_then(|s| s.parse::<f64>().ok());
        replies.entry(seq).or_insert((i + 1, stamp, rtt_ms));
    }
    let (Some((&first, _)), Some((&last, _))) = (replies.first_key_value(), replies.last_key_value()) else {
        return Err(PingError::NoReplies);
    };
    let stamped = replies.get(&first).and_then(|r| r.1).is_some();
    // Stamps, when given, must grow with the sequence number.
    let mut prev: Option<(u64, f64)> = None;
    for (&seq, &(line, stamp, _)) in &replies {
        if let (Some(stamp), Some((prev_seq, prev_stamp))) = (stamp, prev)
            && stamp <= prev_stamp
        {
            return Err(PingError::TimeGoesBack { line, seq, stamp, prev_seq, prev_stamp });
        }
        if let Some(stamp) = stamp {
            prev = Some((seq, stamp));
        }
    }
    let t0 = replies.get(&first).and_then(|r| r.1).unwrap_or(0.0);
    let next_stamp_after = |seq: u64| replies.range(seq + 1..).find_map(|(_, r)| r.1).map(|s| s - t0);
    let mut out = String::from("t_s,delay_ms,lost\n");
    let mut last_delay = replies.get(&first).map_or(0.0, |r| r.2 / 2.0);
    let mut last_t: Option<f64> = None;
    for seq in first..=last {
        let reply = replies.get(&seq);
        let t = match (stamped, reply.and_then(|r| r.1)) {
            (true, Some(ts)) => ts - t0,
            (true, None) => {
                // Lost (or unstamped): one interval after the previous row, and
                // before the next stamped reply.
                let after = last_t.map_or(0.0, |t| t + interval_s);
                match next_stamp_after(seq) {
                    Some(next) if after >= next => (last_t.unwrap_or(0.0) + next) / 2.0,
                    _ => after,
                }
            }
            (false, _) => (seq - first) as f64 * interval_s,
        };
        last_t = Some(t);
        match reply {
            Some(r) => {
                last_delay = r.2 / 2.0;
                out.push_str(&format!("{t:.6},{last_delay},0\n"));
            }
            None => out.push_str(&format!("{t:.6},{last_delay},1\n")),
        }
    }
    Trace::parse(&out, false).map_err(PingError::Invalid)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_become_rows_and_gaps_become_losses() {
        let log = "PING host (10.0.0.1) 56(84) bytes of data.\n\
                   [1700000000.000000] 64 bytes from 10.0.0.1: icmp_seq=1 ttl=57 time=20.4 ms\n\
                   [1700000001.000000] 64 bytes from 10.0.0.1: icmp_seq=2 ttl=57 time=22.0 ms\n\
                   [1700000003.000000] 64 bytes from 10.0.0.1: icmp_seq=4 ttl=57 time=18.0 ms\n\
                   --- host ping statistics ---\n";
        let csv = trace_from_ping(log, 1.0).expect("replies");
        let rows: Vec<&str> = csv.lines().collect();
        assert_eq!(rows[0], "t_s,delay_ms,lost");
        assert_eq!(rows[1], "0.000000,10.2,0");
        assert_eq!(rows[2], "1.000000,11,0");
        assert_eq!(rows[3], "2.000000,11,1");
        assert_eq!(rows[4], "3.000000,9,0");
        assert!(trace_from_ping("nothing here", 1.0).is_err());
    }

    #[test]
    fn what_the_loader_would_refuse_is_refused_naming_the_line() {
        let negative = "64 bytes from h: icmp_seq=1 ttl=57 time=20.4 ms\n64 bytes from h: icmp_seq=2 ttl=57 time=-3 ms\n";
        let e = trace_from_ping(negative, 1.0).expect_err("negative").to_string();
        assert!(e.contains("line 2: time=-3 ms"), "{e}");
        let back = "[1700000002.0] 64 bytes from h: icmp_seq=1 ttl=57 time=20.4 ms\n\
                    [1700000001.0] 64 bytes from h: icmp_seq=2 ttl=57 time=20.4 ms\n";
        let e = trace_from_ping(back, 1.0).expect_err("back").to_string();
        assert!(e.contains("line 2: icmp_seq=2 is stamped at 1700000001"), "{e}");
        // Duplicates are ignored; the trace loads.
        let dup = "64 bytes from h: icmp_seq=1 ttl=57 time=20 ms\n64 bytes from h: icmp_seq=1 ttl=57 time=30 ms (DUP!)\n\
                   64 bytes from h: icmp_seq=2 ttl=57 time=22 ms\n";
        let csv = trace_from_ping(dup, 1.0).expect("dup");
        assert_eq!(csv.lines().count(), 3, "{csv}");
        // A lost reply between stamped ones lies between them in time.
        let gap = "[10.0] 64 bytes from h: icmp_seq=1 ttl=57 time=20 ms\n[10.5] 64 bytes from h: icmp_seq=3 ttl=57 time=20 ms\n";
        let csv = trace_from_ping(gap, 1.0).expect("gap");
        assert!(csv.contains("0.250000,10,1"), "{csv}");
    }
}
