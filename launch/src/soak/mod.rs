//! `teleop soak`: the three processes for minutes or hours, the scenario's human
//! input repeating, with a live progress line and a `soak.json` of every loop's
//! timing (hdrhistogram, serialised), misses, losses, memory and CPU.
//!
//! The sides log timing only (a few dozen bytes a tick); the launcher follows the
//! logs while they grow for the live figures and samples each process's RSS and
//! CPU time from `/proc` once a second.

//!
//! The module is the soak's parts: `live` (the progress line from the growing
//! logs), [`resources`] (`/proc` samples), [`analysis`] (logs to report),
//! [`model`] (the typed `soak.json`), [`render`] (files, plots, page, tables);
//! this file holds the two commands.

pub mod analysis;
pub mod host;
mod live;
pub mod model;
pub mod render;
pub mod resources;

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use teleop_common::vocab::{ClockMode, PerProcess, Process};

use analysis::baseline_of;
pub use analysis::{analyse, interval_for};
use live::Live;
pub use model::{Baseline, SoakReport, SoakVerdict};
use render::print_tables;
pub use render::write_outputs;
pub use resources::Resources;
use resources::proc_sample;

use crate::cli::{RunArgs, SoakArgs, parse_duration_s};
use teleop_record::logs::read_side_log;

/// How often the live figures and the /proc samples are taken.
const SAMPLE_EVERY: Duration = Duration::from_secs(1);

/// `teleop soak`.
pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let duration_s = parse_duration_s(&args.duration).map_err(|e| anyhow!(e))?;
    if let Some(l) = args.max_missed_per_million
        && !(l.is_finite() && (0.0..=1e6).contains(&l))
    {
        anyhow::bail!(
            "--max-missed-per-million = {l}: allowed: held ticks per million ticks, from 0 to 1000000"
        );
    }
    let run_args = RunArgs {
        scenario: args.scenario.clone(),
        controller: None,
        instance: args.instance.clone(),
        out: args.out.clone(),
        clock: ClockMode::Realtime,
        rt: args.rt.clone(),
        soak_s: Some(duration_s),
        rate: args.rate,
        split: crate::cli::SplitArgs::default(),
        // A soak measures loop timing: a dead process ends it (a restart would
        // splice two processes' timing into one).
        on_fault: Some(teleop_common::scenario::OnFault::Stop),
        force: args.force,
        // A soak draws its own figures (timing), not a run's.
        no_plots: true,
        mcap: false,
        // A soak has its own progress line.
        quiet: true,
    };
    let bar = indicatif::ProgressBar::new(duration_s.ceil() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} / {len}s [{bar:24}] {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let plain = bar.is_hidden();
    let started = Instant::now();
    let mut last = Instant::now() - SAMPLE_EVERY;
    let mut live: Option<Live> = None;
    let resources: RefCell<PerProcess<Resources>> = RefCell::new(PerProcess::default());
    let mut poll = |pids: &[(Process, u32)], out: &Path| {
        // The logs are followed at every poll (every 10 ms): a few dozen entries
        // a time. Read once a second, a second's worth (12 000 entries at 4 kHz)
        // took the launcher milliseconds at a stretch, and a loop that woke
        // meanwhile on that CPU waited for it (BENCHMARKS.md "Exact real time").
        if live.is_none() {
            live = Live::new(out).ok();
        }
        if let Some(l) = live.as_mut() {
            l.update();
        }
        if last.elapsed() < SAMPLE_EVERY {
            return;
        }
        last = Instant::now();
        let t = started.elapsed().as_secs_f64();
        for (p, pid) in pids {
            if let Some((rss, cpu)) = proc_sample(*pid) {
                resources.borrow_mut()[*p].samples.push((t, rss, cpu));
            }
        }
        let msg = live.as_ref().map_or_else(String::new, Live::message);
        bar.set_position(t as u64);
        bar.set_message(msg.clone());
        if plain && (t as u64).is_multiple_of(10) {
            crate::console::err(&format!("[soak] {t:.0} s / {duration_s:.0} s: {msg}"));
        }
    };
    let host_before = host::before();
    let done: RefCell<Option<(PathBuf, SoakReport)>> = RefCell::new(None);
    let mut finish = |out: &Path,
                      sc: &teleop_common::scenario::Scenario,
                      _: &RunArgs,
                      outcome: &crate::run_cmd::Outcome|
     -> Result<teleop_record::outcome::Verdict> {
        bar.finish_and_clear();
        let mut report = analyse(out, duration_s, sc.timing.rate_hz, &args.instance, &resources.borrow())?;
        report.host = Some(host::after(&host_before, &[std::process::id()]));
        write_outputs(out, &report)?;
        print_tables(&report);
        crate::console::out(&format!("report: {}", out.join(teleop_record::dir::SOAK_PAGE).display()));
        *done.borrow_mut() = Some((out.to_path_buf(), report));
        Ok(teleop_record::outcome::Verdict::of(outcome))
    };
    let code = crate::run_cmd::execute(&run_args, &mut poll, &mut finish)?;
    let Some((out, mut report)) = done.into_inner() else { return Ok(code) };
    if args.baseline {
        let period_us = (1e6 / report.rate_hz).round() as u64;
        crate::console::err(&format!(
            "[soak] baseline: {} for {duration_s} s",
            crate::baseline::arguments(duration_s, period_us, &args.rt).join(" ")
        ));
        report.baseline = Some(match crate::baseline::run(duration_s, period_us, &args.rt) {
            Ok(c) => {
                for (side, s) in report.sides.iter() {
                    let p99 = s.wake_latency.quantiles.as_ref().map_or(f64::NAN, |q| q.p99);
                    crate::console::out(&format!(
                        "{}: p99 {p99:.1} µs = {:.2} × cyclictest's {:.1} µs",
                        side.name(),
                        p99 / c.p99.max(1.0),
                        c.p99
                    ));
                }
                baseline_of(&report, c)
            }
            Err(why) => {
                crate::console::err(&format!("[soak] {why}"));
                Baseline::Skipped { skipped: why }
            }
        });
    }
    if report.baseline.is_some() {
        render::print_baseline(&report);
    }
    let verdict = SoakVerdict::of(&report, args.max_missed_per_million);
    render::print_verdict(&verdict);
    let failed = !verdict.pass;
    report.verdict = Some(verdict);
    write_outputs(&out, &report)?;
    // A run that already failed or was interrupted keeps its own code.
    Ok(if failed && code == ExitCode::SUCCESS { ExitCode::from(1) } else { code })
}

