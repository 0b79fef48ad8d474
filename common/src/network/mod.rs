//! The network between the arms: delay profiles and the engine that decides,
//! sample by sample, when each one arrives (issue 4; MODEL §2 for the constant
//! case).
//!
//! A [`Profile`] is a TOML document per direction: a base delay (constant,
//! sinusoid or piecewise-linear schedule), netem-style jitter (uniform, normal,
//! pareto, pareto-normal) with a correlation, loss (Bernoulli or
//! Gilbert-Elliott), duplication, ordering (`fifo` or `free`), or a replayed
//! trace, and a seed. A [`LinkModel`] evaluates it. The simulator and the
//! runtime's channel both use the same `LinkModel`, keyed by sequence number,
//! so the same seed gives the same delays and losses in both.

mod model;
mod ping;
mod profile;
mod segment;
mod trace;

pub use model::{Fate, LinkModel, release_tick};
pub use ping::{PingError, trace_from_ping};
pub use profile::{
    BUILT_IN, BaseDelay, Jitter, JitterDistribution, Library, Loss, Ordering, Profile, ProfileError, library,
    library_dir, library_names,
};
pub use segment::{ConfiguredLink, SWAPS_FILE, SegmentSource, SwapRecord};
pub use trace::{Trace, TraceRow};
