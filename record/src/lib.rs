//! The run directory as a library (issue 24): what every Teleop command reads
//! from or writes to a directory of results goes through here.
//!
//! - [`dir`]: the [`dir::RunDir`], every file name, a directory's
//!   [`dir::Kind`], the logs of each process including its restarts, the one
//!   atomic write, fresh directories and disk checks.
//! - [`logs`]: the telemetry log readers (side, channel).
//! - [`timing`]: loop timing and channel statistics from the logs.
//! - [`timeliness`]: on-time samples and stall episodes (MODEL §7 Real time).
//! - [`network`]: the network segments a run went through (MODEL §6).
//! - [`summary`]: the summary model (`summary.json`) and its text tables.
//! - [`hosts`]: `bridge.json`, a host's bridge's report.
//! - [`rows`]: `master.csv` and `slave.csv`.
//! - [`mcap`]: a run's or a simulation's recording as MCAP.
//! - [`soak`]: `soak.json`, the soak's analysis of its logs, cyclictest's
//!   results beside it, and its tables.
//! - [`sweep`]: a sweep's spec, its points' results and its tables.
//! - [`provenance`]: a run's copy of its scenario and record of its profiles.
//! - [`outcome`]: how a run ended and its exit code.
//! - [`convert`]: the summary builder.

pub mod convert;
pub mod dir;
pub mod foxglove;
pub mod hosts;
pub mod logs;
pub mod mcap;
pub mod network;
pub mod outcome;
pub mod provenance;
pub mod rows;
pub mod soak;
pub mod summary;
pub mod sweep;
pub mod timeliness;
pub mod timing;
