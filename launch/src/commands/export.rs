//! `teleop export DIR --mcap FILE`: a run's or a simulation's recording as
//! MCAP (`teleop_record::mcap`).

use std::process::ExitCode;

use anyhow::Result;
use teleop_record::mcap::{check_destination, export};

use crate::cli::ExportArgs;

/// `teleop export DIR --mcap FILE`.
pub fn run(args: &ExportArgs) -> Result<ExitCode> {
    check_destination(&args.dir, &args.mcap, args.force)?;
    let stats = export(&args.dir, &args.mcap)?;
    for (topic, n) in &stats.messages {
        crate::console::out(&format!("{topic:<14} {n:>9} messages"));
    }
    crate::console::out(&format!("wrote {}", args.mcap.display()));
    Ok(ExitCode::SUCCESS)
}
