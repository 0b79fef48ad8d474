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
        crate::console::out(&format!("{topic:<19} {n:>9} messages"));
    }
    for note in &stats.notes {
        crate::console::err(&format!("note: {note}"));
    }
    crate::console::out(&format!(
        "wrote {} (protobuf, Foxglove schemas; tick 0 at {} ns since 1970)",
        args.mcap.display(),
        stats.started_unix_ns
    ));
    Ok(ExitCode::SUCCESS)
}
