//! The profile format: raw TOML (`deny_unknown_fields`), validated into
//! [`Profile`], with errors that name the field, the value and what is allowed.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::trace::Trace;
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
    /// A replayed trace (replaces delay, jitter and loss), a function of the
    /// send time (MODEL §2, "Traces").
    pub trace: Option<Trace>,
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
        if let Some(trace) = &self.trace {
            return trace.rows().iter().map(|r| r.delay_s).fold(0.0, f64::max);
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
        let file = format!("<{name}>");
        let de = toml::Deserializer::parse(text).map_err(|e| ProfileError::Syntax {
            file: file.clone(),
            path: ".".into(),
            message: e.to_string(),
        })?;
        let raw: RawProfile = serde_path_to_error::deserialize(de).map_err(|e| {
            let (path, message) =
                crate::scenario::diagnose::explain(text, &e.path().to_string(), e.inner().to_string().trim());
            ProfileError::Syntax { file: file.clone(), path, message }
        })?;
        validate(raw, name, base_dir).map_err(|errors| ProfileError::Invalid { file, errors })
    }

    /// Loads a profile by library name ([`library`]) or file path (a name
    /// ending in `.toml` or holding a `/`).
    pub fn load(name_or_path: &str) -> Result<Self, ProfileError> {
        if let Some(text) = built_in_text(name_or_path) {
            return Self::from_toml_str(text, name_or_path, Path::new(BUILT_IN_DIR))
                .map_err(|e| e.in_file(&format!("{name_or_path} (built-in library)")));
        }
        let path = library_path(name_or_path);
        let text = std::fs::read_to_string(&path).map_err(|e| ProfileError::Io {
            path: path.display().to_string(),
            message: if e.kind() == std::io::ErrorKind::NotFound {
                match library_dir() {
                    Some(d) if !is_file(name_or_path) && !d.is_dir() => {
                        format!("no such profile: the library {} is not a directory", library())
                    }
                    _ => format!(
                        "no such profile; the library ({}) has: {}",
                        library(),
                        library_names().join(", ")
                    ),
                }
            } else {
                e.to_string()
            },
        })?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("profile").to_string();
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_toml_str(&text, &stem, &dir).map_err(|e| e.in_file(&path.display().to_string()))
    }

    /// The profile's TOML text: its file's, or the built-in library's.
    pub fn text_of(name_or_path: &str) -> Result<String, ProfileError> {
        if let Some(text) = built_in_text(name_or_path) {
            return Ok(text.to_string());
        }
        let path = library_path(name_or_path);
        std::fs::read_to_string(&path)
            .map_err(|e| ProfileError::Io { path: path.display().to_string(), message: e.to_string() })
    }
}

/// True if `name_or_path` names a file (ends in `.toml` or holds a `/`)
/// rather than a library profile.
fn is_file(name_or_path: &str) -> bool {
    let p = Path::new(name_or_path);
    p.extension().is_some_and(|e| e == "toml") || p.components().count() > 1
}

/// A library name's text when the library is the built-in one.
fn built_in_text(name_or_path: &str) -> Option<&'static str> {
    if is_file(name_or_path) || library() != Library::BuiltIn {
        return None;
    }
    BUILT_IN.iter().find(|(n, _)| *n == name_or_path).map(|(_, t)| *t)
}

/// The file of a profile: the path itself, or `<library>/<name>.toml`.
fn library_path(name_or_path: &str) -> PathBuf {
    match library() {
        Library::Dir { path, .. } if !is_file(name_or_path) => path.join(format!("{name_or_path}.toml")),
        Library::BuiltIn if !is_file(name_or_path) => {
            PathBuf::from(format!("{name_or_path} (built-in library)"))
        }
        _ => PathBuf::from(name_or_path),
    }
}

/// The shipped library, built into every `teleop` (the last place
/// [`library`] looks): name and TOML text.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("as-is", include_str!("../../../profiles/as-is.toml")),
    ("congested-ramp", include_str!("../../../profiles/congested-ramp.toml")),
    ("geo-satellite", include_str!("../../../profiles/geo-satellite.toml")),
    ("lan", include_str!("../../../profiles/lan.toml")),
    ("paper", include_str!("../../../profiles/paper.toml")),
    ("trace-replay", include_str!("../../../profiles/trace-replay.toml")),
    ("wan-jitter", include_str!("../../../profiles/wan-jitter.toml")),
    ("wifi-lossy", include_str!("../../../profiles/wifi-lossy.toml")),
];

