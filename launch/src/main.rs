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
    teleop_viz::set_warning_sink(teleop_launch::console::err);
    let cli = Cli::parse();
    match cli.command {
        Command::Sim(args) => report(teleop_launch::commands::sim::run(&args)),
        Command::Run(args) => report(teleop_launch::commands::run::run(&args)),
        Command::Soak(args) => report(teleop_launch::commands::soak::run(&args)),
        Command::Report(r) => report(teleop_launch::commands::report::run(&r.dir)),
        Command::Sweep(s) => report(teleop_launch::commands::sweep::run(&s)),
        Command::Paper(p) => report(teleop_launch::commands::paper::run(&p.out, p.force)),
        Command::Profile(p) => report(teleop_launch::commands::profile::run(&p).map(|()| ExitCode::SUCCESS)),
        Command::Export(e) => report(teleop_launch::commands::export::run(&e)),
        Command::Watch(w) => report(teleop_launch::commands::watch::run(&w)),
        Command::Iox2Config(c) => report(teleop_launch::commands::iox2_config::run(&c)),
        Command::Merge(m) => report(teleop_launch::commands::merge::run(&m)),
        Command::Plant(p) => report(teleop_launch::commands::plant::run(&p)),
        Command::Foxglove(f) => report(teleop_launch::commands::foxglove::run(&f)),
        Command::Keys(k) => report(teleop_launch::commands::keys::run(&k)),
        Command::Process(p) => teleop_launch::commands::process::run(&p),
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
