//! A link's keys (issue 30, README "Across hosts"): the link's own CA and one
//! certificate and private key per role, for the mutual TLS the two bridges
//! run on by default.
//!
//! `teleop keys init DIR --link NAME` makes, in `DIR`:
//!
//! | file | what | mode |
//! |---|---|---|
//! | `ca.pem` | the link's CA certificate (`CN=teleop link <link> CA`) | 0644 |
//! | `master.pem`, `slave.pem` | each role's certificate, signed by the CA (`CN=<role>.<link>`) | 0644 |
//! | `master.key`, `slave.key` | each role's private key (ECDSA P-256, PKCS#8) | 0600 |
//!
//! The CA's private key is not kept: nobody, not even the user, can sign a
//! third certificate of the link afterwards, so a stolen `ca.pem` is worth
//! nothing and a new link is made with a new `keys init`. A host needs
//! `ca.pem` and its own role's two files only.
//!
//! A host's bridge presents its role's certificate and accepts a peer only
//! if the same CA signed the peer's (TLS, [`TlsFiles`]); Zenoh's access
//! control then allows, per key, only what the other role's certificate name
//! may do ([`access_control`]). [`TlsFiles::check`] is what `teleop run
//! --keys` checks before anything starts.

use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use serde::Serialize;
use teleop_common::control::Role;
use x509_parser::prelude::{FromDer, X509Certificate};

/// The CA certificate's file name in a keys directory.
pub const CA_FILE: &str = "ca.pem";
/// How long `teleop keys init` makes certificates valid for unless told (days).
pub const DEFAULT_DAYS: u32 = 365;
/// The longest validity `teleop keys init --days` allows (days: ten years).
pub const MAX_DAYS: u32 = 3650;
/// How far back a certificate's validity starts, for hosts whose realtime
/// clocks disagree (s).
const CLOCK_SKEW_S: i64 = 3600;

/// A role's certificate file name (`master.pem`, `slave.pem`).
pub fn cert_file(role: Role) -> String {
    format!("{}.pem", role.name())
}

/// A role's private key file name (`master.key`, `slave.key`).
pub fn key_file(role: Role) -> String {
    format!("{}.key", role.name())
}

/// The name a role's certificate carries (its subject's common name), which
/// access control matches: `<role>.<link>`.
pub fn common_name(role: Role, link: &str) -> String {
    format!("{}.{link}", role.name())
}

/// The CA's common name.
fn ca_common_name(link: &str) -> String {
    format!("teleop link {link} CA")
}

/// What is wrong with a keys directory, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum KeysError {
    /// A file is missing, unreadable, or not what it must be.
    #[error("{path}: {why}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong, and what is allowed.
        why: String,
    },
    /// Making the keys failed.
    #[error("making the keys: {0}")]
    Make(String),
}

fn file_error(path: &Path, why: impl Into<String>) -> KeysError {
    KeysError::File { path: path.to_path_buf(), why: why.into() }
}

/// The files a host's bridge hands to Zenoh's TLS transport, checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The link's CA certificate.
    pub ca: PathBuf,
    /// This host's certificate.
    pub cert: PathBuf,
    /// This host's private key.
    pub key: PathBuf,
    /// When the earliest of the CA's and this host's certificate expires
    /// (Unix s).
    pub expires_unix_s: i64,
    /// SHA-256 of the CA certificate (DER), hex: names the link's CA in the
    /// run's records.
    pub ca_sha256: String,
}

/// One certificate as read back from its file.
#[derive(Debug, Clone, Serialize)]
pub struct CertInfo {
    /// The file.
    pub file: PathBuf,
    /// The subject's common name.
    pub subject: String,
    /// The issuer's common name.
    pub issuer: String,
    /// Valid from (Unix s).
    pub not_before_unix_s: i64,
    /// Valid until (Unix s).
    pub not_after_unix_s: i64,
    /// A CA certificate.
    pub is_ca: bool,
    /// SHA-256 of the certificate (DER), hex.
    pub sha256: String,
}

