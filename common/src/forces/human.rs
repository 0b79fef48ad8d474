//! The operator's scripted torque `F_h(t)` on the master (MODEL §1, §8), as the
//! scenario describes it; `teleop-master` evaluates it.

use std::io::Read;

use crate::plant::Joints;

/// The human torque profile applied to the master's joints.
#[derive(Debug, Clone, PartialEq)]
pub enum HumanTorque<const N: usize> {
    /// No operator: `F_h = 0`.
    None,
    /// The paper's push (MODEL §8): `F_h = A (1 - cos(2π t / T))` on every joint for
    /// `0 <= t <= T`, else 0. With `A = 10 N m`, `T = 6 s` this is
    /// `10 (1 - cos(π t / 3))`, peaking at 20 N m at `t = 3 s`.
    Paper {
        /// `A` (N m). Paper: 10.
        amplitude_nm: f64,
        /// `T` (s). Paper: 6.
        duration_s: f64,
    },
    /// A constant torque per joint (N m).
    Constant(Joints<N>),
    /// `before` until `at_s`, then `after` (N m per joint).
    Step {
        /// Switch time (s).
        at_s: f64,
        /// Torque before the switch (N m).
        before_nm: Joints<N>,
        /// Torque from the switch on (N m).
        after_nm: Joints<N>,
    },
    /// `offset + amplitude sin(2π f t + phase)` per joint.
    Sinusoid {
        /// Amplitude per joint (N m).
        amplitude_nm: Joints<N>,
        /// Frequency (Hz).
        frequency_hz: f64,
        /// Phase (rad).
        phase_rad: f64,
        /// Offset per joint (N m).
        offset_nm: Joints<N>,
    },
    /// Piecewise-linear interpolation of a table, usually read from a CSV file.
    Table(PiecewiseLinear<N>),
    /// Another profile repeated every `period_s` (a soak replays the scenario's
    /// push for as long as it runs): `F_h(t) = inner(t mod period)`.
    Periodic {
        /// The repeated profile.
        inner: Box<HumanTorque<N>>,
        /// The repetition period (s), > 0.
        period_s: f64,
    },
}

impl<const N: usize> HumanTorque<N> {
    /// The paper's profile (MODEL §8).
    pub fn paper() -> Self {
        Self::Paper { amplitude_nm: 10.0, duration_s: 6.0 }
    }
}

/// Errors reading a piecewise-linear torque table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file could not be read or is not CSV.
    #[error("row {row}: {message}")]
    Malformed {
        /// 1-based data row (0 for the header or the file as a whole).
        row: usize,
        /// What is wrong.
        message: String,
    },
}

/// A piecewise-linear function of time, held at its first value before the first
/// point and at its last value after the last one.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseLinear<const N: usize> {
    t_s: Vec<f64>,
    values: Vec<Joints<N>>,
}

impl<const N: usize> PiecewiseLinear<N> {
    /// Builds a table from strictly increasing, finite times and finite values.
    pub fn new(t_s: Vec<f64>, values: Vec<Joints<N>>) -> Result<Self, TableError> {
        let bad = |row: usize, message: String| TableError::Malformed { row, message };
        if t_s.is_empty() || t_s.len() != values.len() {
            return Err(bad(0, "the table needs at least one row".into()));
        }
        for (i, (t, v)) in t_s.iter().zip(&values).enumerate() {
            if !t.is_finite() || v.iter().any(|x| !x.is_finite()) {
                return Err(bad(i + 1, "every value must be a finite number".into()));
            }
            if i > 0 && *t <= t_s[i - 1] {
                return Err(bad(i + 1, format!("time {t} s is not after the previous row's")));
            }
        }
        Ok(Self { t_s, values })
    }

    /// Reads CSV with a header row and columns `t_s, tau_1, …, tau_N` (N m), or
    /// `t_s, tau` to apply one torque to every joint.
    pub fn from_csv<R: Read>(reader: R) -> Result<Self, TableError> {
        let bad = |row: usize, message: String| TableError::Malformed { row, message };
        let mut rdr = csv::ReaderBuilder::new().has_headers(true).trim(csv::Trim::All).from_reader(reader);
        let mut t_s = Vec::new();
        let mut values = Vec::new();
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 1;
            let rec = rec.map_err(|e| bad(row, e.to_string()))?;
            let cols: Vec<f64> = rec
                .iter()
                .map(|c| c.parse::<f64>().map_err(|_| bad(row, format!("'{c}' is not a number"))))
                .collect::<Result<_, _>>()?;
            let v = match cols.len() {
                2 => Joints::<N>::repeat(cols[1]),
                n if n == N + 1 => Joints::<N>::from_iterator(cols[1..].iter().copied()),
                n => {
                    return Err(bad(
                        row,
                        format!(
                            "{n} columns; expected 2 (t_s, tau) or {} (t_s and one torque per joint)",
                            N + 1
                        ),
                    ));
                }
            };
            t_s.push(cols[0]);
            values.push(v);
        }
        Self::new(t_s, values)
    }

    /// The first row (1-based) with a value beyond `±limit` (or not finite), and that value.
    pub fn first_beyond(&self, limit: f64) -> Option<(usize, f64)> {
        self.values.iter().enumerate().find_map(|(i, v)| {
            v.iter().copied().find(|x| !(x.is_finite() && x.abs() <= limit)).map(|x| (i + 1, x))
        })
    }

    /// The interpolated value at `t` (binary search: bounded work, no allocation).
    #[inline]
    pub fn eval(&self, t: f64) -> Joints<N> {
        let i = self.t_s.partition_point(|&ti| ti <= t);
        if i == 0 {
            return self.values[0];
        }
        if i == self.t_s.len() {
            return self.values[i - 1];
        }
        let (t0, t1) = (self.t_s[i - 1], self.t_s[i]);
        let w = (t - t0) / (t1 - t0);
        self.values[i - 1] * (1.0 - w) + self.values[i] * w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_holds_ends() {
        let csv = "t_s,tau1,tau2\n0,0,0\n1,2,4\n";
        let t = PiecewiseLinear::<2>::from_csv(csv.as_bytes()).expect("valid table");
        assert_eq!(t.eval(-1.0)[0], 0.0);
        assert!((t.eval(0.5)[1] - 2.0).abs() < 1e-12);
        assert_eq!(t.eval(5.0)[0], 2.0);
    }

    #[test]
    fn malformed_tables_are_refused_with_the_row() {
        let e = PiecewiseLinear::<2>::from_csv("t,tau\n0,1\n0,2\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("row 2"), "{e}");
        let e = PiecewiseLinear::<2>::from_csv("t,tau\n0,x\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("'x' is not a number"), "{e}");
        assert!(PiecewiseLinear::<2>::from_csv("t,tau\n".as_bytes()).is_err());
    }
}
