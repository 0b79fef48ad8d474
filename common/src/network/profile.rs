//! The profile format: raw TOML (`deny_unknown_fields`), validated into
//! [`Profile`], with errors that name the field, the value and what is allowed.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::scenario::FieldError;

/// The base delay before jitter.
#[derive(Debug, Clone, PartialEq)]
pub enum BaseDelay {
    /// Always `s` seconds.
    Constant(f64),
    /// `mean + amplitude sin(2π t / period + phase)` (s).
    Sinusoid {
        /// Mean (s).
        mean_s: f64,
        /// Amplitude (s).
        amplitude_s: f64,
        /// Period (s).
        period_s: f64,
        /// Phase (rad).
        phase_rad: f64,
    },
    /// Piecewise-linear in the sample's send time: `(t_s, delay_s)` points,
    /// held flat before the first and after the last.
    Schedule(Vec<(f64, f64)>),
}

impl BaseDelay {
    /// The delay (s) for a sample sent at `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        match self {
            Self::Constant(d) => *d,
            Self::Sinusoid { mean_s, amplitude_s, period_s, phase_rad } => {
                mean_s + amplitude_s * (2.0 * std::f64::consts::PI * t_s / period_s + phase_rad).sin()
            }
            Self::Schedule(points) => {
                let i = points.partition_point(|p| p.0 <= t_s);
                if i == 0 {
                    points[0].1
                } else if i == points.len() {
                    points[i - 1].1
                } else {
                    let ((t0, d0), (t1, d1)) = (points[i - 1], points[i]);
                    d0 + (d1 - d0) * (t_s - t0) / (t1 - t0)
                }
            }
        }
    }
}

/// netem's jitter distributions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JitterDistribution {
    /// Uniform on `[-jitter, +jitter]` (netem's default): standard deviation `jitter/√3`.
    Uniform,
    /// Normal with standard deviation `jitter`.
    Normal,
    /// Pareto (shape 5; netem's table has 3, see `model.rs`), shifted and scaled
    /// to mean 0 and standard deviation `jitter`: a heavy right tail.
    Pareto,
    /// netem's pareto-normal, `(3 pareto + normal)` standardised: mean 0, sd `jitter`.
    Paretonormal,
}

/// Jitter around the base delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jitter {
    /// The distribution.
    pub distribution: JitterDistribution,
    /// netem's jitter parameter (s): the half-width for uniform, the standard
    /// deviation for the others.
    pub jitter_s: f64,
    /// Correlation with the previous sample's jitter, in `[0, 1)`. Applied as an
    /// AR(1) process `y = ρ y_prev + √(1-ρ²) x`, which keeps the configured mean
    /// and standard deviation (netem's own correlation shrinks the deviation) and
    /// gives a lag-1 autocorrelation of `ρ`.
    pub correlation: f64,
}

impl Jitter {
    /// The standard deviation the jitter has (s).
    pub fn std_dev_s(&self) -> f64 {
        match self.distribution {
            JitterDistribution::Uniform => self.jitter_s / 3f64.sqrt(),
            _ => self.jitter_s,
        }
    }
}

/// Which samples are lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// None.
    None,
    /// Each sample independently with probability `p`.
    Bernoulli {
        /// Loss probability.
        p: f64,
    },
    /// netem's `gemodel p r 1-h 1-k`: a good and a bad state; `p` = P(good → bad),
    /// `r` = P(bad → good), `1-h` = loss probability in bad, `1-k` in good.
    GilbertElliott {
        /// P(good → bad).
        p: f64,
        /// P(bad → good).
        r: f64,
        /// Loss probability in the bad state.
        one_minus_h: f64,
        /// Loss probability in the good state.
        one_minus_k: f64,
    },
}