/// The built-in library's trace files, by the path its profiles give.
const BUILT_IN_TRACES: &[(&str, &str)] =
    &[("traces/example.csv", include_str!("../../../profiles/traces/example.csv"))];

/// The base directory that stands for the built-in library.
const BUILT_IN_DIR: &str = "<built-in>";

/// Where the profile library is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Library {
    /// A directory of `<name>.toml` files.
    Dir {
        /// The directory.
        path: PathBuf,
        /// How it was found.
        found: &'static str,
    },
    /// The copy built into this `teleop`.
    BuiltIn,
}

impl std::fmt::Display for Library {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Dir { path, found } => write!(f, "{} ({found})", path.display()),
            Self::BuiltIn => write!(f, "the copy built into this teleop (no profiles directory found)"),
        }
    }
}

/// The profile library: `$TELEOP_PROFILES` if set; else a `profiles`
/// directory beside the binary (`<bin>/profiles`, `<bin>/../share/teleop/profiles`,
/// or, for a binary in a cargo build tree `target/[<triple>/]<profile>/`, the
/// workspace's `profiles/`); else the copy built into the binary. Never the
/// directory the binary was built in, which an installed binary may not have.
pub fn library() -> Library {
    if let Some(dir) = std::env::var_os("TELEOP_PROFILES") {
        return Library::Dir { path: PathBuf::from(dir), found: "$TELEOP_PROFILES" };
    }
    let exe = std::env::current_exe().ok().and_then(|p| p.canonicalize().ok());
    if let Some(bin) = exe.as_deref().and_then(Path::parent) {
        // Test binaries live one level deeper, in target/<profile>/deps.
        let target = bin.ancestors().take(4).find(|a| a.file_name().is_some_and(|n| n == "target"));
        let mut candidates = vec![
            (bin.join("profiles"), "beside the binary"),
            (bin.join("../share/teleop/profiles"), "beside the binary"),
        ];
        if let Some(t) = target.and_then(Path::parent) {
            candidates.push((t.join("profiles"), "the workspace of the binary's cargo build tree"));
        }
        for (dir, found) in candidates {
            if dir.join("paper.toml").is_file() {
                let path = dir.canonicalize().unwrap_or(dir);
                return Library::Dir { path, found };
            }
        }
    }
    Library::BuiltIn
}

/// The library's directory, if it is one (`None`: the built-in copy).
pub fn library_dir() -> Option<PathBuf> {
    match library() {
        Library::Dir { path, .. } => Some(path),
        Library::BuiltIn => None,
    }
}

/// The names of the library's profiles, sorted.
pub fn library_names() -> Vec<String> {
    let Some(dir) = library_dir() else {
        return BUILT_IN.iter().map(|(n, _)| n.to_string()).collect();
    };
    let mut names: Vec<String> = std::fs::read_dir(dir)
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
    #[error("profile {file}: at {path}: {message}")]
    Syntax {
        /// The file (`<name>` for text that came from no file).
        file: String,
        /// Dotted path.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// Values out of range.
    #[error("profile {file}: {} invalid field(s):\n  {}", errors.len(), errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid {
        /// The file (`<name>` for text that came from no file).
        file: String,
        /// Every invalid field.
        errors: Vec<FieldError>,
    },
}

impl ProfileError {
    /// The same error naming `file`.
    pub fn in_file(self, file: &str) -> Self {
        match self {
            Self::Syntax { path, message, .. } => Self::Syntax { file: file.into(), path, message },
            Self::Invalid { errors, .. } => Self::Invalid { file: file.into(), errors },
            io => io,
        }
    }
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
    // Braces: a unit variant of an internally tagged enum takes any keys.
    None {},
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
        None | Some(RawLoss::None {}) => Loss::None,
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
        Some(t) => match read_trace(base_dir, &t.path)
            .and_then(|text| Trace::parse(&text, t.looped.unwrap_or(false)))
        {
            Ok(trace) => Some(trace),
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

/// The text of a trace file, relative to `base_dir` (or of the built-in library).
fn read_trace(base_dir: &Path, relative: &str) -> Result<String, String> {
    if base_dir == Path::new(BUILT_IN_DIR) {
        return BUILT_IN_TRACES
            .iter()
            .find(|(p, _)| *p == relative)
            .map(|(_, t)| (*t).to_string())
            .ok_or_else(|| format!("a trace of the built-in library ({relative} is not one)"));
    }
    let path = base_dir.join(relative);
    std::fs::read_to_string(&path).map_err(|e| format!("a readable trace CSV ({}: {e})", path.display()))
}