impl CertInfo {
    /// Days from `now_unix_s` to the end of its validity (negative: expired).
    pub fn days_left(&self, now_unix_s: i64) -> f64 {
        (self.not_after_unix_s - now_unix_s) as f64 / 86_400.0
    }
}

/// The DER of the first certificate of a PEM file.
fn read_der(path: &Path) -> Result<Vec<u8>, KeysError> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, format!("cannot read it ({e})")))?;
    let (_, pem) = x509_parser::pem::parse_x509_pem(&bytes).map_err(|e| {
        file_error(path, format!("not a PEM certificate ({e}): allowed: a certificate of `teleop keys init`"))
    })?;
    Ok(pem.contents)
}

fn parse<'a>(path: &Path, der: &'a [u8]) -> Result<X509Certificate<'a>, KeysError> {
    X509Certificate::from_der(der)
        .map(|(_, c)| c)
        .map_err(|e| file_error(path, format!("not an X.509 certificate ({e})")))
}

fn cn_of(name: &x509_parser::x509::X509Name<'_>) -> String {
    name.iter_common_name().next().and_then(|cn| cn.as_str().ok()).unwrap_or_default().to_string()
}

fn sha256_hex(der: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(der).iter().map(|b| format!("{b:02x}")).collect()
}

fn info_of(path: &Path, der: &[u8]) -> Result<CertInfo, KeysError> {
    let c = parse(path, der)?;
    Ok(CertInfo {
        file: path.to_path_buf(),
        subject: cn_of(c.subject()),
        issuer: cn_of(c.issuer()),
        not_before_unix_s: c.validity().not_before.timestamp(),
        not_after_unix_s: c.validity().not_after.timestamp(),
        is_ca: c.is_ca(),
        sha256: sha256_hex(der),
    })
}

/// The date of a Unix time, as `YYYY-MM-DD HH:MM:SS UTC`.
pub fn utc(unix_s: i64) -> String {
    time::OffsetDateTime::from_unix_timestamp(unix_s)
        .ok()
        .and_then(|t| {
            t.format(time::macros::format_description!("[year]-[month]-[day] [hour]:[minute]:[second] UTC"))
                .ok()
        })
        .unwrap_or_else(|| format!("{unix_s} s since 1970"))
}

/// Refuses a certificate outside its validity at `now_unix_s`.
fn check_valid(info: &CertInfo, now_unix_s: i64) -> Result<(), KeysError> {
    if now_unix_s > info.not_after_unix_s {
        return Err(file_error(
            &info.file,
            format!(
                "expired on {} (allowed: a certificate valid now; make the link's keys again with `teleop keys init DIR --link LINK --force`)",
                utc(info.not_after_unix_s)
            ),
        ));
    }
    if now_unix_s < info.not_before_unix_s {
        return Err(file_error(
            &info.file,
            format!("not valid before {} (is this host's clock right?)", utc(info.not_before_unix_s)),
        ));
    }
    Ok(())
}

