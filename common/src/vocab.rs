//! The words every crate shares: the three processes of a run, the two
//! directions of the network (MODEL §2), how ticks are paced, and maps keyed by
//! processes and directions, so that no code indexes them by number or compares
//! their names as strings.

use std::fmt;
use std::ops::{Index, IndexMut};
use std::str::FromStr;

use bincode::{Decode, Encode};
use serde::{Deserialize, Serialize};

use crate::control::Role;

/// The three processes of a run.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Encode, Decode, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Process {
    /// The master side: the operator's arm and its controller.
    Master,
    /// The slave side: the remote arm and its controller.
    Slave,
    /// The delay-injecting channel between them.
    Channel,
}

impl Process {
    /// All three, in start order (the channel first, so both sides find it).
    pub const ALL: [Self; 3] = [Self::Channel, Self::Master, Self::Slave];

    /// `"master"`, `"slave"` or `"channel"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
            Self::Channel => "channel",
        }
    }

    /// The side this process runs, if it is one.
    pub fn role(self) -> Option<Role> {
        match self {
            Self::Master => Some(Role::Master),
            Self::Slave => Some(Role::Slave),
            Self::Channel => None,
        }
    }
}

impl From<Role> for Process {
    fn from(role: Role) -> Self {
        match role {
            Role::Master => Self::Master,
            Role::Slave => Self::Slave,
        }
    }
}

impl fmt::Display for Process {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Process {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("{s:?}: allowed: master, slave, channel"))
    }
}

/// Which way a sample travels (MODEL §2): master → slave takes `T_m`, slave →
/// master `T_s`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Encode, Decode, Serialize, Deserialize,
)]
pub enum Direction {
    /// Master to slave (`T_m`).
    #[serde(rename = "m2s")]
    MasterToSlave,
    /// Slave to master (`T_s`).
    #[serde(rename = "s2m")]
    SlaveToMaster,
}

impl Direction {
    /// Both, master → slave first.
    pub const ALL: [Self; 2] = [Self::MasterToSlave, Self::SlaveToMaster];

    /// `m2s` or `s2m`.
    pub fn name(self) -> &'static str {
        match self {
            Self::MasterToSlave => "m2s",
            Self::SlaveToMaster => "s2m",
        }
    }

    /// The side that publishes into this direction.
    pub fn sender(self) -> Role {
        match self {
            Self::MasterToSlave => Role::Master,
            Self::SlaveToMaster => Role::Slave,
        }
    }

    /// The side this direction delivers to.
    pub fn receiver(self) -> Role {
        match self {
            Self::MasterToSlave => Role::Slave,
            Self::SlaveToMaster => Role::Master,
        }
    }

    /// The direction `role` publishes into.
    pub fn from_sender(role: Role) -> Self {
        match role {
            Role::Master => Self::MasterToSlave,
            Role::Slave => Self::SlaveToMaster,
        }
    }

    /// The direction that delivers to `role`.
    pub fn to_receiver(role: Role) -> Self {
        Self::from_sender(role).reverse()
    }

    /// The other direction.
    pub fn reverse(self) -> Self {
        match self {
            Self::MasterToSlave => Self::SlaveToMaster,
            Self::SlaveToMaster => Self::MasterToSlave,
        }
    }
}

impl fmt::Display for Direction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Direction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|d| d.name() == s).ok_or_else(|| format!("{s:?}: allowed: m2s, s2m"))
    }
}

/// How a run's ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Encode, Decode, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// CLOCK_MONOTONIC, absolute deadlines `epoch + k · period`.
    #[default]
    Realtime,
    /// Lockstep: each tick runs when the channel grants it, as fast as the
    /// machine allows; bit-identical to `teleop sim`.
    Virtual,
}

impl ClockMode {
    /// `realtime` or `virtual`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Virtual => "virtual",
        }
    }
}

impl fmt::Display for ClockMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(Self::Realtime),
            "virtual" => Ok(Self::Virtual),
            _ => Err(format!("{s:?}: allowed: realtime, virtual")),
        }
    }
}

/// One value per process, serialised as `{"master": …, "slave": …, "channel": …}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PerProcess<T> {
    /// The master's.
    pub master: T,
    /// The slave's.
    pub slave: T,
    /// The channel's.
    pub channel: T,
}

impl<T> PerProcess<T> {
    /// A value for each process from `f`.
    pub fn from_fn(mut f: impl FnMut(Process) -> T) -> Self {
        Self { master: f(Process::Master), slave: f(Process::Slave), channel: f(Process::Channel) }
    }

