//! `teleop sim`: both sides in one process in virtual time (MODEL §2, §7).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use teleop_common::control::ControllerKind;
use teleop_common::metrics::RunMetrics;
use teleop_common::metrics::SafetyTally;
use teleop_common::plant::{ModelPlant, TwoLinkArm};
use teleop_common::scenario::{N, Scenario};
use teleop_common::sim::{Simulation, TWO_THREAD_MIN_LOOK_AHEAD};
use teleop_common::theorem::{predict, predict_side};
use teleop_common::tick::{TickOutput, TickRecord};
use teleop_common::vocab::PerRole;
use teleop_master::{ReleaseHand, ScriptedOperator};
use teleop_slave::{DampedBrake, ModelledEnvironment};

mod config;
mod rerun;

pub use config::{ControllerChoice, SIM_CONFIG_FILE, SimConfig, controllers};
pub use rerun::{resimulate, scenario_of_run};
pub use teleop_record::provenance::{
    PROFILES_RECORD, ProfileRecord, SCENARIO_COPY, keep_profiles_record, keep_scenario_copy, profile_records,
    profiles_changed, sha256_hex,
};

use crate::cli::SimArgs;
use teleop_record::dir::fresh_run_dir;
use teleop_record::rows::RecordWriter;
use teleop_record::summary::{RunOutcome, Summary, comparison_table, safety_lines, side_faults};
use teleop_viz::figures::Traces;

/// The simulation of the master crate's side and the slave crate's.
pub type SimulationOf = Simulation<
    TwoLinkArm,
    ModelPlant<TwoLinkArm, ScriptedOperator<N>, N>,
    ReleaseHand,
    ModelPlant<TwoLinkArm, ModelledEnvironment, N>,
    DampedBrake,
    N,
>;

/// Both sides of `sc` joined by its network, at tick 0: the master crate's side
/// and the slave crate's, in one process in virtual time.
pub fn simulation(sc: &Scenario) -> SimulationOf {
    sc.simulation_of(teleop_master::side(sc), teleop_slave::side(sc))
}

/// Runs one simulation of `sc` (with `kind` on both sides, if given). With
/// `dir`, streams `master.csv`/`slave.csv` there and writes `summary.json`;
/// with `traces`, also keeps the [`Traces`] the figures are drawn from. A
/// sweep point asks for neither: only the summary. With `two_threads` (a run
/// alone on the machine's cores) and `dir`, the two sides are simulated on two
/// threads where the network allows it ([`Simulation::run_on_two_threads`]:
/// the same results, bit for bit).
pub fn simulate(
    sc: &Scenario,
    kind: Option<ControllerKind>,
    dir: Option<&Path>,
    traces: bool,
    two_threads: bool,
) -> Result<(Summary, Option<Traces>)> {
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let sc = match kind {
        Some(k) => sc.clone().with_controller(k),
        None => sc.clone(),
    };
    let mut sim = simulation(&sc);
    // Before the first tick: Theorem 2 predicts from the initial state.
    let prediction = predict(sim.master(), sim.slave());
    let per_side = PerRole { master: predict_side(sim.master()), slave: predict_side(sim.slave()) };
    let mut metrics = RunMetrics::<2>::new(sc.timing.dt_s());
    let mut safety = PerRole::<SafetyTally>::default();
    let limit = sc.safety.max_torque_nm;
    // The tracking figures stop at the first fault (a side that went
    // non-finite); the safety tally and the CSVs keep every tick.
    let mut valid_until_k = u64::MAX;
    let mut wall = teleop_record::summary::WallWatch::new(&sc);
    let mut traces = traces.then(|| Traces::new(sc.ticks()));
    // What the summary and the figures keep of each tick.
    let mut observe = |m: &TickOutput<2>, s: &TickOutput<2>| {
        wall.observe(&s.record);
        safety.master.observe(&m.record, limit);
        safety.slave.observe(&s.record, limit);
        if [&m.record, &s.record].iter().any(|r| r.mode == teleop_common::safety::Mode::Faulted) {
            valid_until_k = valid_until_k.min(m.record.k);
        }
        if m.record.k < valid_until_k {
            metrics.observe(&m.record, &s.record);
        }
        if let Some(t) = traces.as_mut() {
            t.master.observe(&m.record);
            t.slave.observe(&s.record);
        }
    };
    let written = match dir {
        Some(dir) if two_threads && sim.look_ahead_ticks() >= TWO_THREAD_MIN_LOOK_AHEAD => {
            // The master side on a second thread, each thread writing its own
            // side's rows (formatting 370 000 floats costs as much as
            // simulating them): the same bytes as one thread, in half the time.
            let mut master_csv = RecordWriter::create::<2>(&dir.join(teleop_record::dir::MASTER_CSV))?;
            let mut slave_csv = RecordWriter::create::<2>(&dir.join(teleop_record::dir::SLAVE_CSV))?;
            let (mut master_written, mut slave_written) = (Ok(()), Ok(()));
            sim.run_on_two_threads(
                sc.ticks(),
                |m| {
                    if master_written.is_ok() {
                        master_written = master_csv.write(&m.record);
                    }
                },
                |m, s| {
                    observe(m, s);
                    if slave_written.is_ok() {
                        slave_written = slave_csv.write(&s.record);
                    }
                },
            );
            master_written
                .and(slave_written)
                .and_then(|()| master_csv.finish())
                .and_then(|()| slave_csv.finish())
        }
        _ => run_writing_on_a_second_thread(&mut sim, sc.ticks(), dir, &mut observe),
    };
    written?;
    if let Some(t) = traces.as_mut() {
        t.finish();
    }
    metrics.finish(sim.master().state().q.into(), sim.slave().state().q.into());
    let network = teleop_record::summary::NetworkSummary::of_simulation(&sim, sc.timing.rate_hz);
    let mut summary = Summary::new(&sc, &metrics, &safety, prediction.as_ref(), per_side, network);
    summary.notes.extend(wall.note());
    let (faults, diverged) = side_faults(&safety, &sc);
    if !faults.is_empty() {
        let until = faults.iter().filter_map(|f| f.t_s).fold(sc.duration_s, f64::min);
        let kind = if diverged { RunOutcome::Diverged } else { RunOutcome::Faulted };
        summary.record_outcome(kind, faults, until);
    }
    if let Some(dir) = dir {
        let json = serde_json::to_string_pretty(&summary)? + "\n";
        let path = dir.join(teleop_record::dir::SUMMARY);
        teleop_record::rows::write_replacing(&path, json)?;
    }
    Ok((summary, traces))
}

