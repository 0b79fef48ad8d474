//! A recorded delay trace replayed as a function of time (MODEL §2, "Traces").
//!
//! A trace is rows of `t_s, delay_ms[, lost]` with `t_s` strictly increasing.
//! The sample a sender sends at run time `t` (its tick time) gets the trace's
//! value at trace time `t_0 + t`, `t_0` the first row's time: the delay
//! linearly interpolated between the two rows around it (held flat after the
//! last row, as a schedule is), and `lost` held from the row at or before it
//! (a lost measurement stands for its whole interval). A looped trace repeats
//! with period `t_n − t_0 + h`, `h` the last spacing: the first row follows the
//! last one `h` later, and the delay is interpolated across that seam too. So a
//! trace recorded one row per 100 ms replays at its recorded pace whatever the
//! run's rate.

/// One row of a delay trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// When it was measured (s, the trace's own time).
    pub t_s: f64,
    /// One-way delay (s).
    pub delay_s: f64,
    /// Whether that packet was lost.
    pub lost: bool,
}

/// A validated trace: at least one row, times finite, ≥ 0 and strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    rows: Vec<TraceRow>,
    looped: bool,
}

/// The longest delay a trace may give (ms): `scenario::limits::MAX_DELAY_S`.
const MAX_DELAY_MS: f64 = crate::scenario::limits::MAX_DELAY_S * 1e3;

impl Trace {
    /// A trace of `rows`, checked as [`Trace::parse`] checks a file's.
    pub fn new(rows: Vec<TraceRow>, looped: bool) -> Result<Self, String> {
        if rows.is_empty() {
            return Err("a trace with at least one row after the header".into());
        }
        for (i, r) in rows.iter().enumerate() {
            let row = i + 1;
            if !(r.t_s.is_finite() && r.t_s >= 0.0) {
                return Err(format!("t_s finite and >= 0; row {row} has t_s = {}", r.t_s));
            }
            if !(r.delay_s.is_finite() && (0.0..=MAX_DELAY_MS * 1e-3).contains(&r.delay_s)) {
                return Err(format!("delays from 0 to 60000 ms; row {row} has {} ms", r.delay_s * 1e3));
            }
            if let Some(prev) = i.checked_sub(1).map(|p| rows[p])
                && r.t_s <= prev.t_s
            {
                return Err(format!(
                    "t_s strictly increasing (a trace is a function of time); row {row} has t_s = {} after {} \
                     in row {i}",
                    r.t_s, prev.t_s
                ));
            }
        }
        Ok(Self { rows, looped })
    }

