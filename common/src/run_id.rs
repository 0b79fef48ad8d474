//! Run identity: every run, sim, soak and sweep gets an id when it starts, and
//! writes it into every file it produces (the logs' headers, `process.json`,
//! `summary.json`, `sim.json`), so that files of two runs are never mixed:
//! `teleop report`, `merge` and `export` refuse files of different ids, naming
//! both.
//!
//! An id reads `20261216T163512Z-3f9a1c2b`: the UTC time it was made (for
//! people) and 32 bits drawn from the clock's nanoseconds and the process id
//! (two runs started in the same second still differ).

use rand::{RngExt, SeedableRng};

/// Makes a new run id.
pub fn new_run_id() -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    let seed = (now.as_nanos() as u64) ^ (u64::from(std::process::id()) << 32);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    format!("{}-{:08x}", utc_stamp(now.as_secs()), rng.random::<u32>())
}

/// The wall clock now (ns since 1970 UTC).
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// `YYYYMMDDTHHMMSSZ` of a Unix time (s).
pub fn utc_stamp(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", secs / 3600, secs / 60 % 60, secs % 60)
}

/// The Unix time (s) an id was made at, from its `YYYYMMDDTHHMMSSZ` part;
/// `None` for text that is not an id.
pub fn unix_s_of(id: &str) -> Option<u64> {
    let stamp = id.get(..16)?;
    let b = stamp.as_bytes();
    if b[8] != b'T' || b[15] != b'Z' {
        return None;
    }
    let num = |r: std::ops::Range<usize>| stamp.get(r)?.parse::<i64>().ok();
    let (y, m, d) = (num(0..4)?, num(4..6)?, num(6..8)?);
    let (hh, mm, ss) = (num(9..11)?, num(11..13)?, num(13..15)?);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) || hh > 23 || mm > 59 || ss > 60 {
        return None;
    }
    // Howard Hinnant's days_from_civil.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    u64::try_from(days * 86_400 + hh * 3600 + mm * 60 + ss).ok()
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Howard
/// Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// Checks that every `(file, id)` belongs to one run: files without an id
/// (written before ids existed) are taken as they are; two different ids are
/// refused, naming a file of each.
pub fn check_one_run<'a>(
    files: impl IntoIterator<Item = (String, &'a str)>,
) -> Result<Option<String>, String> {
    let mut first: Option<(String, String)> = None;
    for (file, id) in files {
        if id.is_empty() {
            continue;
        }
        match &first {
            None => first = Some((file, id.to_string())),
            Some((f0, id0)) if id0 != id => {
                return Err(format!(
                    "{file} belongs to run {id}, {f0} to run {id0}: files of two runs are never mixed \
                     (copy the whole run directory, or run again)"
                ));
            }
            Some(_) => {}
        }
    }
    Ok(first.map(|(_, id)| id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_dates() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(1_781_627_712), "20260616T163512Z");
        assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
    }

    /// An id's time reads back as the Unix time it was stamped with.
    #[test]
    fn an_ids_time_reads_back() {
        for t in [0, 951_782_400, 1_781_627_712, 4_102_444_799] {
            assert_eq!(unix_s_of(&format!("{}-3f9a1c2b", utc_stamp(t))), Some(t), "{t}");
        }
        assert_eq!(unix_s_of("not an id at all"), None);
        assert_eq!(unix_s_of(""), None);
        assert_eq!(unix_s_of("20261316T163512Z-00000000"), None);
    }

    #[test]
    fn ids_differ_and_read_as_a_time() {
        let (a, b) = (new_run_id(), new_run_id());
        assert_ne!(a, b);
        assert_eq!(a.len(), "20261216T163512Z-3f9a1c2b".len());
    }

    #[test]
    fn two_runs_are_refused_naming_both() {
        let ok = check_one_run([("a".to_string(), "x"), ("b".to_string(), ""), ("c".to_string(), "x")]);
        assert_eq!(ok, Ok(Some("x".into())));
        let e =
            check_one_run([("master.tlog".to_string(), "x"), ("slave.tlog".to_string(), "y")]).unwrap_err();
        assert!(e.contains("slave.tlog belongs to run y, master.tlog to run x"), "{e}");
    }
}