    /// Each process with its value, master, slave, channel.
    pub fn iter(&self) -> impl Iterator<Item = (Process, &T)> {
        [(Process::Master, &self.master), (Process::Slave, &self.slave), (Process::Channel, &self.channel)]
            .into_iter()
    }
}

impl<T> Index<Process> for PerProcess<T> {
    type Output = T;
    fn index(&self, p: Process) -> &T {
        match p {
            Process::Master => &self.master,
            Process::Slave => &self.slave,
            Process::Channel => &self.channel,
        }
    }
}

impl<T> IndexMut<Process> for PerProcess<T> {
    fn index_mut(&mut self, p: Process) -> &mut T {
        match p {
            Process::Master => &mut self.master,
            Process::Slave => &mut self.slave,
            Process::Channel => &mut self.channel,
        }
    }
}

/// One value per side, serialised as `{"master": …, "slave": …}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PerRole<T> {
    /// The master's.
    pub master: T,
    /// The slave's.
    pub slave: T,
}

impl<T> PerRole<T> {
    /// A value for each side from `f`.
    pub fn from_fn(mut f: impl FnMut(Role) -> T) -> Self {
        Self { master: f(Role::Master), slave: f(Role::Slave) }
    }

    /// Each side with its value, master first.
    pub fn iter(&self) -> impl Iterator<Item = (Role, &T)> {
        [(Role::Master, &self.master), (Role::Slave, &self.slave)].into_iter()
    }
}

impl<T> Index<Role> for PerRole<T> {
    type Output = T;
    fn index(&self, r: Role) -> &T {
        match r {
            Role::Master => &self.master,
            Role::Slave => &self.slave,
        }
    }
}

impl<T> IndexMut<Role> for PerRole<T> {
    fn index_mut(&mut self, r: Role) -> &mut T {
        match r {
            Role::Master => &mut self.master,
            Role::Slave => &mut self.slave,
        }
    }
}

/// One value per direction, serialised as `{"m2s": …, "s2m": …}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PerDirection<T> {
    /// Master → slave.
    pub m2s: T,
    /// Slave → master.
    pub s2m: T,
}

impl<T> PerDirection<T> {
    /// A value for each direction from `f`.
    pub fn from_fn(mut f: impl FnMut(Direction) -> T) -> Self {
        Self { m2s: f(Direction::MasterToSlave), s2m: f(Direction::SlaveToMaster) }
    }

    /// Each direction with its value, master → slave first.
    pub fn iter(&self) -> impl Iterator<Item = (Direction, &T)> {
        [(Direction::MasterToSlave, &self.m2s), (Direction::SlaveToMaster, &self.s2m)].into_iter()
    }

    /// Each direction with its value, mutably.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (Direction, &mut T)> {
        [(Direction::MasterToSlave, &mut self.m2s), (Direction::SlaveToMaster, &mut self.s2m)].into_iter()
    }
}

impl<T> Index<Direction> for PerDirection<T> {
    type Output = T;
    fn index(&self, d: Direction) -> &T {
        match d {
            Direction::MasterToSlave => &self.m2s,
            Direction::SlaveToMaster => &self.s2m,
        }
    }
}

impl<T> IndexMut<Direction> for PerDirection<T> {
    fn index_mut(&mut self, d: Direction) -> &mut T {
        match d {
            Direction::MasterToSlave => &mut self.m2s,
            Direction::SlaveToMaster => &mut self.s2m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_know_their_ends() {
        for d in Direction::ALL {
            assert_eq!(Direction::from_sender(d.sender()), d);
            assert_eq!(Direction::to_receiver(d.receiver()), d);
            assert_ne!(d.sender(), d.receiver());
            assert_eq!(d.name().parse::<Direction>(), Ok(d));
        }
    }

    #[test]
    fn names_parse_back_and_bad_ones_say_what_is_allowed() {
        for p in Process::ALL {
            assert_eq!(p.name().parse::<Process>(), Ok(p));
        }
        assert!("Master".parse::<Process>().unwrap_err().contains("allowed"));
        assert_eq!("virtual".parse::<ClockMode>(), Ok(ClockMode::Virtual));
        assert!("wall".parse::<ClockMode>().is_err());
    }

    #[test]
    fn typed_maps_serialise_by_name() {
        let d = PerDirection { m2s: 1, s2m: 2 };
        assert_eq!(serde_json::to_string(&d).unwrap(), r#"{"m2s":1,"s2m":2}"#);
        assert_eq!(d[Direction::SlaveToMaster], 2);
        let p = PerProcess::from_fn(|p| p.name().len());
        assert_eq!(p[Process::Channel], 7);
        assert_eq!(serde_json::to_string(&Direction::MasterToSlave).unwrap(), r#""m2s""#);
    }
}