impl Loss {
    /// The stationary loss rate.
    pub fn expected_rate(&self) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::Bernoulli { p } => p,
            Self::GilbertElliott { p, r, one_minus_h, one_minus_k } => {
                if p + r == 0.0 {
                    one_minus_k
                } else {
                    (p * one_minus_h + r * one_minus_k) / (p + r)
                }
            }
        }
    }

    /// The mean length of a run of consecutive losses (samples), where it has a
    /// closed form: Bernoulli `1/(1-p)`; Gilbert (`1-h = 1`, `1-k = 0`) `1/r`.
    pub fn expected_burst(&self) -> Option<f64> {
        match *self {
            Self::None => None,
            Self::Bernoulli { p } => (p < 1.0).then(|| 1.0 / (1.0 - p)),
            Self::GilbertElliott { r, one_minus_h, one_minus_k, .. } => {
                (one_minus_h == 1.0 && one_minus_k == 0.0 && r > 0.0).then(|| 1.0 / r)
            }
        }
    }
}

/// Whether jitter may reorder samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ordering {
    /// A sample never overtakes an older one: its release is at least the previous
    /// release (the default).
    Fifo,
    /// Jitter may reorder; the receiver ignores a sample older than one it used.
    Free,
}

/// One row of a delay trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// When it was measured (s), for reference.
    pub t_s: f64,
    /// One-way delay (s).
    pub delay_s: f64,
    /// Whether that packet was lost.
    pub lost: bool,
}

/// A validated delay profile for one direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Its name (file stem or `name` key).
    pub name: String,
    /// One line for `teleop profile list`.
    pub description: String,
    /// The base delay.
    pub delay: BaseDelay,
    /// Jitter, if any.
    pub jitter: Option<Jitter>,
    /// Loss.
    pub loss: Loss,
    /// Probability that a sample is delivered twice.
    pub duplicate: f64,
    /// Ordering.
    pub ordering: Ordering,
    /// A replayed trace (replaces delay, jitter and loss), and whether it loops.
    pub trace: Option<(Vec<TraceRow>, bool)>,
    /// The seed of every random draw.
    pub seed: u64,
}

impl Profile {
    /// A constant delay, nothing else: MODEL §2's network.
    pub fn constant(name: &str, delay_s: f64) -> Self {
        Self {
            name: name.into(),
            description: format!("constant {} ms", delay_s * 1e3),
            delay: BaseDelay::Constant(delay_s),
            jitter: None,
            loss: Loss::None,
            duplicate: 0.0,
            ordering: Ordering::Fifo,
            trace: None,
            seed: 0,
        }
    }

    /// An upper estimate of the delays this profile gives (s): the largest base
    /// delay plus six jitter deviations, or the trace's largest. Sizes queues.
    pub fn max_delay_s(&self) -> f64 {
        if let Some((rows, _)) = &self.trace {
            return rows.iter().map(|r| r.delay_s).fold(0.0, f64::max);
        }
        let base = match &self.delay {
            BaseDelay::Constant(d) => *d,
            BaseDelay::Sinusoid { mean_s, amplitude_s, .. } => mean_s + amplitude_s,
            BaseDelay::Schedule(points) => points.iter().map(|p| p.1).fold(0.0, f64::max),
        };
        base + self.jitter.map_or(0.0, |j| 6.0 * j.std_dev_s())
    }

    /// True if every sample gets the same delay and none is lost or duplicated.
    pub fn is_constant(&self) -> Option<f64> {
        match (&self.delay, &self.jitter, self.loss, self.duplicate, &self.trace) {
            (BaseDelay::Constant(d), None, Loss::None, 0.0, None) => Some(*d),
            _ => None,
        }
    }

    /// Parses and validates profile text; relative trace paths resolve against
    /// `base_dir`. `name` is used when the text has no `name` key.
    pub fn from_toml_str(text: &str, name: &str, base_dir: &Path) -> Result<Self, ProfileError> {
        let de = toml::Deserializer::parse(text)
            .map_err(|e| ProfileError::Syntax { path: ".".into(), message: e.to_string() })?;
        let raw: RawProfile = serde_path_to_error::deserialize(de).map_err(|e| ProfileError::Syntax {
            path: e.path().to_string(),
            message: e.inner().to_string().trim().to_string(),
        })?;
        validate(raw, name, base_dir).map_err(ProfileError::Invalid)
    }

