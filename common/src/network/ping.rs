//! `teleop profile from-ping`: a delay trace from the output of `ping`.
//!
//! Each reply line (`64 bytes from …: icmp_seq=N ttl=… time=12.3 ms`) gives one
//! row with the one-way delay estimated as half the round trip. Sequence numbers
//! that never answered become lost rows. Times come from `ping -D`'s
//! `[1700000000.123]` prefix when present, else from `icmp_seq × interval`.

/// Why a ping log could not be converted.
#[derive(Debug, thiserror::Error)]
pub enum PingError {
    /// No reply line was found.
    #[error("no ping replies (lines with icmp_seq=… and time=… ms) in the input")]
    NoReplies,
}

/// Converts ping output into trace CSV text (`t_s,delay_ms,lost`), one row per
/// sequence number from the first reply to the last. `interval_s` is ping's `-i`.
pub fn trace_from_ping(text: &str, interval_s: f64) -> Result<String, PingError> {
    let mut replies: Vec<(u64, Option<f64>, f64)> = Vec::new();
    for line in text.lines() {
        let field = |key: &str| {
            line.split_whitespace()
                .find_map(|w| w.strip_prefix(key))
                .map(|v| v.trim_end_matches(|c: char| !c.is_ascii_digit()))
        };
        let (Some(seq), Some(time)) = (field("icmp_seq="), field("time=")) else { continue };
        let (Ok(seq), Ok(rtt_ms)) = (seq.parse::<u64>(), time.parse::<f64>()) else { continue };
        let stamp =
            line.strip_prefix('[').and_then(|r| r.split(']').next()).and_then(|s| s.parse::<f64>().ok());
        replies.push((seq, stamp, rtt_ms));
    }
    let (first, last) = match (replies.iter().map(|r| r.0).min(), replies.iter().map(|r| r.0).max()) {
        (Some(a), Some(b)) => (a, b),
        _ => return Err(PingError::NoReplies),
    };
    let t0 = replies.iter().find(|r| r.0 == first).and_then(|r| r.1);
    let mut out = String::from("t_s,delay_ms,lost\n");
    let mut last_delay = replies[0].2 / 2.0;
    for seq in first..=last {
        let t = match (t0, replies.iter().find(|r| r.0 == seq).and_then(|r| r.1)) {
            (Some(t0), Some(ts)) => ts - t0,
            _ => (seq - first) as f64 * interval_s,
        };
        match replies.iter().find(|r| r.0 == seq) {
            Some(r) => {
                last_delay = r.2 / 2.0;
                out.push_str(&format!("{t:.6},{last_delay},0\n"));
            }
            None => out.push_str(&format!("{t:.6},{last_delay},1\n")),
        }
    }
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
}
