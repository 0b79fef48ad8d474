//! A run's results from its logs: `master.csv`, `slave.csv`, `summary.json`
//! (through `teleop_record::convert`), and with pages the figures and
//! `report.html` (through `teleop_viz`); across two hosts, one host's results
//! or the merge of both; the exit code of a finished run.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use teleop_common::scenario::Scenario;
use teleop_common::theorem::predict;
use teleop_common::vocab::{ClockMode, Direction, PerRole, Process};
use teleop_record::convert::{Converted, Predictions, RunInputs};
use teleop_record::hosts::RemoteLogs;
use teleop_record::logs::read_side_logs;
use teleop_record::outcome::outcome_from_logs_of;
pub use teleop_record::outcome::{Ending, Outcome, Verdict};
use teleop_record::rows::write_side_csv;
use teleop_record::summary::RunReport;
use teleop_runtime::args::ProcessConfig;

/// The exit code of a run ([`Verdict::exit_code`]), with the line that says
/// why ([`Verdict::message`]) on stderr.
pub fn report_outcome(verdict: &Verdict, out: &Path) -> ExitCode {
    if let Some(line) = verdict.message(out) {
        crate::console::err(&line);
    }
    ExitCode::from(verdict.exit_code())
}

/// Writes `dir/recording.mcap` (`--mcap` on `run` and `sim`) and says so on stderr.
pub fn export_mcap_beside(dir: &Path) -> Result<()> {
    let (out, stats) = teleop_record::mcap::export_beside(dir)?;
    let total: u64 = stats.messages.values().sum();
    crate::console::err(&format!("[launch] MCAP: {} ({total} messages)", out.display()));
    for note in &stats.notes {
        crate::console::err(&format!("[launch] MCAP note: {note}"));
    }
    Ok(())
}

/// What a run's results are made from: its directory, scenario, clock,
/// instance and outcome, and with `pages` (the scenario's sections of the
/// page) its figures and `report.html` too.
#[derive(Debug)]
pub struct ResultsOf<'a> {
    /// The run directory.
    pub dir: &'a Path,
    /// The scenario it ran.
    pub scenario: &'a Scenario,
    /// Its clock.
    pub clock: ClockMode,
    /// Its iceoryx2 instance.
    pub instance: &'a str,
    /// How supervision ended.
    pub outcome: &'a Outcome,
    /// The scenario's sections of `report.html` (`None`: no figures, no page).
    pub pages: Option<Vec<teleop_viz::plots::Section>>,
}

/// Reads the logs in the run directory (each process's, and its restarts')
/// and writes the `sim` outputs plus timing and safety; with pages, also the
/// figures and `report.html`.
pub fn convert(r: ResultsOf<'_>) -> Result<RunReport> {
    convert_from(r, None)
}

/// The results of one host of a run across two hosts. The master host with
/// the slave host's logs (fetched by its bridge) writes the merged results of
/// the run, as a same-host run does; otherwise a host writes its own side's
/// CSV and says where the rest is (`None`).
pub fn split_results(r: ResultsOf<'_>, role: teleop_common::control::Role) -> Result<Option<RunReport>> {
    let (out, sc, instance) = (r.dir, r.scenario, r.instance);
    let config = ProcessConfig::read(&out.join(teleop_runtime::args::CONFIG_FILE))?;
    let link = config.split.as_ref().map_or(instance.to_string(), |s| s.link.clone());
    if role == teleop_common::control::Role::Master
        && let Some(remote) = RemoteLogs::of(out, &link)
    {
        let outcome = with_remote_outcome(r.outcome, &remote.dir, sc)?;
        return convert_from(ResultsOf { clock: ClockMode::Realtime, outcome: &outcome, ..r }, Some(&remote))
            .map(Some);
    }
    let process = Process::from(role);
    let log = read_side_logs(out, process)?;
    let csv = out.join(format!("{}.csv", process.name()));
    write_side_csv(&csv, &log.records())?;
    let bridge = teleop_record::hosts::BridgeReport::read(out);
    crate::console::out(&format!("this host's side: {}", csv.display()));
    if let Some(b) = &bridge {
        crate::console::out(&format!(
            "bridge: sent {}, received {} (seq gaps {}){}",
            b.sent,
            b.received,
            b.seq_gaps,
            b.fetch_error
                .as_ref()
                .map_or_else(String::new, |e| format!("; the slave host's logs were not fetched: {e}"))
        ));
    }
    crate::console::out(&match role {
        teleop_common::control::Role::Slave => {
            "the merged results of the run are written on the master host (or: teleop merge MASTER_DIR SLAVE_DIR)".to_string()
        }
        teleop_common::control::Role::Master => format!(
            "the slave host's logs are missing: copy its run directory here and run teleop merge {} SLAVE_DIR",
            out.display()
        ),
    });
    Ok(None)
}

