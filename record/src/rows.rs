//! `master.csv` / `slave.csv`: a header, then one row a tick (MODEL §7 step 3's
//! values at `t_k`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_common::control::RULES;
use teleop_common::tick::TickRecord;

/// The CSV header for `N` joints: `t_s, q1.., qd1.., qdd1.., tau1.., e1.., ed1..,
/// s1.., w_hat, theta_r<rule>_j<joint>.., f_ext1.., remote_age_ms, held, state`
/// (`f_ext`: the outside world's torque on the arm, the operator's push on the
/// master, the environment's on the slave; `remote_age_ms`: the age of the
/// remote sample used, the achieved delay; `held`: 1 for a tick the loop did not
/// run; `state`: the side's mode, MODEL §7a: `tracking`, `resuming`,
/// `link_lost` or `faulted`).
pub fn header<const N: usize>() -> Vec<String> {
    let mut h = vec!["t_s".to_string()];
    for name in ["q", "qd", "qdd", "tau", "e", "ed", "s"] {
        h.extend((1..=N).map(|j| format!("{name}{j}")));
    }
    h.push("w_hat".into());
    for r in 1..=RULES {
        h.extend((1..=N).map(|j| format!("theta_r{r}_j{j}")));
    }
    h.extend((1..=N).map(|j| format!("f_ext{j}")));
    h.push("remote_age_ms".into());
    h.push("held".into());
    h.push("state".into());
    h
}

/// Writes tick records as CSV rows. Floats use the shortest representation that
/// reads back to the same `f64` (so identical runs give identical bytes); NaN
/// marks a quantity the controller does not have (`s`, `w_hat`, `theta` of the
/// baselines). Rows hold only numbers, which never need CSV quoting, so they are
/// formatted straight into the buffer (the header goes through the csv crate).
///
/// The digits are Zmij's (the `zmij` crate), which are ryu's, and so is the
/// layout except that Zmij writes `1e+16` where ryu and earlier Teleop
/// versions wrote `1e16`: the `+` is dropped, so the bytes are unchanged
/// (the goldens in tests/golden.rs hold them).
#[allow(missing_debug_implementations)] // zmij::Buffer has no Debug.
pub struct RecordWriter {
    path: PathBuf,
    out: BufWriter<File>,
    buf: zmij::Buffer,
    line: Vec<u8>,
}

impl RecordWriter {
    /// Creates `path` (replacing a file of that name) and writes the header.
    pub fn create<const N: usize>(path: &Path) -> Result<Self> {
        let file = create_replacing(path)?;
        let mut hdr = csv::Writer::from_writer(Vec::new());
        hdr.write_record(header::<N>())?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(&hdr.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?)?;
        Ok(Self { path: path.to_owned(), out, buf: zmij::Buffer::new(), line: Vec::with_capacity(1024) })
    }

    /// Appends one row (formatted into a line buffer, then one write).
    pub fn write<const N: usize>(&mut self, r: &TickRecord<N>) -> Result<()> {
        let Self { out, buf, path, line } = self;
        line.clear();
        let mut field = |x: f64| {
            push_shortest(line, buf, x);
            line.push(b',');
        };
        field(r.t_s);
        for v in [&r.q, &r.qd, &r.qdd, &r.tau, &r.e, &r.ed, &r.s] {
            v.iter().for_each(|x| field(*x));
        }
        field(r.w_hat);
        for rule in 0..RULES {
            (0..N).for_each(|j| field(r.theta[(rule, j)]));
        }
        r.f_ext.iter().for_each(|x| field(*x));
        field(r.remote_age_ms);
        line.extend_from_slice(if r.held { b"1," } else { b"0," });
        line.extend_from_slice(r.mode.name().as_bytes());
        line.push(b'\n');
        out.write_all(line).with_context(|| format!("writing {}", path.display()))
    }

    /// Flushes everything to disk.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.path.display()))
    }
}

/// Creates `path` as a new file, removing one of that name first (`--force`).
/// Truncating a file instead would cost a flush: ext4 writes a truncated and
/// rewritten file back when it is closed (`auto_da_alloc`), 4 ms for a
/// 3 MB CSV or even a small `summary.json` on this machine.
pub fn create_replacing(path: &Path) -> Result<File> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("replacing {}", path.display())),
    }
    File::create(path).with_context(|| format!("creating {}", path.display()))
}