    /// Reads trace CSV text: a header `t_s,delay_ms[,lost]` (required: a first
    /// row of numbers is refused, not silently skipped), then rows of numbers;
    /// `lost` is 0/1 or true/false.
    pub fn parse(text: &str, looped: bool) -> Result<Self, String> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .has_headers(true)
            .from_reader(text.as_bytes());
        let header = rdr.headers().map_err(|e| format!("a trace CSV ({e})"))?.clone();
        let names: Vec<&str> = header.iter().collect();
        if !matches!(names.as_slice(), ["t_s", "delay_ms"] | ["t_s", "delay_ms", "lost"]) {
            return Err(format!(
                "a header row t_s,delay_ms[,lost] first; the first row is {:?}",
                names.join(",")
            ));
        }
        let mut rows = Vec::new();
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 1;
            let rec = rec.map_err(|e| format!("a trace CSV; row {row}: {e}"))?;
            let num = |j: usize| -> Result<f64, String> {
                rec.get(j).and_then(|c| c.parse::<f64>().ok()).filter(|x| x.is_finite()).ok_or_else(|| {
                    format!(
                        "rows of t_s,delay_ms[,lost]; row {row} column {} is {:?}",
                        j + 1,
                        rec.get(j).unwrap_or("")
                    )
                })
            };
            let (t_s, delay_ms) = (num(0)?, num(1)?);
            if !(0.0..=MAX_DELAY_MS).contains(&delay_ms) {
                return Err(format!("delays from 0 to 60000 ms; row {row} has {delay_ms} ms"));
            }
            let lost = match rec.get(2) {
                None | Some("" | "0" | "false") => false,
                Some("1" | "true") => true,
                Some(x) => return Err(format!("lost as 0/1 or true/false; row {row} has {x:?}")),
            };
            rows.push(TraceRow { t_s, delay_s: delay_ms * 1e-3, lost });
        }
        Self::new(rows, looped)
    }

    /// The rows.
    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// Whether it repeats.
    pub fn looped(&self) -> bool {
        self.looped
    }

    /// The spacing after the last row: the last interval (0 for one row).
    fn last_spacing_s(&self) -> f64 {
        match self.rows.as_slice() {
            [.., a, b] => b.t_s - a.t_s,
            _ => 0.0,
        }
    }

    /// How long one pass lasts (s): `t_n − t_0 + h`.
    pub fn period_s(&self) -> f64 {
        let (first, last) = (self.rows[0].t_s, self.rows[self.rows.len() - 1].t_s);
        last - first + self.last_spacing_s()
    }

    /// The delay (s) and whether the sample is lost, for a sample sent at run
    /// time `t_s` (MODEL §2, "Traces"). Allocates nothing; `O(log rows)`.
    pub fn at(&self, t_s: f64) -> (f64, bool) {
        let rows = &self.rows;
        let n = rows.len();
        let t0 = rows[0].t_s;
        let period = self.period_s();
        let t = t_s.max(0.0);
        let tau = if self.looped && period > 0.0 { t0 + t.rem_euclid(period) } else { t0 + t };
        // The row at or before tau (tau ≥ t0, so there is one).
        let i = rows.partition_point(|r| r.t_s <= tau).saturating_sub(1);
        let here = rows[i];
        let next = if i + 1 < n {
            Some((rows[i + 1].t_s, rows[i + 1].delay_s))
        } else if self.looped && n > 1 {
            Some((here.t_s + self.last_spacing_s(), rows[0].delay_s))
        } else {
            None
        };
        let delay = match next {
            Some((t1, d1)) if t1 > here.t_s => {
                here.delay_s + (d1 - here.delay_s) * ((tau - here.t_s) / (t1 - here.t_s)).clamp(0.0, 1.0)
            }
            _ => here.delay_s,
        };
        (delay, here.lost)
    }

    /// The share of the trace's time its lost rows hold (each row holds until
    /// the next; the last for the last spacing).
    pub fn lost_share(&self) -> f64 {
        let period = self.period_s();
        if period <= 0.0 {
            return if self.rows[0].lost { 1.0 } else { 0.0 };
        }
        let h = self.last_spacing_s();
        let held = |i: usize| self.rows.get(i + 1).map_or(h, |n| n.t_s - self.rows[i].t_s);
        (0..self.rows.len()).filter(|&i| self.rows[i].lost).map(held).sum::<f64>() / period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(text: &str, looped: bool) -> Trace {
        Trace::parse(text, looped).expect("valid")
    }

    #[test]
    fn the_delay_is_interpolated_in_time_and_loss_held() {
        let t = trace("t_s,delay_ms,lost\n0,10,0\n0.1,20,1\n0.2,40,0\n", false);
        assert_eq!(t.at(0.0), (0.010, false));
        assert!((t.at(0.05).0 - 0.015).abs() < 1e-12);
        assert!(t.at(0.1).1);
        assert!(t.at(0.199).1);
        assert!((t.at(0.15).0 - 0.030).abs() < 1e-12);
        // After the last row: held.
        assert_eq!(t.at(5.0), (0.040, false));
    }

    #[test]
    fn time_starts_at_the_first_row_and_a_loop_keeps_the_spacing() {
        let t = trace("t_s,delay_ms\n100,10\n101,30\n", true);
        assert_eq!(t.period_s(), 2.0);
        assert_eq!(t.at(0.0).0, 0.010);
        assert!((t.at(0.5).0 - 0.020).abs() < 1e-12);
        // Between the last row and the first again: back down to 10 ms.
        assert!((t.at(1.5).0 - 0.020).abs() < 1e-12);
        assert!((t.at(2.0).0 - 0.010).abs() < 1e-12);
        assert!((t.at(4.5).0 - 0.020).abs() < 1e-12);
    }

    #[test]
    fn bad_traces_are_refused_naming_the_row() {
        for (text, phrase) in [
            ("0,10\n0.1,20\n", "a header row t_s,delay_ms[,lost] first; the first row is \"0,10\""),
            ("t_s,delay_ms\n", "at least one row"),
            ("t_s,delay_ms\n0,1\n0.2,1\n0.1,1\n", "row 3 has t_s = 0.1 after 0.2 in row 2"),
            ("t_s,delay_ms\n0,1\n0,1\n", "row 2 has t_s = 0 after 0"),
            ("t_s,delay_ms\n-1,1\n", "row 1 has t_s = -1"),
            ("t_s,delay_ms\n0,-5\n", "row 1 has -5 ms"),
            ("t_s,delay_ms,lost\n0,5,maybe\n", "row 1 has \"maybe\""),
        ] {
            let e = Trace::parse(text, false).expect_err(text);
            assert!(e.contains(phrase), "{text:?}: {e}");
        }
    }

    #[test]
    fn the_lost_share_is_a_share_of_time() {
        let t = trace("t_s,delay_ms,lost\n0,1,1\n0.3,1,0\n0.4,1,0\n", false);
        assert!((t.lost_share() - 0.6).abs() < 1e-12);
    }
}
