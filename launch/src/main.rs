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
    // A run or a soak supervises processes and must outlive a closed pipe (see
    // `teleop_launch::console`); the other commands end quietly on one.
    if !matches!(cli.command, Command::Process(_) | Command::Run(_) | Command::Soak(_)) {
        quiet_on_closed_pipe();
    }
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

/// `teleop … | head` ends quietly, as Unix tools do, instead of panicking on the
/// first write to the closed pipe (Rust ignores SIGPIPE by default). Not in the
/// runtime processes: their loops must never die of a signal.
#[allow(unsafe_code)]
fn quiet_on_closed_pipe() {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: SIG_DFL installs no handler code; called once at start-up on the
    // main thread before any other thread exists.
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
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
