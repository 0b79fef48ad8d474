//! `teleop report` on a simulation: the scenario it ran (from its kept copy,
//! checked against the SHA-256 it recorded) and the simulation run again,
//! each result file said to be identical or changed.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use super::{
    INCOMPLETE_MARKER, PROFILES_RECORD, SCENARIO_COPY, SimConfig, print_results, profiles_changed,
    result_files, sha256_hex, simulate_config,
};

/// A digest of a file's bytes (none if it is missing), read in pieces.
fn digest(path: &Path) -> Option<u64> {
    use std::hash::Hasher;
    use std::io::Read;
    let mut f = std::fs::File::open(path).ok()?;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).ok()?;
        if n == 0 {
            return Some(h.finish());
        }
        h.write(&buf[..n]);
    }
}

/// The scenario a simulation or run ran: its copy in `dir` when it kept one
/// (the file at the old path may have changed or gone; relative profile
/// paths still resolve beside the original), checked against the SHA-256
/// that `sim.json` or `process.json` recorded.
pub fn scenario_of_run(
    dir: &Path,
    original: Option<&Path>,
    sha256: Option<&str>,
    overrides: &teleop_common::scenario::Overrides,
) -> Result<teleop_common::scenario::Scenario> {
    let copy = dir.join(SCENARIO_COPY);
    let (Some(original), Some(want)) = (original, sha256) else {
        let sc = overrides.load(original)?;
        warn_of_changed_profiles(dir, &sc);
        return Ok(sc);
    };
    let text = std::fs::read(&copy).with_context(|| {
        format!(
            "reading {} (the run's copy of {}; the run directory is incomplete)",
            copy.display(),
            original.display()
        )
    })?;
    let got = sha256_hex(&text);
    if got != want {
        bail!(
            "{}: sha256 {got}, but sim.json recorded {want} for the scenario this run ran: the copy was edited, \
             or these files are of two runs",
            copy.display()
        );
    }
    if std::fs::read(original).map(|t| sha256_hex(&t)).ok().as_deref() != Some(want) {
        crate::console::err(&format!(
            "[report] {} changed or is gone since the run; re-simulating from the run's copy {}",
            original.display(),
            copy.display()
        ));
    }
    let text = String::from_utf8(text).with_context(|| format!("{}: not UTF-8", copy.display()))?;
    let base = original.parent().unwrap_or(Path::new("."));
    let sc = teleop_common::scenario::Scenario::from_toml_str(&text, &copy.display().to_string(), base)
        .map_err(teleop_common::scenario::LoadError::from)?;
    let sc = overrides.apply(sc)?;
    warn_of_changed_profiles(dir, &sc);
    Ok(sc)
}

/// Says so when a profile the scenario names is not the one the run ran (the
/// file or the library changed since): its figures are of today's profile.
fn warn_of_changed_profiles(dir: &Path, sc: &teleop_common::scenario::Scenario) {
    let changed = profiles_changed(sc, dir);
    if !changed.is_empty() {
        crate::console::err(&format!(
            "teleop: warning: the profiles the scenario names are not those the run ran ({}; see {}): what \
             depends on them is of today's",
            changed.join("; "),
            dir.join(PROFILES_RECORD).display()
        ));
    }
}

/// `teleop report` on a simulation: runs it again from its `sim.json` (the
/// same scenario file, overrides and controllers) and says, per result file,
/// whether it came out identical. The simulation is deterministic: with the
/// same scenario file and the same teleop every file is identical.
pub fn resimulate(dir: &Path) -> Result<ExitCode> {
    let config = SimConfig::read(dir)?;
    let sc = scenario_of_run(
        dir,
        config.scenario.as_deref(),
        config.scenario_sha256.as_deref(),
        &config.overrides,
    )?;
    let files = result_files(&config)?;
    let interrupted = dir.join(INCOMPLETE_MARKER).exists();
    let before: Vec<Option<u64>> = files.iter().map(|f| digest(&dir.join(f))).collect();
    let summaries = simulate_config(&config, &sc, dir)?;
    let code = print_results(&sc, &summaries, dir);
    let mut changed = Vec::new();
    for (f, old) in files.iter().zip(before) {
        let word = match (old, digest(&dir.join(f))) {
            (None, _) => "rebuilt (it was missing)",
            (Some(a), Some(b)) if a == b => "identical",
            _ if interrupted => "rebuilt (the simulation had been interrupted while writing it)",
            _ => {
                changed.push(f.display().to_string());
                "changed"
            }
        };
        crate::console::out(&format!("{}: {word}", f.display()));
    }
    crate::console::out(&format!(
        "re-simulated {} from {}: {}",
        dir.display(),
        config.scenario.as_ref().map_or_else(|| "the paper's scenario".into(), |p| p.display().to_string()),
        if changed.is_empty() {
            "every result reproduced".to_string()
        } else {
            format!("{} changed (a different scenario file or teleop)", changed.join(", "))
        }
    ));
    Ok(code)
}