/// Writes `bytes` to `path` as a new file ([`create_replacing`]).
pub fn write_replacing(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    create_replacing(path)?.write_all(bytes.as_ref()).with_context(|| format!("writing {}", path.display()))
}

/// Appends the shortest decimal that reads back to `x`, in ryu's layout
/// (`1e16`, not `1e+16`; `NaN`, `inf`, `-inf`).
fn push_shortest(line: &mut Vec<u8>, buf: &mut zmij::Buffer, x: f64) {
    let s = buf.format(x);
    // Only |x| >= 1e16 takes a signed exponent: rare (a diverged run).
    if x.abs() < 1e16 || !x.is_finite() {
        line.extend_from_slice(s.as_bytes());
        return;
    }
    match s.split_once("e+") {
        Some((mantissa, exp)) => {
            line.extend_from_slice(mantissa.as_bytes());
            line.push(b'e');
            line.extend_from_slice(exp.as_bytes());
        }
        None => line.extend_from_slice(s.as_bytes()),
    }
}

/// Writes `path` as CSV from a side's tick records.
pub fn write_side_csv(path: &Path, records: &[TickRecord<2>]) -> Result<()> {
    let mut w = RecordWriter::create::<2>(path)?;
    for r in records {
        w.write(r)?;
    }
    w.finish()
}

/// A side's CSV read back as columns of numbers, by header name (a text
/// column, `state`, reads as NaN). What a figure of the paper draws is taken
/// from here, so that it is exactly what the run recorded (issue 25).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Columns {
    names: Vec<String>,
    values: Vec<Vec<f64>>,
}

impl Columns {
    /// The column `name`, if the file has it.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|i| self.values[i].as_slice())
    }

    /// Rows read.
    pub fn len(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Columns built in memory (tests, figures of data not from a file).
    pub fn from_named(columns: Vec<(String, Vec<f64>)>) -> Self {
        let (names, values) = columns.into_iter().unzip();
        Self { names, values }
    }
}

/// Reads a CSV written by [`RecordWriter`] (or any CSV with a header) as
/// [`Columns`].
pub fn read_columns(path: &Path) -> Result<Columns> {
    let mut r = csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let names: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    let mut values = vec![Vec::new(); names.len()];
    for row in r.records() {
        let row = row.with_context(|| format!("reading {}", path.display()))?;
        for (col, cell) in values.iter_mut().zip(row.iter()) {
            col.push(cell.parse::<f64>().unwrap_or(f64::NAN));
        }
    }
    Ok(Columns { names, values })
}

#[cfg(test)]
mod tests {
    use super::push_shortest;

    /// The CSV's float layout is ryu's, byte for byte (the goldens were taken
    /// with ryu): shortest round-trip digits, `1e16` without a `+`, `1e-7`,
    /// `NaN`, `inf`; and every value reads back exactly.
    #[test]
    fn floats_keep_ryus_layout_and_round_trip() {
        let cases = [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e16"),
            (-1.5e16, "-1.5e16"),
            (f64::MAX, "1.7976931348623157e308"),
            (1e-7, "1e-7"),
            (0.00001, "0.00001"),
            (0.1 + 0.2, "0.30000000000000004"),
            (5e-324, "5e-324"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        let mut buf = zmij::Buffer::new();
        for (x, want) in cases {
            let mut line = Vec::new();
            push_shortest(&mut line, &mut buf, x);
            assert_eq!(std::str::from_utf8(&line).unwrap(), want, "{x:e}");
        }
        // A spread of magnitudes and signs round-trips exactly.
        let mut bits: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..100_000 {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            let x = f64::from_bits(bits);
            if !x.is_finite() {
                continue;
            }
            let mut line = Vec::new();
            push_shortest(&mut line, &mut buf, x);
            let text = std::str::from_utf8(&line).unwrap();
            assert!(!text.contains('+'), "{text}");
            assert_eq!(text.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{text}");
        }
    }
}