impl TlsFiles {
    /// Checks `dir`'s files for `role` of `link` at `now_unix_s`: the CA
    /// certificate, this role's certificate (its name, its validity, the CA's
    /// signature) and its private key (there, readable by its owner only, the
    /// certificate's own key). Each error names the file.
    pub fn check(dir: &Path, role: Role, link: &str, now_unix_s: i64) -> Result<Self, KeysError> {
        if !dir.is_dir() {
            return Err(file_error(
                dir,
                "no such directory (allowed: a directory made by `teleop keys init DIR --link LINK`)",
            ));
        }
        let (ca, cert, key) = (dir.join(CA_FILE), dir.join(cert_file(role)), dir.join(key_file(role)));
        for f in [&ca, &cert, &key] {
            if !f.is_file() {
                return Err(file_error(
                    f,
                    format!(
                        "missing (a {} host needs {CA_FILE}, {} and {} of `teleop keys init`)",
                        role.name(),
                        cert_file(role),
                        key_file(role)
                    ),
                ));
            }
        }
        let (ca_der, ca_info) = check_ca(&ca, link, now_unix_s)?;
        let cert_der = read_der(&cert)?;
        let cert_info = info_of(&cert, &cert_der)?;
        let want = common_name(role, link);
        if cert_info.subject != want {
            return Err(file_error(
                &cert,
                format!(
                    "is the certificate of {:?}: allowed: this host's, {want:?} (the {} of link {link:?})",
                    cert_info.subject,
                    role.name()
                ),
            ));
        }
        check_valid(&cert_info, now_unix_s)?;
        let (c, a) = (parse(&cert, &cert_der)?, parse(&ca, &ca_der)?);
        c.verify_signature(Some(a.public_key())).map_err(|e| {
            file_error(
                &cert,
                format!(
                    "not signed by {} ({e}): allowed: a certificate of the same `teleop keys init`",
                    ca.display()
                ),
            )
        })?;
        check_key(&key, &cert, &c)?;
        Ok(Self {
            ca,
            cert,
            key,
            expires_unix_s: ca_info.not_after_unix_s.min(cert_info.not_after_unix_s),
            ca_sha256: ca_info.sha256,
        })
    }
}

/// The link's CA certificate: a CA, of `link`, valid at `now_unix_s`.
fn check_ca(ca: &Path, link: &str, now_unix_s: i64) -> Result<(Vec<u8>, CertInfo), KeysError> {
    let ca_der = read_der(ca)?;
    let ca_info = info_of(ca, &ca_der)?;
    if !ca_info.is_ca || ca_info.subject != ca_common_name(link) {
        return Err(file_error(
            ca,
            format!(
                "is {:?}{}: allowed: the CA of link {link:?} ({:?})",
                ca_info.subject,
                if ca_info.is_ca { "" } else { ", not a CA" },
                ca_common_name(link)
            ),
        ));
    }
    check_valid(&ca_info, now_unix_s)?;
    Ok((ca_der, ca_info))
}

/// A private key: readable by its owner only, and the key of `cert`.
fn check_key(key: &Path, cert: &Path, c: &X509Certificate<'_>) -> Result<(), KeysError> {
    let mode = std::fs::metadata(key).map(|m| m.permissions().mode() & 0o777).unwrap_or(0);
    if mode & 0o077 != 0 {
        return Err(file_error(
            key,
            format!("has mode {mode:04o}, readable by others: allowed: 0600 (chmod 600 {})", key.display()),
        ));
    }
    let pem = std::fs::read_to_string(key).map_err(|e| file_error(key, format!("cannot read it ({e})")))?;
    let pair = rcgen::KeyPair::from_pem(&pem).map_err(|e| {
        file_error(key, format!("not a private key ({e}): allowed: a key of `teleop keys init`"))
    })?;
    use rcgen::PublicKeyData;
    if pair.subject_public_key_info() != c.public_key().raw {
        return Err(file_error(key, format!("is not the key of {}", cert.display())));
    }
    Ok(())
}

/// What a keys directory holds.
#[derive(Debug, Clone)]
pub struct KeysDir {
    /// Every certificate there.
    pub certs: Vec<CertInfo>,
    /// The private keys there, with their modes (`0o600`).
    pub keys: Vec<(PathBuf, u32)>,
}

/// What `teleop keys show DIR` reads: every certificate there, and which
/// private keys are there with their modes.
pub fn show(dir: &Path) -> Result<KeysDir, KeysError> {
    let mut certs = Vec::new();
    let mut keys = Vec::new();
    let names = [CA_FILE.to_string(), cert_file(Role::Master), cert_file(Role::Slave)];
    for name in &names {
        let path = dir.join(name);
        if path.is_file() {
            certs.push(info_of(&path, &read_der(&path)?)?);
        }
    }
    for role in [Role::Master, Role::Slave] {
        let path = dir.join(key_file(role));
        if let Ok(m) = std::fs::metadata(&path) {
            keys.push((path, m.permissions().mode() & 0o777));
        }
    }
    if certs.is_empty() {
        return Err(file_error(
            &dir.join(CA_FILE),
            "missing: no keys here (allowed: a directory made by `teleop keys init DIR --link LINK`)",
        ));
    }
    Ok(KeysDir { certs, keys })
}