/// [`Simulation::run`] with `observe` on each tick, the CSV rows (with `dir`)
/// formatted on a second thread while the simulation runs: batches of records
/// go through a bounded channel, so memory stays flat.
fn run_writing_on_a_second_thread(
    sim: &mut SimulationOf,
    ticks: u64,
    dir: Option<&Path>,
    observe: &mut dyn FnMut(&TickOutput<2>, &TickOutput<2>),
) -> Result<()> {
    const BATCH: usize = 512;
    type Batch = Vec<(TickRecord<2>, TickRecord<2>)>;
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(4);
        let writer = dir.map(|d| {
            let (mp, sp) = (d.join(teleop_record::dir::MASTER_CSV), d.join(teleop_record::dir::SLAVE_CSV));
            scope.spawn(move || -> Result<()> {
                let (mut wm, mut ws) = (RecordWriter::create::<2>(&mp)?, RecordWriter::create::<2>(&sp)?);
                for batch in rx {
                    for (m, s) in &batch {
                        wm.write(m)?;
                        ws.write(s)?;
                    }
                }
                wm.finish()?;
                ws.finish()
            })
        });
        let mut batch: Batch = Vec::with_capacity(BATCH);
        let mut sender = writer.is_some().then_some(tx);
        sim.run(ticks, |m, s| {
            observe(m, s);
            if let Some(tx) = &sender {
                batch.push((m.record, s.record));
                if batch.len() == BATCH
                    && tx.send(std::mem::replace(&mut batch, Vec::with_capacity(BATCH))).is_err()
                {
                    // The writer stopped on an error; it is reported below.
                    sender = None;
                }
            }
        });
        if let Some(tx) = sender.take()
            && !batch.is_empty()
        {
            let _ = tx.send(batch);
        }
        match writer {
            Some(h) => h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("the CSV writer thread panicked"))),
            None => Ok(()),
        }
    })
}

/// Writes a simulation's figures and its `report.html` into `dir`.
fn write_pages(dir: &Path, config: &SimConfig, summary: &Summary, traces: &Traces) -> Result<()> {
    let figures = teleop_viz::figures::write(dir, &teleop_viz::figures::run_figures(traces, false))?;
    teleop_viz::pages::single(
        dir,
        &format!("teleop sim: {} ({})", summary.scenario, summary.controller_label()),
        summary,
        None,
        teleop_viz::pages::scenario_sections(config.scenario.as_deref(), &config.overrides),
        figures,
    )
}

