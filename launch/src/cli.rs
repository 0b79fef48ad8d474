//! The command line (clap derive), one struct per subcommand.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Teleop: bilateral teleoperation with the adaptive fuzzy NFTSM controller over
/// delayed links.
#[derive(Debug, Parser)]
#[command(name = "teleop", version, about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run both sides in one process in virtual time (the reference run).
    Sim(SimArgs),
}

/// `teleop sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Scenario file (TOML); the paper's experiment when left out.
    pub scenario: Option<PathBuf>,
    /// Controller on both sides: nftsm, ntsm, ftsm, pd, pdd, dff, or all (each of
    /// the six into its own sub-directory, with a comparison table).
    #[arg(long, default_value = "scenario")]
    pub controller: String,
    /// Delay master -> slave T_m (s), overriding the scenario.
    #[arg(long, allow_negative_numbers = true)]
    pub tm: Option<f64>,
    /// Delay slave -> master T_s (s), overriding the scenario.
    #[arg(long, allow_negative_numbers = true)]
    pub ts: Option<f64>,
    /// Output directory; a fresh one under runs/ when left out.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn cli_is_well_formed() {
        super::Cli::command().debug_assert();
    }
}