/// Writes `text` to a new file `path` with `mode` (refusing an existing one).
fn write_new(path: &Path, text: &str, mode: u32) -> Result<(), KeysError> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(|e| file_error(path, format!("cannot create it ({e})")))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(|e| file_error(path, format!("cannot write it ({e})")))?;
    // The umask may have taken bits off: set exactly the mode asked for.
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .map_err(|e| file_error(path, format!("cannot set its mode ({e})")))
}

/// The files `teleop keys init` writes into a directory.
pub fn files() -> Vec<String> {
    let mut v = vec![CA_FILE.to_string()];
    for role in [Role::Master, Role::Slave] {
        v.push(cert_file(role));
        v.push(key_file(role));
    }
    v
}

/// Makes a link's CA and each role's certificate and key in `dir`, valid for
/// `days` from `now_unix_s` (and an hour before it, for clocks that
/// disagree). Existing files are refused unless `force`, which replaces
/// them. Returns the files written. The CA's private key is dropped.
pub fn init(
    dir: &Path,
    link: &str,
    days: u32,
    now_unix_s: i64,
    force: bool,
) -> Result<Vec<PathBuf>, KeysError> {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, KeyPair, KeyUsagePurpose,
    };
    if !(1..=MAX_DAYS).contains(&days) {
        return Err(KeysError::Make(format!("--days = {days}: allowed: 1 to {MAX_DAYS}")));
    }
    std::fs::create_dir_all(dir).map_err(|e| file_error(dir, format!("cannot create it ({e})")))?;
    let paths: Vec<PathBuf> = files().iter().map(|f| dir.join(f)).collect();
    for p in &paths {
        if p.exists() {
            if !force {
                return Err(file_error(
                    p,
                    "exists (allowed: a directory without keys, or --force to replace them)",
                ));
            }
            std::fs::remove_file(p).map_err(|e| file_error(p, format!("cannot replace it ({e})")))?;
        }
    }
    let mk = |e: rcgen::Error| KeysError::Make(e.to_string());
    let at =
        |s: i64| time::OffsetDateTime::from_unix_timestamp(s).map_err(|e| KeysError::Make(e.to_string()));
    let (from, until) = (at(now_unix_s - CLOCK_SKEW_S)?, at(now_unix_s + i64::from(days) * 86_400)?);

    let ca_key = KeyPair::generate().map_err(mk)?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name.push(DnType::CommonName, ca_common_name(link));
    ca.distinguished_name.push(DnType::OrganizationName, "Teleop");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    (ca.not_before, ca.not_after) = (from, until);
    let ca_cert = ca.self_signed(&ca_key).map_err(mk)?;
    let issuer = rcgen::Issuer::new(ca, ca_key);
    write_new(&dir.join(CA_FILE), &ca_cert.pem(), 0o644)?;
    for role in [Role::Master, Role::Slave] {
        let key = KeyPair::generate().map_err(mk)?;
        let name = common_name(role, link);
        let mut p = CertificateParams::new(vec![name.clone()]).map_err(mk)?;
        p.distinguished_name.push(DnType::CommonName, name);
        p.distinguished_name.push(DnType::OrganizationName, "Teleop");
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // A peer is both a TLS server (it listens) and a client (it connects).
        p.extended_key_usages =
            vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        p.use_authority_key_identifier_extension = true;
        (p.not_before, p.not_after) = (from, until);
        let cert = p.signed_by(&key, &issuer).map_err(mk)?;
        write_new(&dir.join(cert_file(role)), &cert.pem(), 0o644)?;
        write_new(&dir.join(key_file(role)), &key.serialize_pem(), 0o600)?;
    }
    Ok(paths)
}

