//! # teleop-common
//!
//! Everything in Teleop that is mathematics or protocol and knows nothing of
//! processes. Each module is one concept of `docs/MODEL.md` (the mathematics the
//! code implements, in the repository), and its docs cite the section it implements:
//!
//! | module | MODEL.md | what |
//! |---|---|---|
//! | [`alloc_count`] | — | a per-thread counting allocator for zero-allocation tests |
//! | [`sig`] | notation | `sig(x)^a`, `sign` |
//! | [`plant`] | §1, §7.5 | the arm trait, the planar 2-link arm, RK4 with zero-order hold |
//! | [`forces`] | §1, §8 | human torque on the master, environment on the slave |
//! | [`control`] | §3–§6 | surfaces, fuzzy approximator, the six controllers |
//! | [`theorem`] | §9 | Theorem 2's reaching, sliding and total time |
//! | [`special`] | §9 | the Gauss hypergeometric function `2F1` |
//! | [`safety`] | §7a | the watchdog, side states, the torque rate limit, safety events |
//! | [`tick`] | §2, §7 | one tick of one side, shared by `teleop sim` and the runtime |
//! | [`sim`] | §2, §7 | both sides in one process, in virtual time |
//! | [`metrics`] | — | the figures of `summary.json`, accumulated tick by tick |
//! | [`stats`] | — | quantiles of latencies and delays (HdrHistogram, exact extremes) |
//! | [`scenario`] | §8 | the TOML scenario format and its validation |
//! | [`vocab`] | §2 | processes, directions, clock modes and maps keyed by them |
//! | [`telemetry`] | — | the versioned binary log of every tick and every channel sample |
#![warn(missing_docs)]

pub mod alloc_count;
pub mod control;
pub mod forces;
pub mod metrics;
pub mod network;
pub mod plant;
pub mod run_id;
pub mod safety;
pub mod scenario;
pub mod sig;
pub mod sim;
pub mod special;
pub mod stats;
pub mod telemetry;
pub mod theorem;
pub mod tick;
pub mod vocab;

/// Number of joints of the shipped arm (MODEL §1).
pub const SHIPPED_JOINTS: usize = 2;
