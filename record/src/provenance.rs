//! What a run or simulation keeps of what it was given: a copy of its
//! scenario file (`scenario.toml`) with its SHA-256, and the profiles it had
//! in force with their fingerprints (`profiles.json`), so that `teleop report`
//! can tell a changed file from the one that ran.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::scenario::Scenario;

/// The copy of the scenario a simulation or run ran, in its directory.
pub const SCENARIO_COPY: &str = crate::dir::SCENARIO_COPY;

/// The record of the profiles a simulation or run ran, in its directory.
pub const PROFILES_RECORD: &str = crate::dir::PROFILES_RECORD;

/// One profile a run had in force: where (`m2s`, or `m2s from 3 s`), its name,
/// description and configured figures, and a fingerprint of everything it
/// holds (SHA-256 of its validated form, trace rows and seed included).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileRecord {
    /// `m2s`, `s2m`, or `m2s from 3 s` for a scheduled switch.
    pub used: String,
    /// Its name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// Its configured figures.
    pub configured: teleop_common::network::ConfiguredLink,
    /// SHA-256 of its validated form.
    pub fingerprint: String,
}

/// The profiles `sc` has in force, at the start and scheduled.
pub fn profile_records(sc: &Scenario) -> Vec<ProfileRecord> {
    use teleop_common::vocab::Direction;
    let record = |used: String, p: &teleop_common::network::Profile| ProfileRecord {
        used,
        name: p.name.clone(),
        description: p.description.clone(),
        configured: teleop_common::network::ConfiguredLink::of(p),
        fingerprint: sha256_hex(format!("{p:?}").as_bytes()),
    };
    let mut out = Vec::new();
    for d in Direction::ALL {
        out.push(record(d.name().to_string(), &sc.network.profile(d)));
    }
    for sw in &sc.schedule {
        for (d, p) in [(Direction::MasterToSlave, &sw.m2s), (Direction::SlaveToMaster, &sw.s2m)] {
            if let Some(p) = p {
                out.push(record(format!("{} from {} s", d.name(), sw.at_s), p));
            }
        }
    }
    out
}

/// Writes `out/profiles.json`: the profiles the run has in force.
pub fn keep_profiles_record(sc: &Scenario, out: &Path) -> Result<()> {
    crate::rows::write_replacing(
        &out.join(PROFILES_RECORD),
        serde_json::to_string_pretty(&profile_records(sc))? + "\n",
    )
}

/// The profiles of `sc` (as it loads now) that differ from those `dir`'s run
/// recorded, in words; empty when they agree or nothing was recorded.
pub fn profiles_changed(sc: &Scenario, dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join(PROFILES_RECORD)) else { return Vec::new() };
    let Ok(then) = serde_json::from_str::<Vec<ProfileRecord>>(&text) else {
        return vec![format!("{} is unreadable", dir.join(PROFILES_RECORD).display())];
    };
    let now = profile_records(sc);
    if then.len() != now.len() {
        return vec![format!("{} profiles then, {} now", then.len(), now.len())];
    }
    then.iter()
        .zip(&now)
        .filter(|(a, b)| a.fingerprint != b.fingerprint)
        .map(|(a, b)| format!("{}: {} then, {} ({}) now", a.used, a.name, b.name, b.configured.delay_words()))
        .collect()
}

/// SHA-256 of `bytes`, in hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Copies the scenario file the run reads into `out/scenario.toml` (unless it
/// is that file) and returns its text's SHA-256: a later `teleop report` runs
/// from the copy, whatever sits at the old path then.
pub fn keep_scenario_copy(scenario: Option<&Path>, out: &Path) -> Result<Option<String>> {
    let Some(path) = scenario else { return Ok(None) };
    let text = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let copy = out.join(SCENARIO_COPY);
    let same = matches!((path.canonicalize(), copy.canonicalize()), (Ok(a), Ok(b)) if a == b);
    if !same {
        crate::rows::write_replacing(&copy, &text)?;
    }
    Ok(Some(sha256_hex(&text)))
}