/// Zenoh's access control for the host of `role` (MODEL-free: docs/WIRE.md
/// "Across hosts"): everything is denied but, for the peer whose certificate
/// is the other role's of this link, each key in the one direction that role
/// uses it. A peer with no certificate of this link's other role matches no
/// subject and gets nothing through, either way.
pub fn access_control(role: Role, link: &str) -> serde_json::Value {
    use serde_json::json;
    let other = match role {
        Role::Master => Role::Slave,
        Role::Slave => Role::Master,
    };
    let k = |key: &str| format!("teleop/{link}/{key}");
    // What each role does on the wire (docs/WIRE.md's key table).
    struct Does {
        put: Vec<String>,
        subscribe: Vec<String>,
        serve: Vec<String>,
        ask: Vec<String>,
        alive: String,
    }
    let does = |r: Role| match r {
        Role::Master => Does {
            put: vec![k("data/m2s"), k("stop/master"), k("files/fetched")],
            subscribe: vec![k("data/s2m"), k("stop/slave")],
            serve: vec![k("clock"), k("start")],
            ask: vec![k("ready"), k("files")],
            alive: k("alive/master"),
        },
        Role::Slave => Does {
            put: vec![k("data/s2m"), k("stop/slave")],
            subscribe: vec![k("data/m2s"), k("stop/master"), k("files/fetched")],
            serve: vec![k("ready"), k("files")],
            ask: vec![k("clock"), k("start")],
            alive: k("alive/slave"),
        },
    };
    let (me, peer) = (does(role), does(other));
    let mut rules = Vec::new();
    let mut rule = |id: &str, flow: &str, messages: &[&str], keys: &[String]| {
        if !keys.is_empty() {
            rules.push(json!({
                "id": id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys,
            }));
        }
    };
    // What the peer may send here.
    rule("peer_puts", "ingress", &["put"], &peer.put);
    rule("peer_subscribes", "ingress", &["declare_subscriber"], &peer.subscribe);
    rule("peer_serves", "ingress", &["declare_queryable", "reply"], &peer.serve);
    rule("peer_asks", "ingress", &["query"], &peer.ask);
    rule("peer_alive", "ingress", &["liveliness_token"], std::slice::from_ref(&peer.alive));
    // What this host may send the peer.
    rule("my_puts", "egress", &["put"], &me.put);
    rule("my_subscriptions", "egress", &["declare_subscriber"], &me.subscribe);
    rule("my_services", "egress", &["declare_queryable", "reply"], &me.serve);
    rule("my_questions", "egress", &["query"], &me.ask);
    rule("my_alive", "egress", &["liveliness_token"], std::slice::from_ref(&me.alive));
    let ids: Vec<String> = rules.iter().map(|r| r["id"].as_str().unwrap_or_default().to_string()).collect();
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{ "id": "peer", "cert_common_names": [common_name(other, link)] }],
        "policies": [{ "id": "link", "rules": ids, "subjects": ["peer"] }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: i64 = 1_798_000_000;

    #[test]
    fn init_makes_keys_that_check_for_each_role_and_only_for_it() {
        let tmp = tempfile::tempdir().expect("tmp");
        let d = tmp.path().join("k");
        let written = init(&d, "lab", 30, NOW, false).expect("init");
        assert_eq!(written.len(), 5);
        for role in [Role::Master, Role::Slave] {
            let f = TlsFiles::check(&d, role, "lab", NOW).expect("check");
            assert_eq!(f.expires_unix_s, NOW + 30 * 86_400);
            let mode = std::fs::metadata(&f.key).expect("key").permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
        }
        // Another link's name, an expired day, a key readable by others.
        let e = TlsFiles::check(&d, Role::Master, "other", NOW).unwrap_err().to_string();
        assert!(e.contains("ca.pem") && e.contains("the CA of link \"other\""), "{e}");
        let e = TlsFiles::check(&d, Role::Master, "lab", NOW + 31 * 86_400).unwrap_err().to_string();
        assert!(e.contains("ca.pem: expired on"), "{e}");
        std::fs::set_permissions(d.join("slave.key"), std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let e = TlsFiles::check(&d, Role::Slave, "lab", NOW).unwrap_err().to_string();
        assert!(e.contains("slave.key: has mode 0644"), "{e}");
        // init refuses to overwrite without --force, and replaces with it.
        let e = init(&d, "lab", 30, NOW, false).unwrap_err().to_string();
        assert!(e.contains("ca.pem: exists"), "{e}");
        let before = std::fs::read(d.join("ca.pem")).expect("ca");
        init(&d, "lab", 30, NOW, true).expect("force");
        assert_ne!(std::fs::read(d.join("ca.pem")).expect("ca"), before);
        assert!(init(&d, "lab", 0, NOW, true).unwrap_err().to_string().contains("--days = 0"));
    }

    #[test]
    fn a_certificate_of_another_link_or_role_or_ca_is_refused_naming_the_file() {
        let tmp = tempfile::tempdir().expect("tmp");
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        init(&a, "lab", 30, NOW, false).expect("a");
        init(&b, "lab", 30, NOW, false).expect("b");
        // The slave's certificate where the master's should be.
        std::fs::copy(a.join("slave.pem"), a.join("master.pem.x")).expect("copy");
        std::fs::rename(a.join("master.pem"), a.join("master.pem.orig")).expect("mv");
        std::fs::rename(a.join("master.pem.x"), a.join("master.pem")).expect("mv");
        let e = TlsFiles::check(&a, Role::Master, "lab", NOW).unwrap_err().to_string();
        assert!(e.contains("master.pem: is the certificate of \"slave.lab\""), "{e}");
        std::fs::rename(a.join("master.pem.orig"), a.join("master.pem")).expect("mv");
        // Another init's certificate and key: not signed by this CA.
        for f in ["master.pem", "master.key"] {
            std::fs::remove_file(a.join(f)).expect("rm");
            std::fs::copy(b.join(f), a.join(f)).expect("copy");
        }
        let e = TlsFiles::check(&a, Role::Master, "lab", NOW).unwrap_err().to_string();
        assert!(e.contains("master.pem: not signed by"), "{e}");
        // A key of another certificate.
        std::fs::remove_file(a.join("slave.key")).expect("rm");
        std::fs::copy(b.join("slave.key"), a.join("slave.key")).expect("copy");
        let e = TlsFiles::check(&a, Role::Slave, "lab", NOW).unwrap_err().to_string();
        assert!(e.contains("slave.key: is not the key of"), "{e}");
        std::fs::remove_file(a.join("slave.key")).expect("rm");
        let e = TlsFiles::check(&a, Role::Slave, "lab", NOW).unwrap_err().to_string();
        assert!(e.contains("slave.key: missing"), "{e}");
    }

    #[test]
    fn access_control_lets_the_peer_role_through_one_way_per_key() {
        let acl = access_control(Role::Slave, "lab");
        let rules = acl["rules"].as_array().expect("rules");
        let keys_of = |id: &str| -> Vec<String> {
            rules.iter().find(|r| r["id"] == id).map_or(vec![], |r| {
                r["key_exprs"].as_array().unwrap().iter().map(|k| k.as_str().unwrap().to_string()).collect()
            })
        };
        // The slave host takes the master's samples and stop, never the s2m stream.
        assert_eq!(
            keys_of("peer_puts"),
            ["teleop/lab/data/m2s", "teleop/lab/stop/master", "teleop/lab/files/fetched"]
        );
        assert_eq!(keys_of("my_puts"), ["teleop/lab/data/s2m", "teleop/lab/stop/slave"]);
        assert_eq!(acl["subjects"][0]["cert_common_names"][0], "master.lab");
        assert_eq!(acl["default_permission"], "deny");
        // Zenoh takes it as its access control.
        let mut c = zenoh::Config::default();
        c.insert_json5("access_control", &acl.to_string()).expect("zenoh accepts it");
    }
}
