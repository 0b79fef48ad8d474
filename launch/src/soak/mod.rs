//! `teleop soak`: the three processes for minutes or hours, the scenario's human
//! input repeating, with a live progress line and a `soak.json` of every loop's
//! timing (hdrhistogram, serialised), misses, losses, memory and CPU.
//!
//! The sides log timing only (a few dozen bytes a tick); the launcher follows the
//! logs while they grow for the live figures and samples each process's RSS and
//! CPU time from `/proc` once a second.

//!
//! The soak's parts: `live` (the progress line from the growing logs) and
//! [`render`] (the terminal's tables, the files written) here; the typed
//! `soak.json`, the analysis of the logs, `/proc` samples and cyclictest's
//! results in `teleop_record::soak`; the plots and page in
//! `teleop_viz::soak`. This file holds the two commands.

mod live;
pub mod render;

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use teleop_common::vocab::{PerProcess, Process};
use teleop_record::outcome::Verdict;

use live::Live;
use render::print_tables;
pub use render::write_outputs;
use teleop_record::soak::analysis::baseline_of;
pub use teleop_record::soak::analysis::{analyse, interval_for};
pub use teleop_record::soak::resources::Resources;
use teleop_record::soak::resources::proc_sample;
pub use teleop_record::soak::{Baseline, SoakReport, SoakVerdict};

use crate::plan::RunPlan;
use crate::supervise::{Observer, execute};
use teleop_record::logs::read_side_log;

/// How often the live figures and the /proc samples are taken.
const SAMPLE_EVERY: Duration = Duration::from_secs(1);

/// What a soak is asked for beyond its run's plan.
#[derive(Debug, Clone)]
pub struct SoakSettings {
    /// How long (s).
    pub duration_s: f64,
    /// `--max-missed-per-million` (`None`: from the baseline, else the default).
    pub max_missed_per_million: Option<f64>,
    /// `--baseline`: cyclictest after the soak.
    pub baseline: bool,
}

/// The soak's eyes on the run: the live figures from the growing logs, the
/// `/proc` samples once a second, the progress bar.
struct Watcher {
    duration_s: f64,
    bar: indicatif::ProgressBar,
    plain: bool,
    started: Instant,
    last: Instant,
    live: Option<Live>,
    resources: PerProcess<Resources>,
}

impl Observer for Watcher {
    fn on_poll(&mut self, pids: &[(Process, u32)], out: &Path) {
        // The logs are followed at every poll (every 10 ms): a few dozen entries
        // a time. Read once a second, a second's worth (12 000 entries at 4 kHz)
        // took the launcher milliseconds at a stretch, and a loop that woke
        // meanwhile on that CPU waited for it (BENCHMARKS.md "Exact real time").
        if self.live.is_none() {
            self.live = Live::new(out).ok();
        }
        if let Some(l) = self.live.as_mut() {
            l.update();
        }
        if self.last.elapsed() < SAMPLE_EVERY {
            return;
        }
        self.last = Instant::now();
        let t = self.started.elapsed().as_secs_f64();
        for (p, pid) in pids {
            if let Some((rss, cpu)) = proc_sample(*pid) {
                self.resources[*p].samples.push((t, rss, cpu));
            }
        }
        let msg = self.live.as_ref().map_or_else(String::new, Live::message);
        self.bar.set_position(t as u64);
        self.bar.set_message(msg.clone());
        if self.plain && (t as u64).is_multiple_of(10) {
            crate::console::err(&format!("[soak] {t:.0} s / {:.0} s: {msg}", self.duration_s));
        }
    }
}

/// `teleop soak`: the run `plan` describes (a soak's: timing-only logs,
/// `on_fault = stop`), watched, analysed, judged, and with `--baseline`
/// compared with cyclictest.
pub fn soak(plan: &RunPlan, settings: &SoakSettings) -> Result<ExitCode> {
    let duration_s = settings.duration_s;
    let bar = indicatif::ProgressBar::new(duration_s.ceil() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} / {len}s [{bar:24}] {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let plain = bar.is_hidden();
    let mut watcher = Watcher {
        duration_s,
        bar,
        plain,
        started: Instant::now(),
        last: Instant::now() - SAMPLE_EVERY,
        live: None,
        resources: PerProcess::default(),
    };
    let host_before = teleop_record::soak::host::before();
    // The instance is let go once the processes ended (before cyclictest).
    let crate::supervise::Executed { out, outcome, .. } = execute(plan, &mut watcher)?;
    let (out, outcome) = (&out, &outcome);
    watcher.bar.finish_and_clear();
    let mut report =
        analyse(out, duration_s, plan.scenario.timing.rate_hz, &plan.instance, &watcher.resources)?;
    report.host = Some(teleop_record::soak::host::after(&host_before, &[std::process::id()]));
    write_outputs(out, &report)?;
    print_tables(&report);
    crate::console::out(&format!("report: {}", out.join(teleop_record::dir::SOAK_PAGE).display()));
    crate::console::out(&format!("results in {}", out.display()));
    let code = crate::results::report_outcome(&Verdict::of(outcome), out);
    if settings.baseline {
        report.baseline = Some(baseline(&report, duration_s, &plan.rt));
    }
    if report.baseline.is_some() {
        render::print_baseline(&report);
    }
    let verdict = SoakVerdict::of(&report, settings.max_missed_per_million);
    render::print_verdict(&verdict);
    let failed = !verdict.pass;
    report.verdict = Some(verdict);
    write_outputs(out, &report)?;
    // A run that already failed or was interrupted keeps its own code.
    Ok(if failed && code == ExitCode::SUCCESS { ExitCode::from(1) } else { code })
}

/// cyclictest with the soak's period and real-time settings for as long.
fn baseline(report: &SoakReport, duration_s: f64, rt: &teleop_runtime::args::RtArgs) -> Baseline {
    let period_us = (1e6 / report.rate_hz).round() as u64;
    crate::console::err(&format!(
        "[soak] baseline: {} for {duration_s} s",
        crate::baseline::arguments(duration_s, period_us, rt).join(" ")
    ));
    match crate::baseline::run(duration_s, period_us, rt) {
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
            baseline_of(report, c)
        }
        Err(why) => {
            crate::console::err(&format!("[soak] {why}"));
            Baseline::Skipped { skipped: why }
        }
    }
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