/// Prints a simulation's results and returns its exit code: 1 if a run
/// faulted, 3 if one diverged, 4 if a side ended in its safe state (a link
/// loss that never resumed), 0 otherwise (a warning line after link losses
/// that all resumed).
pub fn print_results(sc: &Scenario, summaries: &[Summary], out: &Path) -> ExitCode {
    let net = |p: Option<&teleop_common::network::Profile>, t: f64| {
        p.map_or_else(|| format!("{t} s"), |p| format!("profile {}", p.name))
    };
    crate::console::out(&format!(
        "scenario {} — m2s {}, s2m {}, {} ticks at {} Hz",
        sc.name,
        net(sc.network.m2s.as_ref(), sc.network.tm_s),
        net(sc.network.s2m.as_ref(), sc.network.ts_s),
        sc.ticks(),
        sc.timing.rate_hz
    ));
    crate::console::print(&comparison_table(summaries));
    // The network's fates do not depend on the controller: one run's segments
    // stand for all.
    if let Some(first) = summaries.first() {
        crate::console::print(&first.network.lines());
    }
    for s in summaries {
        let sides = [&s.safety.master, &s.safety.slave];
        if sides.iter().any(|side| side.timeline.len() > 1)
            || s.outcome != RunOutcome::Completed
            || !s.notes.is_empty()
        {
            for line in safety_lines(s).lines() {
                crate::console::out(&format!("{:<7} {line}", s.controller_label()));
            }
        }
    }
    crate::console::out(&format!("results in {}", out.display()));
    let faulted: Vec<String> = summaries
        .iter()
        .filter(|s| matches!(s.outcome, RunOutcome::Faulted | RunOutcome::Diverged))
        .map(|s| {
            format!(
                "{}: {}",
                s.controller_label(),
                s.faults.iter().map(|f| f.cause.as_str()).collect::<Vec<_>>().join("; ")
            )
        })
        .collect();
    if !faulted.is_empty() {
        crate::console::err(&format!("teleop: error: {}", faulted.join("; ")));
        let diverged = summaries.iter().any(|s| s.outcome == RunOutcome::Diverged);
        return ExitCode::from(if diverged { 3 } else { 1 });
    }
    let losses: usize = summaries.iter().map(|s| s.safety.link_losses()).sum();
    let unresumed: Vec<String> = summaries
        .iter()
        .flat_map(|s| s.safety.unresumed().into_iter().map(|u| format!("{}: {u}", s.controller_label())))
        .collect();
    if !unresumed.is_empty() {
        crate::console::err(&format!(
            "teleop: warning: {losses} link loss(es), not all resumed: {}; see safety in each summary.json",
            unresumed.join("; ")
        ));
        return ExitCode::from(teleop_record::summary::UNRESUMED_EXIT);
    }
    if losses > 0 {
        crate::console::err(&format!(
            "teleop: warning: {losses} link loss(es), all resumed; see safety in each summary.json"
        ));
    }
    ExitCode::SUCCESS
}

/// `teleop sim` without printing: the scenario, one summary per controller, and the
/// output directory.
pub fn run_quiet(args: &SimArgs) -> Result<(Scenario, Vec<Summary>, PathBuf)> {
    // `--controller` is not an override here: `all` and `scenario` are sim's own.
    // The scenario is loaded from its absolute path (as `sim.json` records it)
    // before `--controller` is read, so that a bad scenario is named first.
    let absolute =
        args.scenario.scenario.as_ref().map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone()));
    let sc = args.scenario.overrides().load(absolute.as_deref())?;
    let config = SimConfig::of(args, ControllerChoice::parse(&args.controller)?);
    let kinds = config.controller.kinds();
    let files = 2 * kinds.len() as u64;
    teleop_record::dir::check_disk(
        args.out.as_deref().unwrap_or(Path::new("runs")),
        &[teleop_record::dir::DiskNeed {
            what: format!("{files} CSVs of {} rows", sc.ticks() + 1),
            bytes: files * (sc.ticks() + 1) * teleop_record::dir::CSV_ROW_BYTES,
        }],
    )?;
    let out: PathBuf = match &args.out {
        Some(d) => {
            teleop_record::dir::check_out_dir(d, args.force)?;
            d.clone()
        }
        None => fresh_run_dir(&format!("sim-{}", sc.name))?,
    };
    let summaries = simulate_config(&config, &sc, &out)?;
    Ok((sc, summaries, out))
}

