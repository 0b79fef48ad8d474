//! `teleop sweep`: `crate::sweep` (run a spec's points, merge shards).

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::SweepArgs;

/// `teleop sweep`.
pub fn run(args: &SweepArgs) -> Result<ExitCode> {
    crate::sweep::run(args)
}
