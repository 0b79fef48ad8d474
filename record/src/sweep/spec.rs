//! A sweep's spec: a base scenario, the controllers, and axes over scenario
//! fields (by their path in the scenario file) and over the delay profile's
//! parameters; expanded into points, each a scenario that validates before any
//! point runs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};
use teleop_common::control::ControllerKind;
use teleop_common::network::Profile;
use teleop_common::scenario::{PAPER_TOML, Scenario};

/// The spec file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    base: Option<String>,
    controllers: Option<Controllers>,
    mode: Option<String>,
    profile: Option<String>,
    #[serde(default)]
    axes: toml::Table,
}

/// `controllers = "all"` or a list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Controllers {
    One(String),
    Many(Vec<String>),
}

/// How the axes combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Every combination (the first axis varies slowest).
    Grid,
    /// The i-th value of every axis together (all axes the same length).
    Zip,
}

/// One axis: a path and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// `network.tm_s`, `master.controller.adaptive.k1`, or `profile.…` /
    /// `m2s.…` / `s2m.…` for a key of the delay profile (both directions or one).
    pub path: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

/// A validated spec.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The spec file's text (kept with the results: a resume must match it).
    pub text: String,
    /// Where it was (relative paths in it resolve here).
    spec_dir: PathBuf,
    /// The base scenario's file (`None`: the paper's).
    pub base: Option<PathBuf>,
    base_text: String,
    base_dir: PathBuf,
    /// The controllers (`None`: the base scenario's own, per side).
    pub controllers: Vec<Option<ControllerKind>>,
    /// Grid or zip.
    pub mode: Mode,
    /// The profile the `profile.`, `m2s.`, `s2m.` axes change.
    pub profile: Option<String>,
    profile_text: Option<(String, PathBuf)>,
    /// The axes, in the spec's order.
    pub axes: Vec<Axis>,
}

/// One point of a sweep.
#[derive(Debug, Clone)]
pub struct Point {
    /// Its index: its row in `sweep.csv`.
    pub index: usize,
    /// The value of each axis.
    pub values: Vec<toml::Value>,
    /// The controller (`None`: the base scenario's).
    pub controller: Option<ControllerKind>,
    /// Its scenario.
    pub scenario: Scenario,
}

/// Values of an axis: a list, or `{ from, to, steps }` (inclusive, evenly
/// spaced), or `{ from, to, step }`.
fn axis_values(path: &str, v: &toml::Value) -> Result<Vec<toml::Value>> {
    let num = |t: &toml::Table, k: &str| -> Result<f64> {
        match t.get(k) {
            Some(toml::Value::Float(x)) => Ok(*x),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            other => bail!("axes.\"{path}\".{k}: a number, found {other:?}"),
        }
    };
    match v {
        toml::Value::Array(a) if !a.is_empty() => Ok(a.clone()),
        toml::Value::Table(t) => {
            let (from, to) = (num(t, "from")?, num(t, "to")?);
            let integers = matches!(t.get("from"), Some(toml::Value::Integer(_)))
                && matches!(t.get("to"), Some(toml::Value::Integer(_)));
            if t.contains_key("steps") && t.contains_key("step") {
                bail!("axes.\"{path}\": step and steps together; allowed: one of them");
            }
            if let Some(k) = t.keys().find(|k| !["from", "to", "step", "steps"].contains(&k.as_str())) {
                bail!("axes.\"{path}\".{k}: unknown; allowed: from, to, and step or steps");
            }
            // `steps`: that many values evenly spaced; `step`: from, from +
            // step, … up to `to` (a value within 1e-9 steps of `to` counts:
            // 0.1 to 0.3 by 0.1 is three values, whatever the rounding).
            let (steps, step) = if t.contains_key("steps") {
                let n = num(t, "steps")?;
                if !((1.0..=10_000.0).contains(&n) && n.fract() == 0.0) {
                    bail!("axes.\"{path}\".steps = {n}: allowed: a whole number from 1 to 10000");
                }
                (n as usize, None)
            } else {
                let step = num(t, "step")?;
                let n = ((to - from) / step + 1e-9).floor() + 1.0;
                if !(step > 0.0 && n.is_finite() && (1.0..=10_000.0).contains(&n)) {
                    bail!(
                        "axes.\"{path}\".step = {step}: allowed: > 0, giving 1 to 10000 values from {from} to {to}"
                    );
                }
                (n as usize, Some(step))
            };
            let value = |i: usize| {
                let x = match step {
                    Some(step) => from + step * i as f64,
                    None if steps == 1 => from,
                    None => from + (to - from) * i as f64 / (steps - 1) as f64,
                };
                if integers && x.fract() == 0.0 {
                    toml::Value::Integer(x as i64)
                } else {
                    toml::Value::Float(x)
                }
            };
            Ok((0..steps).map(value).collect())
        }
        other => {
            bail!("axes.\"{path}\" = {other}: allowed: a non-empty list of values, or {{ from, to, steps }}")
        }
    }
}

