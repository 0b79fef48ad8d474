//! What the launcher starts: a [`Part`] of the run.

use teleop_common::vocab::Process;
use teleop_runtime::wire::{BRIDGE_CODE, process_from_code};

/// What the launcher starts: one of the three processes, or (on a host of a
/// run across two hosts) the bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// Master, slave or channel.
    Process(Process),
    /// The bridge to the other host (`teleop_bridge`).
    Bridge,
}

impl Part {
    /// `master`, `slave`, `channel` or `bridge`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Process(p) => p.name(),
            Self::Bridge => "bridge",
        }
    }

    /// The process, if it is one of the three.
    pub fn process(self) -> Option<Process> {
        match self {
            Self::Process(p) => Some(p),
            Self::Bridge => None,
        }
    }

    /// Who sent a status (`Status::process`).
    pub fn of_code(code: u32) -> Option<Self> {
        if code == BRIDGE_CODE { Some(Self::Bridge) } else { process_from_code(code).map(Self::Process) }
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
            other => other
                .parse::<Process>()
                .map(Self::Process)
                .map_err(|_| format!("{other:?}: allowed: master, slave, channel or bridge")),
        }
    }
}
