//! Why a process could not run. Causes stay attached as [`std::error::Error::source`]
//! (never flattened into a string), and no message repeats its cause: print the
//! chain with [`chain`].

use std::path::PathBuf;

use teleop_common::scenario::LoadError;

/// A boxed cause from another crate (iceoryx2's typed errors).
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why a runtime process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The scenario or an override is invalid.
    #[error(transparent)]
    Scenario(#[from] LoadError),
    /// An iceoryx2 node, service or port could not be created or used.
    #[error("iceoryx2: {what}")]
    Ipc {
        /// What was being done.
        what: String,
        /// iceoryx2's error.
        #[source]
        source: Cause,
    },
    /// A service exists with another wire layout (docs/WIRE.md).
    #[error(
        "service {service} has wire layout {found} (attribute teleop.wire_layout), this build speaks layout {expected} (docs/WIRE.md): another Teleop version, or a tap that created the service, holds it; stop it or use another --instance"
    )]
    WireLayout {
        /// The service name.
        service: String,
        /// The layout it declares (`none` if it declares none).
        found: String,
        /// This build's [`crate::wire::WIRE_LAYOUT_VERSION`].
        expected: u32,
    },
    /// A file could not be read or written.
    #[error("{what}")]
    Io {
        /// What was being done, naming the file.
        what: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The process configuration file is not what the launcher writes.
    #[error("{}: {message}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The side's outside plant stopped answering (issue 27).
    #[error("{role}'s plant: {fault}")]
    Plant {
        /// Whose plant.
        role: &'static str,
        /// What it did not give.
        #[source]
        fault: teleop_common::plant::PlantFault,
    },
    /// A run this process refuses before it starts (the message names the
    /// field, the value and what is allowed).
    #[error("{0}")]
    Refused(String),
    /// The launcher's start command did not come.
    #[error("no start command within {0} s (is the launcher alive?)")]
    StartTimeout(u64),
    /// Virtual clock: the channel granted no tick within the timeout.
    #[error("no grant for tick {tick} from the channel within {timeout_s} s")]
    GrantTimeout {
        /// The tick waited for.
        tick: u64,
        /// How long the side waited (s).
        timeout_s: u64,
    },
    /// Virtual clock: the channel could not publish a grant.
    #[error("cannot publish the grant for tick {tick}")]
    GrantSend {
        /// The tick it was for.
        tick: u64,
        /// iceoryx2's error.
        #[source]
        source: Cause,
    },
    /// A helper thread (the telemetry writer, the profile server) panicked or
    /// ended before it was ready.
    #[error("the {0} thread died")]
    ThreadDied(&'static str),
}

impl RuntimeError {
    /// Wraps an iceoryx2 error with what was being done.
    pub fn ipc(what: impl Into<String>, e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Ipc { what: what.into(), source: Box::new(e) }
    }
}

/// An error and its causes, `outer: cause: root`, each once.
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_is_kept_and_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = RuntimeError::Io { what: "reading x.json".into(), source: io };
        assert!(std::error::Error::source(&e).is_some());
        assert_eq!(chain(&e), "reading x.json: no such file");
    }
}