/// `teleop report DIR`: rebuilds `soak.json`, the plots and `soak.html` of a soak
/// directory from its logs — after a soak that was stopped or crashed, or with a
/// newer `teleop`. Resource samples and a baseline already in `soak.json` are kept.
pub fn report(dir: &Path) -> Result<ExitCode> {
    let old: Option<SoakReport> = std::fs::read_to_string(dir.join(teleop_record::dir::SOAK))
        .ok()
        .map(|t| serde_json::from_str(&t))
        .transpose()
        .with_context(|| format!("{}: soak.json is not a soak report", dir.display()))?;
    let header = read_side_log(&teleop_record::dir::RunDir::new(dir).log(Process::Master, 0))
        .with_context(|| format!("{} is not a soak directory", dir.display()))?
        .header
        .ok_or_else(|| anyhow!("{}: master.tlog has no header", dir.display()))?;
    let resources = old.as_ref().map_or_else(PerProcess::default, |j| PerProcess {
        master: j.sides.master.process.resources.clone(),
        slave: j.sides.slave.process.resources.clone(),
        channel: j.channel.process.resources.clone(),
    });
    let duration_s = old.as_ref().map(|j| j.duration_s);
    let host = old.as_ref().and_then(|j| j.host.clone());
    // A limit given on the soak's command line stays; one taken from the
    // baseline or the default is taken again.
    let limit = old
        .as_ref()
        .and_then(|j| j.verdict.as_ref())
        .filter(|v| v.limit_from == "--max-missed-per-million")
        .map(|v| v.max_missed_per_million);
    let judged = old.as_ref().is_some_and(|j| j.verdict.is_some());
    let baseline = old.and_then(|j| j.baseline).map(|b| match b {
        Baseline::Ran { cyclictest, .. } => Ok(cyclictest),
        Baseline::Skipped { skipped } => Err(skipped),
    });
    let duration_s = match duration_s {
        Some(d) => d,
        None => {
            read_side_log(&teleop_record::dir::RunDir::new(dir).log(Process::Master, 0))?
                .tick_timings()
                .count() as f64
                / header.rate_hz
        }
    };
    let mut report = analyse(dir, duration_s, header.rate_hz, &header.instance, &resources)?;
    report.baseline = baseline.map(|b| match b {
        Ok(mut c) => {
            c.count_late((1e6 / header.rate_hz).round() as u64);
            baseline_of(&report, c)
        }
        Err(skipped) => Baseline::Skipped { skipped },
    });
    report.host = host;
    // A soak.json written before verdicts gets none (it would judge a soak by
    // a rule it did not run under).
    if judged {
        report.verdict = Some(SoakVerdict::of(&report, limit));
    }
    write_outputs(dir, &report)?;
    print_tables(&report);
    if let Some(v) = &report.verdict {
        render::print_verdict(v);
    }
    crate::console::out(&format!("report: {}", dir.join(teleop_record::dir::SOAK_PAGE).display()));
    Ok(ExitCode::SUCCESS)
}