/// Sets the dotted `path` of `table` to `value`, creating tables on the way.
fn set(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<()> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().ok_or_else(|| anyhow!("an empty axis path"))?;
    let mut t = table;
    for p in parts {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| anyhow!("{path}: {p} is a value, not a table"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

impl Spec {
    /// Reads and checks `path`: every point is built and validated now.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading sweep spec {}", path.display()))?;
        // Absolute, so that a relative `base` still resolves when the
        // results are reported or merged from elsewhere (their sweep.json
        // and spec_dir name it).
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::parse(&text, &dir).with_context(|| format!("sweep spec {}", path.display()))
    }

    /// The directory relative paths of the spec resolve against.
    pub fn dir(&self) -> &Path {
        &self.spec_dir
    }

    /// The sweep's identity: SHA-256 of the spec's, the base scenario's and
    /// the profile's texts. Every point file carries it, and `--resume` and
    /// `sweep merge` refuse points of another (a changed spec, base or
    /// profile is another sweep).
    pub fn identity(&self) -> String {
        let mut all = self.text.clone();
        all.push('\0');
        all.push_str(&self.base_text);
        all.push('\0');
        if let Some((t, _)) = &self.profile_text {
            all.push_str(t);
        }
        crate::provenance::sha256_hex(all.as_bytes())
    }

    /// Parses spec text; relative paths resolve against `dir`.
    pub fn parse(text: &str, dir: &Path) -> Result<Self> {
        let raw: RawSpec = toml::from_str(text).map_err(|e| anyhow!("{}", e.to_string().trim()))?;
        let (base, base_text, base_dir) = match &raw.base {
            Some(b) => {
                let p = dir.join(b);
                let t = std::fs::read_to_string(&p)
                    .with_context(|| format!("base = {b:?}: reading {}", p.display()))?;
                let d = p.parent().unwrap_or(Path::new(".")).to_path_buf();
                (Some(p), t, d)
            }
            None => (None, PAPER_TOML.to_string(), dir.to_path_buf()),
        };
        let listed = raw.controllers.as_ref().map(|c| match c {
            Controllers::One(s) => vec![s.clone()],
            Controllers::Many(v) => v.clone(),
        });
        let controllers = match &listed {
            None => vec![None],
            Some(list) if list.is_empty() => {
                bail!("controllers = []: allowed: one or more of nftsm, ntsm, ftsm, pd, pdd, dff, or \"all\"")
            }
            Some(list) if list.iter().any(|c| c == "all") => {
                ControllerKind::ALL.iter().copied().map(Some).collect()
            }
            Some(list) => list
                .iter()
                .map(|c| c.parse::<ControllerKind>().map(Some).map_err(|e| anyhow!("controllers: {e}")))
                .collect::<Result<_>>()?,
        };
        let mode = match raw.mode.as_deref() {
            None | Some("grid") => Mode::Grid,
            Some("zip") => Mode::Zip,
            Some(m) => bail!("mode = {m:?}: allowed: grid, zip"),
        };
        let axes: Vec<Axis> = raw
            .axes
            .iter()
            .map(|(path, v)| Ok(Axis { path: path.clone(), values: axis_values(path, v)? }))
            .collect::<Result<_>>()?;
        if mode == Mode::Zip && axes.windows(2).any(|w| w[0].values.len() != w[1].values.len()) {
            let lens: Vec<String> =
                axes.iter().map(|a| format!("{} has {}", a.path, a.values.len())).collect();
            bail!("mode = \"zip\" needs axes of one length: {}", lens.join(", "));
        }
        let profile_axes =
            axes.iter().any(|a| ["profile.", "m2s.", "s2m."].iter().any(|p| a.path.starts_with(p)));
        let profile_text = match (&raw.profile, profile_axes) {
            (Some(p), _) => {
                // A file is found beside the spec, as `base` is; a name in the library.
                let is_file = p.ends_with(".toml") || p.contains('/');
                let source = if is_file { dir.join(p).display().to_string() } else { p.clone() };
                let text = Profile::text_of(&source).map_err(|e| anyhow!("profile = {p:?}: {e}"))?;
                let pdir = if is_file {
                    dir.join(p).parent().unwrap_or(Path::new(".")).to_path_buf()
                } else {
                    teleop_common::network::library_dir().unwrap_or_default()
                };
                Some((text, pdir))
            }
            (None, true) => bail!(
                "axes over a profile's keys (profile.…, m2s.…, s2m.…) need `profile = \"NAME\"`, the profile they change"
            ),
            (None, false) => None,
        };
        let spec = Self {
            text: text.to_string(),
            spec_dir: dir.to_path_buf(),
            base,
            base_text,
            base_dir,
            controllers,
            mode,
            profile: raw.profile.clone(),
            profile_text,
            axes,
        };
        let n = spec.len();
        if n > 1_000_000 {
            bail!("{n} points: allowed: at most 1000000 (split the sweep, or use --shard)");
        }
        spec.check_axes_matter()?;
        Ok(spec)
    }

    /// Validates the points at `indices` (those a run will run, before any
    /// runs): a bad one is refused naming it.
    pub fn validate(&self, indices: &[usize]) -> Result<()> {
        let k = self.controllers.len();
        let mut last = None;
        for &i in indices {
            let c = i / k;
            if last != Some(c) {
                self.scenario_of(c).with_context(|| format!("point {}", self.describe(c)))?;
                last = Some(c);
            }
        }
        Ok(())
    }

    /// An axis that changes nothing is refused: its points would be labelled
    /// by values that did not run (the spec's `profile =` replaces the base's
    /// network delays; `controllers =` sets each side's controller kind).
    /// In a grid each axis is moved alone from its first value to its second,
    /// for the first controller; zip axes move together and are not told apart.
    fn check_axes_matter(&self) -> Result<()> {
        if self.mode == Mode::Zip || self.axes.is_empty() {
            return self.validate(&[0]);
        }
        let first = self.point(0).with_context(|| format!("point {}", self.describe(0)))?;
        let first = format!("{:?}", first.scenario);
        let mut stride = 1;
        let k = self.controllers.len();
        for a in self.axes.iter().rev() {
            if a.values.len() > 1 {
                let moved =
                    self.point(stride * k).with_context(|| format!("point {}", self.describe(stride)))?;
                if format!("{:?}", moved.scenario) == first {
                    let why = if self.profile.is_some() && a.path.starts_with("network.") {
                        format!(
                            ": the spec's profile = {:?} replaces the base's network delays; sweep the \
                             profile's keys (profile.…, m2s.…, s2m.…) instead",
                            self.profile.as_deref().unwrap_or("")
                        )
                    } else if a.path.ends_with(".controller.kind") || a.path.ends_with("controller") {
                        ": the spec's controllers = … sets each side's controller; list them there"
                            .to_string()
                    } else {
                        String::new()
                    };
                    bail!(
                        "axes.\"{}\": moving it from {} to {} changes nothing in the scenario{why}; allowed: an \
                         axis the points differ by",
                        a.path,
                        a.values[0],
                        a.values[1]
                    );
                }
            }
            stride *= a.values.len();
        }
        Ok(())
    }

    /// Combinations of axis values (before controllers).
    pub fn combinations(&self) -> usize {
        match (self.mode, self.axes.first()) {
            (_, None) => 1,
            (Mode::Zip, Some(a)) => a.values.len(),
            (Mode::Grid, _) => self.axes.iter().map(|a| a.values.len()).product(),
        }
    }

    /// Points: combinations × controllers.
    pub fn len(&self) -> usize {
        self.combinations() * self.controllers.len()
    }

    /// True for a sweep of no point (never: a spec has at least one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axis values of combination `c`.
    pub fn values(&self, c: usize) -> Vec<toml::Value> {
        match self.mode {
            Mode::Zip => self.axes.iter().map(|a| a.values[c].clone()).collect(),
            Mode::Grid => {
                let mut rest = c;
                let mut out = vec![toml::Value::Integer(0); self.axes.len()];
                for (i, a) in self.axes.iter().enumerate().rev() {
                    out[i] = a.values[rest % a.values.len()].clone();
                    rest /= a.values.len();
                }
                out
            }
        }
    }

    fn describe(&self, c: usize) -> String {
        let v = self.values(c);
        self.axes.iter().zip(v).map(|(a, v)| format!("{} = {v}", a.path)).collect::<Vec<_>>().join(", ")
    }

    /// The scenario of combination `c` (before the controller is set).
    fn scenario_of(&self, c: usize) -> Result<Scenario> {
        let mut table: toml::Table =
            toml::from_str(&self.base_text).map_err(|e| anyhow!("the base scenario: {e}"))?;
        let mut profile: Option<toml::Table> = match &self.profile_text {
            Some((t, _)) => Some(toml::from_str(t).map_err(|e| anyhow!("the profile: {e}"))?),
            None => None,
        };
        let mut profile_m2s = profile.clone();
        let mut profile_s2m = profile.take();
        for (a, v) in self.axes.iter().zip(self.values(c)) {
            if let Some(k) = a.path.strip_prefix("profile.") {
                for p in [&mut profile_m2s, &mut profile_s2m].into_iter().flatten() {
                    set(p, k, v.clone())?;
                }
            } else if let Some(k) = a.path.strip_prefix("m2s.") {
                profile_m2s.as_mut().map(|p| set(p, k, v.clone())).transpose()?;
            } else if let Some(k) = a.path.strip_prefix("s2m.") {
                profile_s2m.as_mut().map(|p| set(p, k, v.clone())).transpose()?;
            } else {
                set(&mut table, &a.path, v)?;
            }
        }
        if profile_m2s.is_some() {
            // The profile replaces the base's constant delays.
            if let Some(n) = table.get_mut("network").and_then(toml::Value::as_table_mut) {
                n.remove("tm_s");
                n.remove("ts_s");
                n.remove("m2s");
                n.remove("s2m");
            }
        }
        let text = toml::to_string(&table).map_err(|e| anyhow!("{e}"))?;
        let mut sc = Scenario::from_toml_str(&text, "sweep point", &self.base_dir)?;
        if let (Some(name), Some((_, pdir))) = (&self.profile, &self.profile_text) {
            for (dir_profile, slot) in
                [(profile_m2s, &mut sc.network.m2s), (profile_s2m, &mut sc.network.s2m)]
            {
                if let Some(t) = dir_profile {
                    let text = toml::to_string(&t).map_err(|e| anyhow!("{e}"))?;
                    let stem = Path::new(name).file_stem().and_then(|s| s.to_str()).unwrap_or(name);
                    *slot = Some(Profile::from_toml_str(&text, stem, pdir)?);
                }
            }
        }
        Ok(sc)
    }

    /// Point `index`.
    pub fn point(&self, index: usize) -> Result<Point> {
        let (c, k) = (index / self.controllers.len(), index % self.controllers.len());
        let controller = self.controllers[k];
        let mut scenario = self.scenario_of(c)?;
        if let Some(kind) = controller {
            scenario = scenario.with_controller(kind);
        }
        Ok(Point { index, values: self.values(c), controller, scenario })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_varies_its_first_axis_slowest_and_a_range_is_inclusive() {
        let spec = Spec::parse(
            "controllers = [\"nftsm\", \"pd\"]\n[axes]\n\"network.tm_s\" = [0.1, 0.3]\n\"network.ts_s\" = { from = 0.1, to = 0.5, steps = 3 }\n",
            Path::new("."),
        )
        .expect("spec");
        assert_eq!((spec.combinations(), spec.len()), (6, 12));
        let p = spec.point(3).expect("point");
        // Combination 1 (tm 0.1, ts 0.3), second controller.
        assert_eq!(p.controller, Some(ControllerKind::PPlusD));
        assert_eq!((p.scenario.network.tm_s, p.scenario.network.ts_s), (0.1, 0.30000000000000004));
        assert_eq!(spec.point(11).expect("last").scenario.network.tm_s, 0.3);
    }

    #[test]
    fn a_bad_point_is_refused_naming_it_before_anything_runs() {
        let e = Spec::parse("[axes]\n\"network.tm_s\" = [0.1, -1.0]\n", Path::new(".")).expect_err("refused");
        let msg = format!("{e:#}");
        assert!(msg.contains("point network.tm_s = -1") && msg.contains("network.tm_s = -1"), "{msg}");
        let e =
            Spec::parse("mode = \"zip\"\n[axes]\na = [1, 2]\nb = [1]\n", Path::new(".")).expect_err("zip");
        assert!(format!("{e:#}").contains("one length"), "{e:#}");
        let e =
            Spec::parse("[axes]\n\"profile.jitter.jitter_ms\" = [1]\n", Path::new(".")).expect_err("profile");
        assert!(format!("{e:#}").contains("need `profile"), "{e:#}");
    }

    #[test]
    fn profile_axes_change_the_profile_of_both_directions() {
        let spec = Spec::parse(
            "profile = \"wan-jitter\"\n[axes]\n\"profile.jitter.jitter_ms\" = [0.0, 8.0]\n\"profile.seed\" = { from = 1, to = 3, steps = 3 }\n",
            Path::new("."),
        )
        .expect("spec");
        assert_eq!(spec.len(), 6);
        let p = spec.point(5).expect("point");
        let m2s = p.scenario.network.m2s.as_ref().expect("m2s profile");
        assert_eq!(m2s.seed, 3);
        assert!((m2s.jitter.expect("jitter").jitter_s - 0.008).abs() < 1e-12);
        assert_eq!(p.scenario.network.s2m.as_ref().expect("s2m").seed, 3);
    }

    #[test]
    fn a_step_range_reaches_its_end_and_keeps_its_step() {
        let spec =
            Spec::parse("[axes]\n\"network.tm_s\" = { from = 0.1, to = 0.3, step = 0.1 }\n", Path::new("."))
                .expect("spec");
        let v: Vec<f64> = spec.axes[0].values.iter().map(|v| v.as_float().expect("float")).collect();
        assert_eq!(v.len(), 3, "{v:?}");
        assert!((v[2] - 0.3).abs() < 1e-12, "{v:?}");
        let spec =
            Spec::parse("[axes]\n\"network.tm_s\" = { from = 0.0, to = 1.0, step = 0.3 }\n", Path::new("."))
                .expect("spec");
        let v: Vec<f64> = spec.axes[0].values.iter().map(|v| v.as_float().expect("float")).collect();
        assert!((v[1] - 0.3).abs() < 1e-12 && v.len() == 4, "{v:?}");
        let e = Spec::parse(
            "[axes]\n\"network.tm_s\" = { from = 0.1, to = 0.3, step = 0.1, steps = 3 }\n",
            Path::new("."),
        )
        .expect_err("both");
        assert!(format!("{e:#}").contains("step and steps together"), "{e:#}");
    }

    #[test]
    fn an_axis_the_spec_overrides_is_refused_naming_why() {
        let e = Spec::parse("profile = \"lan\"\n[axes]\n\"network.tm_s\" = [0.1, 0.3]\n", Path::new("."))
            .expect_err("overridden by the profile");
        let msg = format!("{e:#}");
        assert!(msg.contains("axes.\"network.tm_s\": moving it from 0.1 to 0.3 changes nothing"), "{msg}");
        assert!(msg.contains("profile = \"lan\" replaces"), "{msg}");
        let e = Spec::parse(
            "controllers = [\"nftsm\", \"dff\"]\n[axes]\n\"master.controller.kind\" = [\"pd\", \"ntsm\"]\n",
            Path::new("."),
        )
        .expect_err("overridden by controllers");
        assert!(format!("{e:#}").contains("controllers = … sets"), "{e:#}");
    }
}
