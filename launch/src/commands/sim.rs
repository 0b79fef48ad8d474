//! `teleop sim`.

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::SimArgs;
use crate::simulate::{print_results, run_quiet};

/// `teleop sim`: runs, then prints the comparison table, each side's state time
/// line where it left tracking, and where the results are. Exit code 1 if a run
/// faulted (a side caught a non-finite value), 0 with a warning line after link
/// losses that all resumed.
pub fn run(args: &SimArgs) -> Result<ExitCode> {
    let (sc, summaries, out) = run_quiet(args)?;
    if args.mcap {
        if out.join(teleop_record::dir::SUMMARY).exists() {
            crate::results::export_mcap_beside(&out)?;
        } else {
            for d in teleop_record::mcap::run_dirs(&out) {
                crate::results::export_mcap_beside(&d)?;
            }
        }
    }
    Ok(print_results(&sc, &summaries, &out))
}
