//! `teleop profile list|show|from-ping`.

use anyhow::{Context, Result, bail};
use teleop_common::network::{BaseDelay, Profile, library_names, trace_from_ping};

use teleop_common::vocab::Direction;

use crate::cli::{ProfileCmd, SwapDirection};

/// How long `teleop profile set` waits for the channel's answer.
const ANSWER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// `teleop profile set`: asks the instance's channel to swap, prints its answer.
pub fn set(instance: &str, direction: SwapDirection, profile: &str) -> Result<()> {
    use teleop_runtime::wire::{ProfileRequest, check_instance};
    check_instance(instance).map_err(|e| anyhow::anyhow!(e))?;
    // A file is sent as an absolute path so that the channel finds it.
    let p = std::path::Path::new(profile);
    let target =
        if p.exists() { std::fs::canonicalize(p)?.display().to_string() } else { profile.to_string() };
    let directions: &[Direction] = match direction {
        SwapDirection::M2s => &[Direction::MasterToSlave],
        SwapDirection::S2m => &[Direction::SlaveToMaster],
        SwapDirection::Both => &Direction::ALL,
    };
    let dirs = directions.iter().fold(0, |bits, d| bits | ProfileRequest::bit(*d));
    let req = ProfileRequest::new(dirs, &target).ok_or_else(|| anyhow::anyhow!("profile path too long"))?;
    let ipc = teleop_runtime::ipc::Ipc::new(instance, "profile-set")?;
    let client = ipc.profile_client()?;
    let pending = client.send_copy(req).context("sending the request")?;
    let t0 = std::time::Instant::now();
    while t0.elapsed() < ANSWER_TIMEOUT {
        if let Ok(Some(r)) = pending.receive() {
            let msg = r.payload().message();
            if r.payload().accepted == 1 {
                crate::console::out(&msg);
                return Ok(());
            }
            anyhow::bail!("the channel refused the profile, the old one stays in force: {msg}");
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    anyhow::bail!(
        "no answer from a channel in instance {instance:?} within {ANSWER_TIMEOUT:?} (is a run going?)"
    )
}

/// A one-line account of a profile.
pub fn describe(p: &Profile) -> String {
    let delay = match &p.delay {
        BaseDelay::Constant(d) => format!("{:.1} ms", d * 1e3),
        BaseDelay::Sinusoid { mean_s, amplitude_s, period_s, .. } => {
            format!("{:.1} ± {:.1} ms sinusoid, period {period_s} s", mean_s * 1e3, amplitude_s * 1e3)
        }
        BaseDelay::Schedule(points) => format!("schedule of {} points", points.len()),
    };
    let mut parts = vec![match &p.trace {
        Some(trace) => format!(
            "trace of {} rows over {:.1} s{}",
            trace.rows().len(),
            trace.period_s(),
            if trace.looped() { ", looped" } else { "" }
        ),
        None => delay,
    }];
    if let Some(j) = p.jitter {
        parts.push(
            format!("{:?} jitter σ {:.2} ms, ρ {}", j.distribution, j.std_dev_s() * 1e3, j.correlation)
                .to_lowercase(),
        );
    }
    let rate = p.loss.expected_rate();
    if rate > 0.0 {
        parts.push(format!("loss {:.2}%", rate * 100.0));
    }
    if p.duplicate > 0.0 {
        parts.push(format!("duplicates {:.2}%", p.duplicate * 100.0));
    }
    parts.push(format!("{:?}", p.ordering).to_lowercase());
    parts.join(", ")
}

/// Runs a `teleop profile` subcommand.
pub fn run(cmd: &ProfileCmd) -> Result<()> {
    match cmd {
        ProfileCmd::List => {
            if let Some(dir) = teleop_common::network::library_dir()
                && !dir.is_dir()
            {
                bail!(
                    "the profile library {} is not a directory (TELEOP_PROFILES = {:?}); allowed: a directory of \
                     profile .toml files, or TELEOP_PROFILES unset for the shipped library",
                    dir.display(),
                    std::env::var("TELEOP_PROFILES").unwrap_or_default()
                );
            }
            let names = library_names();
            if names.is_empty() {
                bail!(
                    "the profile library {} holds no profile (.toml file)",
                    teleop_common::network::library()
                );
            }
            crate::console::out(&format!("profiles in {}:", teleop_common::network::library()));
            for name in names {
                let p = Profile::load(&name)?;
                crate::console::out(&format!("  {name:<16} {}", p.description));
                crate::console::out(&format!("  {:<16} {}", "", describe(&p)));
            }
        }
        ProfileCmd::Show { name } => {
            let p = Profile::load(name)?;
            crate::console::out(&format!(
                "# {}: {}\n# {}\n# seed {}, max delay ≈ {:.1} ms",
                p.name,
                p.description,
                describe(&p),
                p.seed,
                p.max_delay_s() * 1e3
            ));
            if let Some(b) = p.loss.expected_burst() {
                crate::console::out(&format!(
                    "# expected loss rate {:.3}%, mean loss burst {b:.2} samples",
                    p.loss.expected_rate() * 100.0
                ));
            }
            crate::console::print(&Profile::text_of(name)?);
        }
        ProfileCmd::Set { instance, direction, profile } => set(instance, *direction, profile)?,
        ProfileCmd::FromPing { file, interval, out, force } => {
            if let Some(o) = out {
                let same = matches!((o.canonicalize(), file.canonicalize()), (Ok(a), Ok(b)) if a == b);
                if same {
                    bail!("--out {}: is the input; allowed: another file", o.display());
                }
                if o.exists() && !force {
                    bail!(
                        "--out {}: exists; allowed: a file that does not exist yet, or --force",
                        o.display()
                    );
                }
            }
            if !(interval.is_finite() && *interval > 0.0 && *interval <= 3600.0) {
                bail!("--interval {interval}: allowed: a finite number of seconds > 0 and <= 3600");
            }
            let text =
                std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
            let csv = trace_from_ping(&text, *interval)
                .with_context(|| format!("converting {}", file.display()))?;
            match out {
                Some(o) => std::fs::write(o, csv).with_context(|| format!("writing {}", o.display()))?,
                None => crate::console::print(&csv),
            }
        }
    }
    Ok(())
}