/// The supervisor's outcome on the master host with the slave host's own
/// (read from its logs: a process there that died or stopped early).
pub fn with_remote_outcome(outcome: &Outcome, remote: &Path, sc: &Scenario) -> Result<Outcome> {
    // Interrupted on either host, the stop was relayed to the slave host:
    // its processes' early ends are that stop.
    let stop_asked = outcome.ending == Ending::Interrupted;
    let theirs = outcome_from_logs_of(remote, sc, &[Process::Slave, Process::Channel], stop_asked)?;
    Ok(outcome.with_remote(theirs))
}

/// Theorem 2's predictions for the controllers `sc` builds (MODEL §9).
pub fn predictions(sc: &Scenario) -> Predictions {
    let sim = crate::simulate::simulation(sc);
    Predictions {
        pair: predict(sim.master(), sim.slave()),
        per_side: PerRole {
            master: teleop_common::theorem::predict_side(sim.master()),
            slave: teleop_common::theorem::predict_side(sim.slave()),
        },
    }
}

/// [`convert`] of a run across two hosts: with the slave host's logs (`remote`).
pub fn convert_from(r: ResultsOf<'_>, remote: Option<&RemoteLogs>) -> Result<RunReport> {
    let predictions = predictions(r.scenario);
    let inputs = RunInputs {
        dir: r.dir,
        remote,
        scenario: r.scenario,
        clock: r.clock,
        instance: r.instance,
        outcome: r.outcome,
        predictions: &predictions,
    };
    let converted = teleop_record::convert::convert(&inputs)?;
    if let Some(scenario) = r.pages {
        draw_run(r.dir, r.scenario, r.clock, &converted, scenario)?;
    }
    Ok(converted.report)
}

/// A run's figures (each side's, the channel's delays) and `report.html`.
fn draw_run(
    out: &Path,
    sc: &Scenario,
    clock: ClockMode,
    converted: &Converted,
    scenario: Vec<teleop_viz::plots::Section>,
) -> Result<()> {
    let Converted { report, records, channel } = converted;
    let mut traces = teleop_viz::figures::Traces::new(sc.ticks());
    records.master.iter().for_each(|r| traces.master.observe(r));
    records.slave.iter().for_each(|r| traces.slave.observe(r));
    traces.finish();
    let mut figs = teleop_viz::figures::run_figures(&traces, true);
    let rate = sc.timing.rate_hz;
    let delays = |d: Direction| -> Vec<(f64, f64)> {
        channel
            .samples
            .iter()
            .filter(|s| s.direction == d)
            .map(|s| (s.seq as f64 / rate, s.usable_ns().saturating_sub(s.tick_mono_ns) as f64 / 1e6))
            .collect()
    };
    figs.extend(teleop_viz::figures::channel_delay_figure(
        Direction::ALL.map(|d| (d.name(), delays(d))),
        sc.ticks(),
    ));
    let figures = teleop_viz::figures::write(out, &figs)?;
    teleop_viz::pages::single(
        out,
        &format!(
            "teleop run: {} ({}, {} clock)",
            report.summary.scenario,
            report.summary.controller_label(),
            clock.name()
        ),
        &report.summary,
        Some(teleop_record::summary::runtime_table(report)),
        scenario,
        figures,
    )
}
