//! `teleop`: launch, simulate, and report. See `teleop --help`.

use std::process::ExitCode;

use clap::Parser;
use teleop_launch::cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => teleop_launch::sim_cmd::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("teleop: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
