//! What the launcher starts: a [`Part`] of the run.

use teleop_common::control::Role;
use teleop_common::vocab::Process;
use teleop_runtime::wire::{BRIDGE_CODE, plant_from_code, process_from_code};

/// What the launcher starts: one of the three processes, (on a host of a run
/// across two hosts) the bridge, or a side's outside plant when the scenario
/// has Teleop launch it (`[<side>.plant] launch`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// Master, slave or channel.
    Process(Process),
    /// The bridge to the other host (`teleop_bridge`).
    Bridge,
    /// The outside plant of this side (the mirror, `teleop plant`).
    Plant(Role),
}

impl Part {
    /// `master`, `slave`, `channel`, `bridge`, `master-plant` or `slave-plant`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Process(p) => p.name(),
            Self::Bridge => "bridge",
            Self::Plant(Role::Master) => "master-plant",
            Self::Plant(Role::Slave) => "slave-plant",
        }
    }

    /// The process, if it is one of the three.
    pub fn process(self) -> Option<Process> {
        match self {
            Self::Process(p) => Some(p),
            Self::Bridge | Self::Plant(_) => None,
        }
    }

    /// Who sent a status (`Status::process`).
    pub fn of_code(code: u32) -> Option<Self> {
        if code == BRIDGE_CODE {
            return Some(Self::Bridge);
        }
        process_from_code(code).map(Self::Process).or_else(|| plant_from_code(code).map(Self::Plant))
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Part {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bridge" => Ok(Self::Bridge),
            "master-plant" => Ok(Self::Plant(Role::Master)),
            "slave-plant" => Ok(Self::Plant(Role::Slave)),
            other => other.parse::<Process>().map(Self::Process).map_err(|_| {
                format!("{other:?}: allowed: master, slave, channel, bridge, master-plant or slave-plant")
            }),
        }
    }
}
