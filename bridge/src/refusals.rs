//! Peers the bridge's Zenoh session refused (issue 30): counted for
//! `bridge.json` and logged as `peer refused: …`, at most once per peer and
//! minute.
//!
//! Zenoh refuses them itself and says so only in its own log: a TLS
//! handshake that fails (no certificate, one of another CA; the QUIC and TLS
//! links' accept loops log the error at WARN) and a session whose certificate names
//! no subject of the access control (another role's or another link's
//! certificate of the same CA; Zenoh's ACL interceptor logs its id at INFO and
//! then denies every message of it). [`RefusalLayer`] is a `tracing` layer
//! with a filter of its own that sees just those two events, whatever
//! `RUST_LOG` shows, counts them and logs the line. Zenoh calls it on its own
//! threads, never on a real-time loop.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use teleop_record::hosts::PeerRefusals;
use tracing::field::{Field, Visit};
use tracing_subscriber::layer::Context;

/// Where Zenoh's QUIC acceptor logs a failed handshake (QUIC's TLS 1.3).
const QUIC_TARGET: &str = "zenoh_link_commons::quic";
/// Where zenoh-link-tls's accept loop logs a failed handshake.
const TLS_TARGET: &str = "zenoh_link_tls";
/// Where Zenoh's access control logs a session of no subject.
const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";
/// How often one peer's refusal is logged.
const LOG_EVERY: Duration = Duration::from_secs(60);

static TLS: AtomicU64 = AtomicU64::new(0);
static NO_ROLE: AtomicU64 = AtomicU64::new(0);
static LAST: Mutex<Option<String>> = Mutex::new(None);
static LOGGED: Mutex<Option<HashMap<String, Instant>>> = Mutex::new(None);

/// Counts on from `before` (a restarted bridge: its last life's report).
pub fn start_from(before: &PeerRefusals) {
    TLS.store(before.tls_handshakes, Ordering::Relaxed);
    NO_ROLE.store(before.no_role, Ordering::Relaxed);
    *LAST.lock().unwrap_or_else(|e| e.into_inner()) = before.last.clone();
}

/// The refusals so far, for `bridge.json`.
pub fn counts() -> PeerRefusals {
    PeerRefusals {
        tls_handshakes: TLS.load(Ordering::Relaxed),
        no_role: NO_ROLE.load(Ordering::Relaxed),
        last: LAST.lock().unwrap_or_else(|e| e.into_inner()).clone(),
    }
}

/// The filter of [`RefusalLayer`]: the two targets at their levels.
pub fn filter() -> tracing_subscriber::filter::Targets {
    tracing_subscriber::filter::Targets::new()
        .with_target(QUIC_TARGET, tracing::Level::WARN)
        .with_target(TLS_TARGET, tracing::Level::WARN)
        .with_target(ACL_TARGET, tracing::Level::INFO)
}

/// The `tracing` layer that counts and logs refused peers (install it with
/// [`filter`], beside the process's own log: `teleop_runtime::init_logging_with`).
#[derive(Debug, Default)]
pub struct RefusalLayer;

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

/// What a Zenoh log line says of a refused peer: `(kind, peer, why)`, or `None`
/// when the line is about something else.
pub fn refusal_of(target: &str, message: &str) -> Option<(Kind, String, String)> {
    if target.starts_with(TLS_TARGET) || target.starts_with(QUIC_TARGET) {
        // "<the handshake's error>[.] Hint: increase the system open file
        // limit." The line names no address: a peer is known by what was wrong.
        let why = message.strip_suffix(" Hint: increase the system open file limit.")?.trim_end_matches('.');
        return Some((Kind::Tls, format!("a TLS client ({why})"), "TLS handshake refused".into()));
    }
    if target.starts_with(ACL_TARGET) {
        let (zid, _) = message.split_once(" did not match any configured ACL subject")?;
        return Some((
            Kind::NoRole,
            format!("zenoh id {zid}"),
            "its certificate is not the other role's of this link: every message denied".into(),
        ));
    }
    None
}

/// A kind of refusal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The TLS handshake failed.
    Tls,
    /// A certificate of no role of this link.
    NoRole,
}

/// Counts one refusal; `true` when it is to be logged (the first of this
/// peer in a minute).
fn count(kind: Kind, peer: &str, line: &str) -> bool {
    match kind {
        Kind::Tls => TLS.fetch_add(1, Ordering::Relaxed),
        Kind::NoRole => NO_ROLE.fetch_add(1, Ordering::Relaxed),
    };
    *LAST.lock().unwrap_or_else(|e| e.into_inner()) = Some(line.to_string());
    let mut logged = LOGGED.lock().unwrap_or_else(|e| e.into_inner());
    let map = logged.get_or_insert_with(HashMap::new);
    let now = Instant::now();
    match map.get(peer) {
        Some(at) if now.duration_since(*at) < LOG_EVERY => false,
        _ => {
            map.insert(peer.to_string(), now);
            true
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let mut m = Message::default();
        event.record(&mut m);
        if let Some((kind, peer, why)) = refusal_of(event.metadata().target(), &m.0) {
            let line = format!("{peer}: {why}");
            if count(kind, &peer, &line) {
                tracing::warn!("peer refused: {line}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_s_lines_of_refused_peers_are_read_and_others_left() {
        let (k, _, why) = refusal_of(
            "zenoh_link_tls::unicast",
            "peer sent no certificates. Hint: increase the system open file limit.",
        )
        .expect("tls");
        assert_eq!(k, Kind::Tls);
        assert_eq!(why, "TLS handshake refused");
        let (k, peer, _) = refusal_of(
            "zenoh::net::routing::interceptor::access_control",
            "a1b2c3 did not match any configured ACL subject. Default permission `Deny` will be applied on all messages",
        )
        .expect("acl");
        assert_eq!((k, peer.as_str()), (Kind::NoRole, "zenoh id a1b2c3"));
        let (k, peer, _) = refusal_of(
            "zenoh_link_commons::quic::unicast",
            "QUIC acceptor failed: ConnectionLost(TransportError(Error { code: Code::crypto(74) })) Hint: increase the system open file limit.",
        )
        .expect("quic");
        assert_eq!(k, Kind::Tls);
        assert!(peer.contains("crypto(74)"), "{peer}");
        assert!(refusal_of("zenoh_link_tls::unicast", "Accepted TLS connection on 1.2.3.4").is_none());
        assert!(
            refusal_of(
                "zenoh_transport",
                "peer sent no certificates. Hint: increase the system open file limit."
            )
            .is_none()
        );
    }

    #[test]
    fn a_peer_is_logged_once_a_minute_and_counted_every_time() {
        let before = counts();
        assert!(count(Kind::Tls, "peer-x", "x"));
        assert!(!count(Kind::Tls, "peer-x", "x"));
        assert!(count(Kind::NoRole, "peer-y", "y"));
        let after = counts();
        assert_eq!(after.tls_handshakes - before.tls_handshakes, 2);
        assert_eq!(after.no_role - before.no_role, 1);
        assert_eq!(after.last.as_deref(), Some("y"));
    }
}
