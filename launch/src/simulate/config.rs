//! `sim.json` ([`SimConfig`]: what a `teleop sim` ran, so that `teleop report`
//! can run it again) and `--controller` ([`ControllerChoice`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_common::control::ControllerKind;

use crate::cli::SimArgs;

/// `--controller`: `scenario` keeps the file's choice per side (the master
/// and the slave may use different laws), `all` gives the six, a kind puts it
/// on both sides. Written to `sim.json` as that word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerChoice {
    /// The scenario's own, per side.
    Scenario,
    /// Each of the six, one directory each.
    All,
    /// One law on both sides.
    One(ControllerKind),
}

impl ControllerChoice {
    /// `--controller ARG`.
    pub fn parse(arg: &str) -> Result<Self> {
        match arg {
            "scenario" => Ok(Self::Scenario),
            "all" => Ok(Self::All),
            k => Ok(Self::One(
                k.parse::<ControllerKind>()
                    .map_err(|e| anyhow::anyhow!("--controller: {e}, scenario or all"))?,
            )),
        }
    }

    /// `scenario`, `all` or the kind's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Scenario => "scenario",
            Self::All => "all",
            Self::One(k) => k.name(),
        }
    }

    /// The runs it asks for: `None` keeps the scenario's laws.
    pub fn kinds(self) -> Vec<Option<ControllerKind>> {
        match self {
            Self::Scenario => vec![None],
            Self::All => ControllerKind::ALL.iter().copied().map(Some).collect(),
            Self::One(k) => vec![Some(k)],
        }
    }
}

impl serde::Serialize for ControllerChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for ControllerChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// The runs `--controller ARG` asks for ([`ControllerChoice`]).
pub fn controllers(arg: &str) -> Result<Vec<Option<ControllerKind>>> {
    ControllerChoice::parse(arg).map(ControllerChoice::kinds)
}

/// `sim.json`: what a `teleop sim` ran (the scenario file, the command line's
/// overrides, `--controller`), so that `teleop report DIR` can run it again.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimConfig {
    /// Scenario file (absolute); the paper's when `None`.
    pub scenario: Option<PathBuf>,
    /// The command line's changes to the scenario.
    pub overrides: teleop_common::scenario::Overrides,
    /// `--controller`: `scenario`, `all` or a kind.
    pub controller: ControllerChoice,
    /// Figures and `report.html` (off with `--no-plots`).
    #[serde(default = "yes")]
    pub plots: bool,
    /// The simulation's run id (`teleop_common::run_id`), in each
    /// `summary.json` too; empty in a `sim.json` written before run ids.
    #[serde(default)]
    pub run_id: String,
    /// When the simulation started (ns since 1970 UTC): its tick 0's
    /// wall-clock instant, `summary.json`'s `started_unix_ns`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_unix_ns: Option<u64>,
    /// SHA-256 of the scenario file's text as it ran; its copy is
    /// `DIR/scenario.toml` ([`super::SCENARIO_COPY`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_sha256: Option<String>,
}

fn yes() -> bool {
    true
}

/// The file [`SimConfig`] is written to in a simulation's directory.
pub const SIM_CONFIG_FILE: &str = teleop_record::dir::SIM_CONFIG;

impl SimConfig {
    /// The configuration of `teleop sim ARGS`, its `--controller` parsed.
    pub fn of(args: &SimArgs, controller: ControllerChoice) -> Self {
        let scenario =
            args.scenario.scenario.as_ref().map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone()));
        Self {
            scenario,
            overrides: args.scenario.overrides(),
            controller,
            plots: !args.no_plots,
            run_id: teleop_common::run_id::new_run_id(),
            started_unix_ns: Some(teleop_common::run_id::unix_now_ns()),
            scenario_sha256: None,
        }
    }

    /// Reads `dir/sim.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(SIM_CONFIG_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}: not a sim configuration", path.display()))
    }
}
