//! The `teleop` command line, as a library so that tests and benchmarks can call
//! its pieces. `main.rs` only wires [`cli::Cli`] to the subcommands.

pub mod baseline;
pub mod cli;
pub mod console;
pub mod figures;
pub mod iox2_config;
pub mod live;
pub mod mcap_export;
pub mod pages;
pub mod paper_cmd;
pub mod plots;
pub mod process_cmd;
pub mod profile_cmd;
pub mod report_cmd;
pub mod run_cmd;
pub mod sim_cmd;
pub mod soak;
pub mod sweep;
pub mod watch;
