//! The summary builder: a run's logs (each process's, its restarts', and
//! across two hosts the slave host's) become `master.csv`, `slave.csv` and
//! `summary.json` — the same files `teleop sim` writes — plus loop timing,
//! channel statistics, timeliness and safety. It draws nothing: the pages are
//! drawn from what [`convert`] returns.

use std::path::Path;

use anyhow::{Context, Result, bail};
use teleop_common::run_id::check_one_run;
use teleop_common::scenario::Scenario;
use teleop_common::theorem::Prediction;
use teleop_common::tick::TickRecord;
use teleop_common::vocab::{ClockMode, Direction, PerProcess, PerRole, Process};
use teleop_runtime::args::ProcessConfig;

use crate::dir::RunDir;
use crate::hosts::RemoteLogs;
use crate::logs::{ChannelLog, SideLog, read_channel_logs, read_side_logs};
use crate::outcome::{Outcome, sort_faults};
use crate::rows::write_side_csv;
use crate::summary::{RunOutcome, RunReport, Summary, WallWatch, channel_watch, side_faults};
use crate::timing::{channel_stats, metrics, side_timing};

/// Theorem 2's predictions for the pair and each side (MODEL §9), from the
/// controllers the scenario builds (the caller builds them: this crate knows
/// no arm or controller).
#[derive(Debug, Clone, Default)]
pub struct Predictions {
    /// The pair's (both sides NFTSM).
    pub pair: Option<Prediction>,
    /// Each side's own.
    pub per_side: PerRole<Option<Prediction>>,
}

/// What a run's results are built from.
#[derive(Debug, Clone, Copy)]
pub struct RunInputs<'a> {
    /// The run directory (the master host's, across two hosts).
    pub dir: &'a Path,
    /// Across two hosts: the slave host's logs, fetched into `dir/remote`.
    pub remote: Option<&'a RemoteLogs>,
    /// The scenario the run ran.
    pub scenario: &'a Scenario,
    /// The clock it ran on.
    pub clock: ClockMode,
    /// The iceoryx2 instance it ran in.
    pub instance: &'a str,
    /// How supervision ended (from the supervisor, or from the logs alone).
    pub outcome: &'a Outcome,
    /// Theorem 2's predictions.
    pub predictions: &'a Predictions,
}

/// What [`convert`] built: the summary (already in `summary.json`), the rows
/// of each side (already in the CSVs) and the channel's log, for the figures.
#[derive(Debug)]
pub struct Converted {
    /// The summary with its runtime sections.
    pub report: RunReport,
    /// Each side's rows, one a tick.
    pub records: PerRole<Vec<TickRecord<2>>>,
    /// The channel's log (both directions, across hosts too).
    pub channel: ChannelLog,
}

/// The logs of one run, checked to be of one run.
struct RunLogs {
    master: SideLog,
    slave: SideLog,
    channel: ChannelLog,
    swaps: Vec<teleop_common::network::SwapRecord>,
    run_id: Option<String>,
}

