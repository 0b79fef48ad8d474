//! `teleop watch`: the live terminal monitor (`crate::watch`).

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::WatchArgs;

/// `teleop watch`.
pub fn run(args: &WatchArgs) -> Result<ExitCode> {
    crate::watch::run(args)
}
