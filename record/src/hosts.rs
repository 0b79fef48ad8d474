//! `bridge.json`: what each host's bridge saw of a run across two hosts (the
//! bridge writes it, the merge and the summary read it), what a run across
//! hosts adds to `summary.json`, and the slave host's logs on the master host.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use teleop_common::control::Role;
use teleop_common::stats::Quantiles;
use teleop_common::vocab::PerRole;
use teleop_runtime::clock_offset::ClockOffset;

/// What a bridge saw, in `bridge.json` (times in this host's clock).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeReport {
    /// This host's side.
    pub role: Option<Role>,
    /// This host's run id.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub run_id: String,
    /// The other host's run id, from its `Hello`: its files must name it.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub peer_run_id: String,
    /// The link name (`teleop/<link>/…`).
    pub link: String,
    /// The clocks' offset.
    pub clock: Option<ClockOffset>,
    /// Tick 0 in this host's clock (ns).
    pub epoch_ns: Option<u64>,
    /// Samples of this host's side put on Zenoh.
    pub sent: u64,
    /// Samples Zenoh refused to send.
    pub send_failures: u64,
    /// Samples of the other side received.
    pub received: u64,
    /// Sequence numbers of the other side that never arrived: ticks its
    /// sender held (the channel's `held_by_sender`) and samples lost between
    /// the hosts alike.
    pub seq_gaps: u64,
    /// Received samples shared memory refused.
    pub republish_failures: u64,
    /// The other side's sample from its publish to this bridge's receipt, in
    /// this host's clock (µs): the network and both bridges, plus the error of
    /// the clock offset.
    pub one_way_us: Option<Quantiles>,
    /// How the other side's stream ended: `Some(true)` it ran to its end,
    /// `Some(false)` it stopped early, `None` no end arrived.
    pub remote_completed: Option<bool>,
    /// Master host: the slave host's files fetched into `remote/`.
    pub fetched: Vec<String>,
    /// Master host: why the slave host's files could not be fetched.
    pub fetch_error: Option<String>,
    /// This bridge's restarts.
    pub restarts: u32,
    /// CPU time of this bridge from START to its end, in % of one core
    /// (of its last life, after a restart).
    pub cpu_percent: Option<f64>,
    /// How the link was secured: mutual TLS (the default) or plain TCP
    /// (`--insecure`); `None` in a report of a Teleop before issue 30.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub security: Option<LinkSecurity>,
    /// Peers this bridge's session refused (`None` in a report of a Teleop
    /// before issue 30, which did not count them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused: Option<PeerRefusals>,
}

/// How a link between two hosts is secured.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum LinkSecurity {
    /// Mutual TLS: each host presents its role's certificate of the link's CA
    /// and accepts only the other role's; access control per key.
    MutualTls {
        /// SHA-256 of the link's CA certificate (DER), hex.
        ca_sha256: String,
        /// When the earliest of the CA's and this host's certificate expires (Unix s).
        expires_unix_s: i64,
    },
    /// Plain TCP, no authentication, no encryption (`--insecure`).
    Insecure,
}

impl LinkSecurity {
    /// How the table and the logs say it.
    pub fn describe(&self) -> String {
        match self {
            Self::MutualTls { ca_sha256, .. } => {
                format!("mutual TLS (link CA sha256 {})", &ca_sha256[..ca_sha256.len().min(16)])
            }
            Self::Insecure => "INSECURE: plain TCP, no authentication (--insecure)".into(),
        }
    }
}

/// Peers a bridge's Zenoh session refused (they reached nothing of the run).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PeerRefusals {
    /// TLS handshakes refused: no certificate, or one no CA of the link signed.
    pub tls_handshakes: u64,
    /// Sessions whose certificate (of the link's CA) is not the other role's:
    /// every message of theirs denied.
    pub no_role: u64,
    /// The last refusal, as logged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last: Option<String>,
}

impl PeerRefusals {
    /// Refusals of both kinds.
    pub fn total(&self) -> u64 {
        self.tls_handshakes + self.no_role
    }
}

impl BridgeReport {
    /// Reads `dir/bridge.json`.
    pub fn read(dir: &Path) -> Option<Self> {
        let text = std::fs::read_to_string(dir.join(crate::dir::BRIDGE_REPORT)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// What a run across two hosts adds to `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HostsSummary {
    /// The link name (Zenoh keys `teleop/<link>/…`).
    pub link: String,
    /// The offset of the two hosts' CLOCK_MONOTONICs as the run used it
    /// (every time of the slave host's logs is moved into the master host's
    /// clock by it).
    pub clock: Option<ClockOffset>,
    /// Each host's bridge: what it sent and received, and the one-way time
    /// of the other side's samples to it.
    pub bridges: PerRole<Option<BridgeReport>>,
}

impl HostsSummary {
    /// Lines for the printed table.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![format!("across hosts, link {:?}", self.link)];
        let security =
            self.bridges.master.as_ref().or(self.bridges.slave.as_ref()).and_then(|b| b.security.clone());
        if let Some(s) = security {
            out.push(format!("  link security: {}", s.describe()));
        }
        if let Some(c) = &self.clock {
            out.push(format!(
                "  clocks ({}): master - slave = {:.1} us +/- {:.1} us{}",
                c.method.name(),
                c.master_minus_slave_ns as f64 / 1e3,
                c.uncertainty_ns as f64 / 1e3,
                c.round_trip_ns.map_or_else(String::new, |r| format!(
                    ", least round trip {:.1} us of {} exchanges",
                    r as f64 / 1e3,
                    c.exchanges
                ))
            ));
        }
        for (role, b) in self.bridges.iter().map(|(r, b)| (r.name(), b)) {
            match b {
                Some(b) => out.push(format!(
                    "  {role} host bridge: sent {} (failed {}), received {} (seq gaps {}){}{}",
                    b.sent,
                    b.send_failures,
                    b.received,
                    b.seq_gaps,
                    b.refused.as_ref().map_or_else(String::new, |r| format!(", peers refused {}", r.total())),
                    b.one_way_us.as_ref().map_or_else(String::new, |q| format!(
                        ", one-way p50 {:.1} us p99 {:.1} us max {:.1} us",
                        q.p50, q.p99, q.max
                    ))
                )),
                None => out.push(format!("  {role} host bridge: no report")),
            }
        }
        out
    }
}

/// The slave host's logs on the master host of a run across two hosts.
#[derive(Debug, Clone)]
pub struct RemoteLogs {
    /// Where they are (`remote/` of the master host's run directory).
    pub dir: PathBuf,
    /// The link, the clocks, the bridges.
    pub hosts: HostsSummary,
}

impl RemoteLogs {
    /// The slave host's logs fetched into `out/remote`, if they are there.
    pub fn of(out: &Path, link: &str) -> Option<Self> {
        let dir = crate::dir::RunDir::new(out).remote();
        dir.log(teleop_common::vocab::Process::Slave, 0).exists().then(|| {
            let (master, slave) = (BridgeReport::read(out), BridgeReport::read(dir.path()));
            let clock =
                master.as_ref().and_then(|b| b.clock).or_else(|| slave.as_ref().and_then(|b| b.clock));
            Self {
                dir: dir.path().to_path_buf(),
                hosts: HostsSummary { link: link.into(), clock, bridges: PerRole { master, slave } },
            }
        })
    }

    /// The master host's CLOCK_MONOTONIC minus the slave host's (ns; 0 when
    /// neither bridge recorded an offset).
    pub fn master_minus_slave_ns(&self) -> i64 {
        self.hosts.clock.map_or(0, |c| c.master_minus_slave_ns)
    }
}