/// Reads the logs of a run and checks that every file names one run (files of
/// two runs are never mixed); across hosts, the slave host's too, with their
/// times moved into the master host's clock.
fn read_run_logs(dir: &Path, remote: Option<&RemoteLogs>) -> Result<RunLogs> {
    let master = read_side_logs(dir, Process::Master)?;
    let slave = read_side_logs(remote.map_or(dir, |r| &r.dir), Process::Slave)?;
    let mut channel = read_channel_logs(dir)?;
    let config_path = RunDir::new(dir).process_config();
    let config = ProcessConfig::read(&config_path).ok();
    let this_host = config.iter().map(|c| (config_path.display().to_string(), c.run_id.as_str()));
    let local_slave = if remote.is_none() { slave.run_ids.as_slice() } else { &[] };
    let run_id = check_one_run(
        this_host.chain(
            [master.run_ids.as_slice(), local_slave, channel.run_ids.as_slice()]
                .into_iter()
                .flatten()
                .map(|(f, id)| (f.clone(), id.as_str())),
        ),
    )
    .map_err(anyhow::Error::msg)?;
    let mut swaps = crate::network::read_swaps(dir)?;
    if let Some(r) = remote {
        // The master → slave direction was held by the slave host's channel.
        let theirs = read_channel_logs(&r.dir)?;
        let remote_id = check_one_run(
            [slave.run_ids.as_slice(), theirs.run_ids.as_slice()]
                .into_iter()
                .flatten()
                .map(|(f, id)| (f.clone(), id.as_str())),
        )
        .map_err(anyhow::Error::msg)?;
        // The slave host's files are of the run this master host joined.
        let peer = r.hosts.bridges.master.as_ref().map_or("", |b| b.peer_run_id.as_str());
        if let Some(theirs_id) = &remote_id
            && !peer.is_empty()
            && peer != theirs_id
        {
            bail!(
                "{}: the slave host's logs belong to run {theirs_id}, but this master host ran with the slave \
                 host's run {peer} ({}): files of two runs are never mixed",
                r.dir.display(),
                dir.join(crate::dir::BRIDGE_REPORT).display()
            );
        }
        let theirs = theirs.shifted(r.master_minus_slave_ns());
        channel = channel.with_direction_from(Direction::MasterToSlave, theirs);
        // The slave host's swap requests, for the direction it held. A swap's
        // id is its host's clock at the request: an accepted one is matched
        // by it against that host's channel log (ids stay as they are), a
        // refused one gives the time of its refusal, moved into this clock.
        let shift = r.master_minus_slave_ns();
        swaps.extend(crate::network::read_swaps(&r.dir)?.into_iter().map(|mut w| {
            if w.error.is_some() {
                w.id = (i128::from(w.id) + i128::from(shift)).clamp(0, i128::from(u64::MAX)) as u64;
            }
            w
        }));
    }
    Ok(RunLogs { master, slave, channel, swaps, run_id })
}

/// Reads the logs in `inputs.dir` and writes `master.csv`, `slave.csv` and
/// `summary.json` there; returns what it built.
pub fn convert(inputs: &RunInputs<'_>) -> Result<Converted> {
    let RunInputs { dir, remote, scenario: sc, clock, outcome, predictions, .. } = *inputs;
    let RunLogs { master, slave, channel, swaps, run_id } = read_run_logs(dir, remote)?;
    let (mr, sr) = (master.records(), slave.records());
    let limit = sc.safety.max_torque_nm;
    let safety = PerRole { master: master.safety(&mr, limit), slave: slave.safety(&sr, limit) };
    // The faults: the supervisor's, then the sides' own (a non-finite value).
    let mut faults = outcome.faults.clone();
    let (own, diverged) = side_faults(&safety, sc);
    faults.extend(own);
    sort_faults(&mut faults);
    // The tracking figures cover the run up to its first fault (after it the
    // survivors acted on stale or missing data); the CSVs keep every tick.
    // Nor past the end of what both sides logged (a run interrupted at 0.84 s
    // is valid until 0.84 s, not the scenario's end).
    let last = |r: &[TickRecord<2>]| r.last().map_or(0, |t| t.k + 1);
    let logged_s = last(&mr).min(last(&sr)) as f64 / sc.timing.rate_hz;
    let valid_until_s = faults.iter().filter_map(|f| f.t_s).fold(sc.duration_s.min(logged_s), f64::min);
    let run = RunDir::new(dir);
    write_side_csv(&run.csv(teleop_common::control::Role::Master), &mr)?;
    write_side_csv(&run.csv(teleop_common::control::Role::Slave), &sr)?;
    let m = metrics(sc.timing.dt_s(), (&master, &mr), (&slave, &sr), valid_until_s);
    let network = crate::network::run_network(&channel, sc, &swaps);
    let mut summary =
        Summary::new(sc, &m, &safety, predictions.pair.as_ref(), predictions.per_side.clone(), network);
    let mut wall = WallWatch::new(sc);
    sr.iter().for_each(|r| wall.observe(r));
    summary.notes.extend(wall.note());
    let outcome_kind = match outcome.kind() {
        RunOutcome::Interrupted => RunOutcome::Interrupted,
        _ if diverged => RunOutcome::Diverged,
        RunOutcome::Completed if !faults.is_empty() => RunOutcome::Faulted,
        k => k,
    };
    summary.record_outcome(outcome_kind, faults, valid_until_s);
    summary.hosts = remote.map(|r| r.hosts.clone());
    summary.started_unix_ns = started_unix_ns(dir, run_id.as_deref())?;
    summary.run_id = run_id;
    if clock == ClockMode::Realtime {
        summary.safety.channel = Some(channel_watch(&channel, sc.timing.period_ns()));
        for (side, log, tally) in [
            (&mut summary.safety.master, &master, &safety.master),
            (&mut summary.safety.slave, &slave, &safety.slave),
        ] {
            for (e, wall) in side.events.iter_mut().zip(log.wall_detection_ms(tally)) {
                e.wall_latency_ms = wall;
            }
        }
    }
    let report = runtime_sections(summary, inputs, PerRole { master: &master, slave: &slave }, &channel);
    let json = serde_json::to_string_pretty(&report.summary)? + "\n";
    std::fs::write(run.summary(), json).context("writing summary.json")?;
    Ok(Converted { report, records: PerRole { master: mr, slave: sr }, channel })
}