    /// Loads a profile by library name (`profiles/<name>.toml`) or file path.
    pub fn load(name_or_path: &str) -> Result<Self, ProfileError> {
        let as_path = PathBuf::from(name_or_path);
        let path = if as_path.extension().is_some_and(|e| e == "toml") || as_path.components().count() > 1 {
            as_path
        } else {
            library_dir().join(format!("{name_or_path}.toml"))
        };
        let text = std::fs::read_to_string(&path).map_err(|e| ProfileError::Io {
            path: path.display().to_string(),
            message: if e.kind() == std::io::ErrorKind::NotFound {
                format!("no such profile; the library has: {}", library_names().join(", "))
            } else {
                e.to_string()
            },
        })?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("profile").to_string();
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_toml_str(&text, &stem, &dir)
    }
}

/// The shipped library: `profiles/` at the workspace root (or `$TELEOP_PROFILES`).
pub fn library_dir() -> PathBuf {
    std::env::var_os("TELEOP_PROFILES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("profiles"))
}

/// The names of the library's profiles, sorted.
pub fn library_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(library_dir())
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension().is_some_and(|x| x == "toml"))
                .then(|| p.file_stem()?.to_str().map(String::from))
                .flatten()
        })
        .collect();
    names.sort();
    names
}

/// Why a profile was refused.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("profile {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// Not TOML, an unknown key, or a wrong type.
    #[error("profile: at {path}: {message}")]
    Syntax {
        /// Dotted path.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// Values out of range.
    #[error("profile: {} invalid field(s):\n  {}", .0.len(), .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid(Vec<FieldError>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: Option<String>,
    description: Option<String>,
    seed: Option<u64>,
    ordering: Option<Ordering>,
    duplicate: Option<f64>,
    delay: Option<RawDelay>,
    jitter: Option<RawJitter>,
    loss: Option<RawLoss>,
    trace: Option<RawTrace>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
enum RawDelay {
    Constant { ms: f64 },
    Sinusoid { mean_ms: f64, amplitude_ms: f64, period_s: f64, phase_rad: Option<f64> },
    Schedule { points: Vec<(f64, f64)> },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJitter {
    distribution: JitterDistribution,
    jitter_ms: f64,
    correlation: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
enum RawLoss {
    None,
    Bernoulli { p: f64 },
    GilbertElliott { p: f64, r: f64, one_minus_h: Option<f64>, one_minus_k: Option<f64> },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrace {
    path: String,
    #[serde(rename = "loop")]
    looped: Option<bool>,
}

/// The longest delay a profile may give (ms): `scenario::limits::MAX_DELAY_S`.
const MAX_DELAY_MS: f64 = crate::scenario::limits::MAX_DELAY_S * 1e3;

fn validate(raw: RawProfile, name: &str, base_dir: &Path) -> Result<Profile, Vec<FieldError>> {
    let mut errors = Vec::new();
    fn check(errors: &mut Vec<FieldError>, path: &str, v: f64, ok: bool, allowed: &str) {
        if !ok || !v.is_finite() {
            errors.push(FieldError {
                path: path.into(),
                value: crate::scenario::short_number(v),
                allowed: allowed.into(),
            });
        }
    }
    let delay = match raw.delay {
        None => BaseDelay::Constant(0.0),
        Some(RawDelay::Constant { ms }) => {
            check(
                &mut errors,
                "delay.ms",
                ms,
                (0.0..=MAX_DELAY_MS).contains(&ms),
                "a delay from 0 to 60000 ms",
            );
            BaseDelay::Constant(ms * 1e-3)
        }
        Some(RawDelay::Sinusoid { mean_ms, amplitude_ms, period_s, phase_rad }) => {
            check(
                &mut errors,
                "delay.mean_ms",
                mean_ms,
                (0.0..=MAX_DELAY_MS).contains(&mean_ms),
                "a delay from 0 to 60000 ms",
            );
            check(
                &mut errors,
                "delay.amplitude_ms",
                amplitude_ms,
                (0.0..=mean_ms).contains(&amplitude_ms),
                "0 <= amplitude_ms <= mean_ms (the delay stays >= 0)",
            );
            check(&mut errors, "delay.period_s", period_s, period_s > 0.0, "a finite period > 0 s");
            let phase = phase_rad.unwrap_or(0.0);
            check(&mut errors, "delay.phase_rad", phase, true, "a finite number");
            BaseDelay::Sinusoid {
                mean_s: mean_ms * 1e-3,
                amplitude_s: amplitude_ms * 1e-3,
                period_s,
                phase_rad: phase,
            }
        }
        Some(RawDelay::Schedule { points }) => {
            if points.is_empty() {
                errors.push(FieldError {
                    path: "delay.points".into(),
                    value: "[]".into(),
                    allowed: "at least one [t_s, delay_ms] point".into(),
                });
            }
            for (i, (t, d)) in points.iter().enumerate() {
                let ok_t = t.is_finite() && (i == 0 || *t > points[i - 1].0);
                if !(ok_t && d.is_finite() && (0.0..=MAX_DELAY_MS).contains(d)) {
                    errors.push(FieldError {
                        path: format!("delay.points[{i}]"),
                        value: format!("[{t}, {d}]"),
                        allowed: "[t_s, delay_ms] with t_s increasing and delay_ms from 0 to 60000".into(),
                    });
                }
            }
            BaseDelay::Schedule(points.into_iter().map(|(t, d)| (t, d * 1e-3)).collect())
        }
    };
    let jitter = raw.jitter.map(|j| {
        let rho = j.correlation.unwrap_or(0.0);
        check(
            &mut errors,
            "jitter.jitter_ms",
            j.jitter_ms,
            (0.0..=MAX_DELAY_MS).contains(&j.jitter_ms),
            "a jitter from 0 to 60000 ms",
        );
        check(&mut errors, "jitter.correlation", rho, (0.0..1.0).contains(&rho), "a correlation in [0, 1)");
        Jitter { distribution: j.distribution, jitter_s: j.jitter_ms * 1e-3, correlation: rho }
    });
    let prob = "a probability in [0, 1]";
    let loss = match raw.loss {
        None | Some(RawLoss::None) => Loss::None,
        Some(RawLoss::Bernoulli { p }) => {
            check(&mut errors, "loss.p", p, (0.0..=1.0).contains(&p), prob);
            Loss::Bernoulli { p }
        }
        Some(RawLoss::GilbertElliott { p, r, one_minus_h, one_minus_k }) => {
            let (h, k) = (one_minus_h.unwrap_or(1.0), one_minus_k.unwrap_or(0.0));
            check(&mut errors, "loss.p", p, (0.0..=1.0).contains(&p), prob);
            check(&mut errors, "loss.r", r, (0.0..=1.0).contains(&r), prob);
            check(&mut errors, "loss.one_minus_h", h, (0.0..=1.0).contains(&h), prob);
            check(&mut errors, "loss.one_minus_k", k, (0.0..=1.0).contains(&k), prob);
            Loss::GilbertElliott { p, r, one_minus_h: h, one_minus_k: k }
        }
    };
    let duplicate = raw.duplicate.unwrap_or(0.0);
    check(&mut errors, "duplicate", duplicate, (0.0..=1.0).contains(&duplicate), prob);
    let trace = match raw.trace {
        None => None,
        Some(t) => match read_trace(&base_dir.join(&t.path)) {
            Ok(rows) => Some((rows, t.looped.unwrap_or(false))),
            Err(msg) => {
                errors.push(FieldError {
                    path: "trace.path".into(),
                    value: format!("{:?}", t.path),
                    allowed: msg,
                });
                None
            }
        },
    };
    if errors.is_empty() {
        Ok(Profile {
            name: raw.name.unwrap_or_else(|| name.to_string()),
            description: raw.description.unwrap_or_default(),
            delay,
            jitter,
            loss,
            duplicate,
            ordering: raw.ordering.unwrap_or(Ordering::Fifo),
            trace,
            seed: raw.seed.unwrap_or(0),
        })
    } else {
        Err(errors)
    }
}

/// Reads a trace CSV: a header, then `t_s, delay_ms[, lost]` rows (`lost` is 0/1
/// or true/false).
fn read_trace(path: &Path) -> Result<Vec<TraceRow>, String> {
    let file =
        std::fs::File::open(path).map_err(|e| format!("a readable trace CSV ({}: {e})", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).flexible(true).from_reader(file);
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
    if rows.is_empty() {
        return Err("a trace with at least one row".into());
    }
    Ok(rows)
}
