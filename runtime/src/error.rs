//! Why a process could not run.

use teleop_common::scenario::LoadError;

/// Why a runtime process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The scenario or an override is invalid.
    #[error(transparent)]
    Scenario(#[from] LoadError),
    /// An iceoryx2 node, service or port could not be created or used.
    #[error("iceoryx2: {what}: {detail}")]
    Ipc {
        /// What was being done.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A file could not be written.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The launcher's start command did not come.
    #[error("no start command within {0} s (is the launcher alive?)")]
    StartTimeout(u64),
    /// A peer stopped answering (virtual clock).
    #[error("{0}")]
    Peer(String),
    /// A bad command-line value.
    #[error("{0}")]
    Usage(String),
}

impl RuntimeError {
    /// Wraps an iceoryx2 error with what was being done.
    pub fn ipc(what: impl Into<String>, e: impl std::fmt::Debug) -> Self {
        Self::Ipc { what: what.into(), detail: format!("{e:?}") }
    }
}