/// Tick 0's wall-clock instant, from `start.json` (none in a directory from
/// before Teleop kept it); one of another run is refused naming both.
fn started_unix_ns(dir: &Path, run_id: Option<&str>) -> Result<Option<u64>> {
    let Some(start) = crate::dir::StartRecord::read(dir)? else { return Ok(None) };
    check_one_run(
        run_id
            .map(|id| ("the logs".to_string(), id))
            .into_iter()
            .chain([(dir.join(crate::dir::START_RECORD).display().to_string(), start.run_id.as_str())]),
    )
    .map_err(anyhow::Error::msg)?;
    Ok(Some(start.epoch_unix_ns))
}

/// The runtime sections of a run's summary: each process's loop timing and
/// timeliness, each direction's samples, and (in real time) the stall episodes.
fn runtime_sections(
    mut summary: Summary,
    inputs: &RunInputs<'_>,
    sides: PerRole<&SideLog>,
    channel: &ChannelLog,
) -> RunReport {
    let sc = inputs.scenario;
    let (directions, channel_timing) = channel_stats(channel, sides, sc.timing.period_ns());
    let mut timing = PerProcess {
        master: side_timing(sides.master),
        slave: side_timing(sides.slave),
        channel: channel_timing,
    };
    if let Some(t) = crate::timeliness::timeliness(
        &channel.samples,
        channel.header.as_ref(),
        channel.format,
        sides,
        sc.timing.period_ns(),
    ) {
        timing.master.timeliness = Some(t.master);
        timing.slave.timeliness = Some(t.slave);
    }
    summary.stalls = (inputs.clock == ClockMode::Realtime).then(|| {
        crate::timeliness::stall_episodes(
            PerRole {
                master: crate::timeliness::held_runs(sides.master),
                slave: crate::timeliness::held_runs(sides.slave),
            },
            sc.timing.rate_hz,
        )
    });
    RunReport::new(summary, inputs.clock, inputs.instance, timing, directions)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `start.json` of another run is refused naming both.
    #[test]
    fn a_start_record_of_another_run_is_refused() {
        let tmp = tempfile::tempdir().expect("tempdir");
        assert_eq!(started_unix_ns(tmp.path(), Some("a")).expect("none"), None);
        let r = crate::dir::StartRecord {
            run_id: "a".into(),
            epoch_mono_ns: 5,
            epoch_unix_ns: 1_800_000_000_000_000_000,
        };
        r.write(tmp.path()).expect("write");
        assert_eq!(started_unix_ns(tmp.path(), Some("a")).expect("same run"), Some(r.epoch_unix_ns));
        let e = started_unix_ns(tmp.path(), Some("b")).unwrap_err().to_string();
        assert!(e.contains("start.json") && e.contains("run a") && e.contains("run b"), "{e}");
    }
}
