//! `master.csv` / `slave.csv`: a header, then one row a tick (MODEL §7 step 3's
//! values at `t_k`), and run directories.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_common::control::RULES;
use teleop_common::tick::TickRecord;

/// The CSV header for `N` joints: `t_s, q1.., qd1.., qdd1.., tau1.., e1.., ed1..,
/// s1.., w_hat, theta_r<rule>_j<joint>.., state` (`state`: the side's mode,
/// MODEL §7a: `tracking`, `resuming`, `link_lost` or `faulted`).
pub fn header<const N: usize>() -> Vec<String> {
    let mut h = vec!["t_s".to_string()];
    for name in ["q", "qd", "qdd", "tau", "e", "ed", "s"] {
        h.extend((1..=N).map(|j| format!("{name}{j}")));
    }
    h.push("w_hat".into());
    for r in 1..=RULES {
        h.extend((1..=N).map(|j| format!("theta_r{r}_j{j}")));
    }
    h.push("state".into());
    h
}

/// Writes tick records as CSV rows. Floats use the shortest representation that
/// reads back to the same `f64` (so identical runs give identical bytes); NaN
/// marks a quantity the controller does not have (`s`, `w_hat`, `theta` of the
/// baselines). Rows hold only numbers, which never need CSV quoting, so they are
/// formatted straight into the buffer (the header goes through the csv crate).
#[allow(missing_debug_implementations)] // ryu::Buffer has no Debug.
pub struct RecordWriter {
    path: PathBuf,
    out: BufWriter<File>,
    buf: ryu::Buffer,
    line: Vec<u8>,
}

impl RecordWriter {
    /// Creates `path` and writes the header.
    pub fn create<const N: usize>(path: &Path) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut hdr = csv::Writer::from_writer(Vec::new());
        hdr.write_record(header::<N>())?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(&hdr.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?)?;
        Ok(Self { path: path.to_owned(), out, buf: ryu::Buffer::new(), line: Vec::with_capacity(1024) })
    }

    /// Appends one row (formatted into a line buffer, then one write).
    pub fn write<const N: usize>(&mut self, r: &TickRecord<N>) -> Result<()> {
        let Self { out, buf, path, line } = self;
        line.clear();
        let mut field = |x: f64| {
            line.extend_from_slice(buf.format(x).as_bytes());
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
        line.extend_from_slice(r.mode.name().as_bytes());
        line.push(b'\n');
        out.write_all(line).with_context(|| format!("writing {}", path.display()))
    }

    /// Flushes everything to disk.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.path.display()))
    }
}

/// A fresh directory `runs/<UTC timestamp>-<label>` (suffixed `-2`, `-3`, … if taken).
pub fn fresh_run_dir(label: &str) -> Result<PathBuf> {
    let fmt = time::macros::format_description!("[year][month][day]-[hour][minute][second]");
    let stamp = time::OffsetDateTime::now_utc().format(&fmt).context("formatting the time")?;
    let base = PathBuf::from("runs").join(format!("{stamp}-{label}"));
    let mut dir = base.clone();
    let mut n = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{n}", base.display()));
        n += 1;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}