/// Runs the simulation `config` describes (its scenario `sc` loaded) into
/// `out`, writing `sim.json` first, and its figures and `report.html` unless
/// `config.plots` is off.
pub fn simulate_config(config: &SimConfig, sc: &Scenario, out: &Path) -> Result<Vec<Summary>> {
    Ok(simulate_config_traced(config, sc, out)?.into_iter().map(|(s, _)| s).collect())
}

/// [`simulate_config`], also handing back each run's traces (with plots on).
pub fn simulate_config_traced(
    config: &SimConfig,
    sc: &Scenario,
    out: &Path,
) -> Result<Vec<(Summary, Option<Traces>)>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut config = config.clone();
    if config.run_id.is_empty() {
        config.run_id = teleop_common::run_id::new_run_id();
    }
    if config.scenario_sha256.is_none() {
        config.scenario_sha256 = keep_scenario_copy(config.scenario.as_deref(), out)?;
    }
    if !out.join(PROFILES_RECORD).exists() {
        keep_profiles_record(sc, out)?;
    }
    let config = &config;
    // Until every file is written the directory says it is partial: a sim
    // interrupted (Ctrl-C) or failed midway leaves this marker beside its
    // truncated files, and `teleop report` rebuilds them.
    let marker = out.join(INCOMPLETE_MARKER);
    teleop_record::rows::write_replacing(
        &marker,
        "teleop was writing this directory and did not finish (interrupted or failed): its files are \
         partial; teleop report DIR runs the simulation again\n",
    )?;
    let path = out.join(SIM_CONFIG_FILE);
    teleop_record::rows::write_replacing(&path, serde_json::to_string_pretty(config)? + "\n")?;
    let kinds = config.controller.kinds();
    let one = |k: Option<ControllerKind>, dir: PathBuf| -> Result<(Summary, Option<Traces>)> {
        // One run alone has the cores to itself; the six of `all` share them.
        let alone = config.controller != ControllerChoice::All;
        let (mut summary, traces) = simulate(sc, k, Some(&dir), config.plots, alone)?;
        summary.run_id = Some(config.run_id.clone());
        summary.started_unix_ns = config.started_unix_ns;
        teleop_record::rows::write_replacing(
            &dir.join(teleop_record::dir::SUMMARY),
            serde_json::to_string_pretty(&summary)? + "\n",
        )?;
        if let Some(t) = &traces {
            write_pages(&dir, config, &summary, t)?;
        }
        Ok((summary, traces))
    };
    if config.controller == ControllerChoice::All {
        // The six runs are independent: spread them over the cores.
        let results: Vec<Result<(Summary, Option<Traces>)>> = std::thread::scope(|scope| {
            let handles: Vec<_> = kinds
                .iter()
                .map(|&k| {
                    let dir = out.join(k.map_or("scenario", |k| k.name()));
                    scope.spawn(move || one(k, dir))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a simulation thread panicked"))))
                .collect()
        });
        let runs = results.into_iter().collect::<Result<Vec<_>>>()?;
        let summaries: Vec<Summary> = runs.iter().map(|(s, _)| s.clone()).collect();
        if config.plots {
            let labelled: Vec<(String, &Traces)> =
                runs.iter().filter_map(|(s, t)| Some((s.controller_label(), t.as_ref()?))).collect();
            let figures =
                teleop_viz::figures::write(out, &teleop_viz::figures::comparison_figures(&labelled))?;
            let subdirs: Vec<String> =
                kinds.iter().map(|k| k.map_or("scenario", |k| k.name()).to_string()).collect();
            teleop_viz::pages::comparison(
                out,
                &format!("teleop sim: {}, every controller", sc.name),
                &summaries,
                &subdirs,
                teleop_viz::pages::scenario_sections(config.scenario.as_deref(), &config.overrides),
                figures,
            )?;
        }
        std::fs::remove_file(&marker).with_context(|| format!("removing {}", marker.display()))?;
        Ok(runs)
    } else {
        let run = one(kinds[0], out.to_path_buf())?;
        std::fs::remove_file(&marker).with_context(|| format!("removing {}", marker.display()))?;
        Ok(vec![run])
    }
}

/// The file a simulation's directory holds while it is being written.
pub const INCOMPLETE_MARKER: &str = teleop_record::dir::INCOMPLETE_MARKER;

/// The result files of a simulation in `dir` (one directory per controller
/// with `--controller all`), relative to `dir`.
pub fn result_files(config: &SimConfig) -> Result<Vec<PathBuf>> {
    let dirs: Vec<PathBuf> = if config.controller == ControllerChoice::All {
        ControllerKind::ALL.iter().map(|k| PathBuf::from(k.name())).collect()
    } else {
        vec![PathBuf::new()]
    };
    Ok(dirs
        .iter()
        .flat_map(|d| {
            [teleop_record::dir::MASTER_CSV, teleop_record::dir::SLAVE_CSV, teleop_record::dir::SUMMARY]
                .map(|f| d.join(f))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's scenario with `extra` TOML appended.
    fn scenario(extra: &str) -> Scenario {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let text = std::fs::read_to_string(dir.join("paper.toml")).expect("paper.toml") + extra;
        Scenario::from_toml_str(&text, "test", &dir).expect("scenario")
    }

    /// Every tick's outputs of both sides (as `Debug`, so that NaN equals NaN
    /// and every bit counts), then what each link did and the final states.
    fn trace(sim: &mut SimulationOf, ticks: u64, two_threads: bool) -> Vec<String> {
        let mut rows = Vec::new();
        let mut master_rows = Vec::new();
        if two_threads {
            sim.run_on_two_threads(
                ticks,
                |m| master_rows.push(format!("{m:?}")),
                |_, s| rows.push(format!("{s:?}")),
            );
        } else {
            sim.run(ticks, |m, s| {
                master_rows.push(format!("{m:?}"));
                rows.push(format!("{s:?}"));
            });
        }
        rows.extend(master_rows);
        rows.push(format!("{:?}", sim.link_counts()));
        for d in
            [teleop_common::vocab::Direction::MasterToSlave, teleop_common::vocab::Direction::SlaveToMaster]
        {
            rows.extend(sim.link(d).segments().map(|s| format!("{s:?}")));
        }
        rows.push(format!("{:?} {:?}", sim.master().state(), sim.slave().state()));
        rows
    }

    fn same_on_two_threads(sc: &Scenario, expected_look_ahead: u64) {
        let mut one = simulation(sc);
        let mut two = simulation(sc);
        assert_eq!(two.look_ahead_ticks(), expected_look_ahead, "{}", sc.name);
        let (a, b) = (trace(&mut one, sc.ticks(), false), trace(&mut two, sc.ticks(), true));
        assert_eq!(a.len(), b.len());
        if let Some(i) = a.iter().zip(&b).position(|(x, y)| x != y) {
            panic!("{}: row {i} differs:\none thread:  {}\ntwo threads: {}", sc.name, a[i], b[i]);
        }
    }

    #[test]
    fn the_paper_scenario_on_two_threads_is_the_same_run() {
        // 0.6 s each way: the sides may be 599 ticks apart.
        same_on_two_threads(&scenario(""), 599);
    }

    /// Every drill, each on the thread of the side or link it hits.
    const DRILLS: &str = r#"
[[faults]]
at_s = 1.0
kind = "blackout"
duration_s = 0.3
target = "both"

[[faults]]
at_s = 1.5
kind = "freeze"
duration_s = 0.2
target = "master"

[[faults]]
at_s = 2.0
kind = "freeze"
duration_s = 0.2
target = "slave"

[[faults]]
at_s = 3.0
kind = "freeze"
duration_s = 0.25
target = "channel"

[[faults]]
at_s = 5.0
kind = "nan"
target = "slave"
"#;

    #[test]
    fn a_switch_and_every_drill_on_two_threads_are_the_same_run() {
        // 50 ms slave -> master: the sides may be 49 ticks apart; the switch
        // master -> slave keeps 0.6 s under a profile's name.
        let mut sc = scenario(&format!("{DRILLS}\n[[channel.schedule]]\nat_s = 2.5\nm2s = \"paper\"\n"));
        sc.network.ts_s = 0.05;
        same_on_two_threads(&sc, 49);
    }

    #[test]
    fn a_jittered_switch_on_two_threads_is_the_same_run_in_lockstep() {
        // Jitter can release a sample in the next tick: the sides go in lockstep.
        let sc = scenario(&format!("{DRILLS}\n[[channel.schedule]]\nat_s = 2.5\nm2s = \"lan\"\n"));
        same_on_two_threads(&sc, 1);
    }
}
