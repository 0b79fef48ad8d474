//! # teleop-runtime
//!
//! What the three processes (master, slave, channel) share and `common` must not
//! know: the shared-memory messages and service names ([`wire`]), iceoryx2 nodes
//! and ports of one instance ([`ipc`]), the sample transport seam
//! ([`transport`]), the launcher's control and status ([`control`]),
//! CLOCK_MONOTONIC with absolute deadlines ([`clock`]) and the pacing of ticks
//! ([`pacing`]), real-time setup ([`rt`]), telemetry through a bounded lock-free
//! queue to a writer thread ([`telemetry`]), loop counters ([`counters`]), stop
//! signals ([`signals`]), a foreign reader of a run's streams ([`tap`]), what a process is told ([`args`]), and the loop both
//! sides run ([`side`]).

pub mod args;
pub mod clock;
pub mod clock_offset;
pub mod control;
pub mod counters;
pub mod error;
pub mod inbox;
pub mod ipc;
pub mod pacing;
pub mod plant;
pub mod rt;
pub mod side;
pub mod signals;
pub mod tap;
pub mod telemetry;
pub mod transport;
pub mod wake;
pub mod wire;

pub use error::{RuntimeError, chain};

/// Sets up logging to stderr (the launcher prefixes each line with the process
/// name) and routes iceoryx2's own log through `tracing`. `RUST_LOG` filters.
pub fn init_logging() {
    init_logging_with(None::<tracing_subscriber::layer::Identity>);
}

/// [`init_logging`], with one more layer beside the log (it filters what it
/// sees itself: the `RUST_LOG` filter applies to the log alone). The bridge
/// counts the peers Zenoh refused with it.
pub fn init_logging_with<L>(extra: Option<L>)
where
    L: tracing_subscriber::Layer<tracing_subscriber::Registry> + Send + Sync + 'static,
{
    use tracing_subscriber::EnvFilter;
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        // The TLS and QUIC links at error: their refusals are the bridge's
        // `peer refused` lines, and their warning that a server's name is not
        // checked is the design (access control checks the certificate's name);
        // access control's warning that a QUIC transport has several
        // interfaces does not concern rules by certificate name.
        EnvFilter::new(
            "info,iceoryx2_bb_loggers=warn,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn,\
             zenoh_link_tls=error,zenoh_link_quic=error,zenoh_link_commons=error,\
             zenoh::net::routing::interceptor::access_control=error",
        )
    });
    let log = tracing_subscriber::fmt::layer()
        .with_target(false)
        .with_ansi(false)
        .without_time()
        .with_writer(std::io::stderr)
        .with_filter(filter);
    let _ = tracing_subscriber::registry().with(extra).with(log).try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}
