//! `teleop`: launch, simulate, and report. See `teleop --help`.

use std::process::ExitCode;

use clap::Parser;
use teleop_launch::cli::{Cli, Command};

/// Every thread's allocations are counted (one thread-local increment each), so
/// the runtime loops can prove they allocate nothing after start-up.
#[global_allocator]
static ALLOC: teleop_common::alloc_count::CountingAllocator = teleop_common::alloc_count::CountingAllocator;

fn main() -> ExitCode {
    // SIGPIPE stays ignored (Rust's default): a closed or full stdout is a
    // write error that `teleop_launch::console` ignores, so no command panics
    // or dies of a signal on one, and each keeps its own exit code.
    let cli = Cli::parse();
    match cli.command {
        Command::Sim(args) => report(teleop_launch::sim_cmd::run(&args)),
        Command::Run(args) => report(teleop_launch::run_cmd::run(&args)),
        Command::Soak(args) => report(teleop_launch::soak::run(&args)),
        Command::Report(r) => report(teleop_launch::report_cmd::run(&r.dir)),
        Command::Sweep(s) => report(teleop_launch::sweep::run(&s)),
        Command::Paper(p) => report(teleop_launch::paper_cmd::run(&p.out, p.force)),
        Command::Profile(p) => report(teleop_launch::profile_cmd::run(&p).map(|()| ExitCode::SUCCESS)),
        Command::Export(e) => report(teleop_launch::mcap_export::run(&e)),
        Command::Watch(w) => report(teleop_launch::watch::run(&w)),
        Command::Iox2Config(c) => report(teleop_launch::iox2_config::run(&c)),
        Command::Merge(m) => report(teleop_launch::run_cmd::merge(&m)),
        Command::Process(p) => teleop_launch::process_cmd::run(&p),
    }
}

fn report(result: anyhow::Result<ExitCode>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            teleop_launch::console::err(&format!("teleop: error: {e:#}"));
            ExitCode::from(2)
        }
    }
}
