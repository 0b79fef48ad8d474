//! # teleop-runtime
//!
//! What the three processes (master, slave, channel) share and `common` must not
//! know: iceoryx2 nodes and ports of one instance ([`ipc`]), CLOCK_MONOTONIC with
//! absolute deadlines ([`clock`]), telemetry through a bounded lock-free queue to a
//! writer thread ([`telemetry`]), stop signals ([`signals`]), the command line of a
//! process ([`args`]), and the loop both sides run ([`side`]).

pub mod args;
pub mod clock;
pub mod error;
pub mod ipc;
pub mod rt;
pub mod side;
pub mod signals;
pub mod telemetry;
pub mod wake;

pub use error::RuntimeError;

/// Sets up logging to stderr (the launcher prefixes each line with the process
/// name) and routes iceoryx2's own log through `tracing`. `RUST_LOG` filters.
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,iceoryx2_bb_loggers=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(false)
        .with_ansi(false)
        .without_time()
        .with_writer(std::io::stderr)
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}
