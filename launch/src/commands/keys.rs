//! `teleop keys init DIR --link NAME` and `teleop keys show DIR`: a link's
//! keys for mutual TLS across two hosts (`teleop_bridge::keys`, README
//! "Across hosts").

use std::process::ExitCode;

use anyhow::{Result, anyhow};
use teleop_bridge::keys;
use teleop_common::control::Role;
use teleop_runtime::wire::check_instance;

use crate::cli::KeysCmd;

fn now_unix_s() -> i64 {
    (teleop_common::run_id::unix_now_ns() / 1_000_000_000) as i64
}

/// Runs `teleop keys …`.
pub fn run(cmd: &KeysCmd) -> Result<ExitCode> {
    match cmd {
        KeysCmd::Init(a) => {
            check_instance(&a.link).map_err(|e| anyhow!("--link: {}", e.replace("instance", "link")))?;
            let written = keys::init(&a.dir, &a.link, a.days, now_unix_s(), a.force)?;
            let mut out = format!(
                "keys of link {:?} in {}, valid {} days (until {}):\n",
                a.link,
                a.dir.display(),
                a.days,
                keys::utc(now_unix_s() + i64::from(a.days) * 86_400)
            );
            for p in &written {
                out += &format!("  {}\n", p.display());
            }
            let dir = a.dir.display();
            out += &format!(
                "The CA's private key was not kept: a certificate of this link exists only for these two roles.\n\
                 On the master host: {dir}/ca.pem, master.pem, master.key;\n\
                 on the slave host:  {dir}/ca.pem, slave.pem, slave.key (copy them, keep the keys 0600).\n\
                 Then:  teleop run --role master --link {link} --keys DIR --listen tls/0.0.0.0:7447\n\
                 and:   teleop run --role slave  --link {link} --keys DIR --connect tls/MASTER_HOST:7447\n",
                link = a.link
            );
            crate::console::print(&out);
            Ok(ExitCode::SUCCESS)
        }
        KeysCmd::Show(a) => {
            let keys::KeysDir { certs, keys: private } = keys::show(&a.dir)?;
            let now = now_unix_s();
            let mut out = format!("keys in {}:\n", a.dir.display());
            for c in &certs {
                let left = c.days_left(now);
                let state = if left < 0.0 {
                    "EXPIRED".to_string()
                } else if now < c.not_before_unix_s {
                    "NOT YET VALID".to_string()
                } else {
                    format!("{left:.0} days left")
                };
                out += &format!(
                    "  {}: {:?}{} issued by {:?}, valid {} to {} ({state}), sha256 {}\n",
                    c.file.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
                    c.subject,
                    if c.is_ca { " (CA)" } else { "" },
                    c.issuer,
                    keys::utc(c.not_before_unix_s),
                    keys::utc(c.not_after_unix_s),
                    c.sha256
                );
            }
            for (path, mode) in &private {
                let note = if mode & 0o077 == 0 {
                    ""
                } else {
                    ": readable by others, refused by teleop run (chmod 600)"
                };
                out += &format!(
                    "  {}: private key, mode {mode:04o}{note}\n",
                    path.file_name().map(|f| f.to_string_lossy()).unwrap_or_default()
                );
            }
            for role in [Role::Master, Role::Slave] {
                let (c, k) = (keys::cert_file(role), keys::key_file(role));
                let has = |f: &str| a.dir.join(f).is_file();
                if has(keys::CA_FILE) && has(&c) && has(&k) {
                    out += &format!("  a {} host can run with --keys {}\n", role.name(), a.dir.display());
                }
            }
            crate::console::print(&out);
            Ok(ExitCode::SUCCESS)
        }
    }
}
