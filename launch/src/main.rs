//! `teleop`: launch, simulate, and report. See `teleop --help`.

use std::process::ExitCode;

use clap::Parser;
use teleop_launch::cli::{Cli, Command};

/// Every thread's allocations are counted (one thread-local increment each), so
/// the runtime loops can prove they allocate nothing after start-up.
#[global_allocator]
static ALLOC: teleop_common::alloc_count::CountingAllocator = teleop_common::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Sim(args) => report(teleop_launch::sim_cmd::run(&args).map(|()| ExitCode::SUCCESS)),
        Command::Run(args) => report(teleop_launch::run_cmd::run(&args)),
        Command::Soak(args) => report(teleop_launch::soak_cmd::run(&args)),
        Command::Report(r) => report(teleop_launch::soak_cmd::report(&r.dir)),
        Command::Profile(p) => report(teleop_launch::profile_cmd::run(&p).map(|()| ExitCode::SUCCESS)),
        Command::Process(p) => teleop_launch::process_cmd::run(&p),
    }
}

fn report(result: anyhow::Result<ExitCode>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("teleop: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
