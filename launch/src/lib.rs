//! The `teleop` command line, as a library so that tests and benchmarks can call
//! its pieces. `main.rs` only wires [`cli::Cli`] to [`commands`].
//!
//! - [`cli`]: the flags (clap); [`plan`]: a run's plan, built once from them.
//! - [`supervise`]: the instance, the children, the policy, [`supervise::execute`].
//! - [`results`]: a run's results from its logs, and its exit code.
//! - [`simulate`]: `teleop sim`'s simulations, `sim.json`, what a run keeps of
//!   its scenario and profiles.
//! - [`soak`], [`sweep`], [`watch`], [`baseline`] (cyclictest), [`live`] (taps
//!   on a running instance), [`console`] (everything the launcher says),
//!   [`mirror`] (the Rust mirror plant, for `teleop plant` and a run that
//!   launches it), [`foxglove`] (`teleop foxglove`, the live Foxglove view).
//! - [`commands`]: one thin file a command.

pub mod baseline;
pub mod cli;
pub mod commands;
pub mod console;
pub mod foxglove;
pub mod live;
pub mod mirror;
pub mod part;
pub mod plan;
pub mod results;
pub mod simulate;
pub mod soak;
pub mod supervise;
pub mod sweep;
pub mod watch;
