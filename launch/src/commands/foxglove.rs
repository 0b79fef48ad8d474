//! `teleop foxglove`: a live run served to Foxglove (`crate::foxglove`).

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::FoxgloveArgs;

/// `teleop foxglove`.
pub fn run(args: &FoxgloveArgs) -> Result<ExitCode> {
    crate::foxglove::run(args)
}
