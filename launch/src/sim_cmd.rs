//! `teleop sim`: both sides in one process in virtual time (MODEL §2, §7).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use teleop_common::control::ControllerKind;
use teleop_common::metrics::RunMetrics;
use teleop_common::metrics::SafetyTally;
use teleop_common::plant::TwoLinkArm;
use teleop_common::scenario::{N, Scenario};
use teleop_common::sim::Simulation;
use teleop_common::theorem::predict;
use teleop_common::vocab::PerRole;
use teleop_master::{ReleaseHand, ScriptedOperator};
use teleop_slave::{DampedBrake, ModelledEnvironment};

use crate::cli::SimArgs;
use crate::output::{RecordWriter, fresh_run_dir};
use crate::summary::{RunOutcome, Summary, comparison_table, safety_lines, side_faults};

/// Both sides of `sc` joined by its network, at tick 0: the master crate's side
/// and the slave crate's, in one process in virtual time.
pub fn simulation(
    sc: &Scenario,
) -> Simulation<TwoLinkArm, ScriptedOperator<N>, ReleaseHand, ModelledEnvironment, DampedBrake, N> {
    sc.simulation_of(teleop_master::side(sc), teleop_slave::side(sc))
}

/// `--controller`: `scenario` keeps the file's choice per side (`None`: the
/// master and the slave may use different laws), `all` gives the six, a kind
/// puts it on both sides.
pub fn controllers(arg: &str) -> Result<Vec<Option<ControllerKind>>> {
    match arg {
        "scenario" => Ok(vec![None]),
        "all" => Ok(ControllerKind::ALL.iter().copied().map(Some).collect()),
        k => Ok(vec![Some(
            k.parse::<ControllerKind>().map_err(|e| anyhow::anyhow!("--controller: {e}, scenario or all"))?,
        )]),
    }
}

/// Runs one simulation, streaming `master.csv`/`slave.csv` into `dir`, and returns
/// its summary (also written as `summary.json`).
pub fn simulate_into(sc: &Scenario, kind: Option<ControllerKind>, dir: &Path) -> Result<Summary> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let sc = match kind {
        Some(k) => sc.clone().with_controller(k),
        None => sc.clone(),
    };
    let mut sim = simulation(&sc);
    let prediction = predict(sim.master(), sim.slave());
    let mut metrics = RunMetrics::<2>::new(sc.timing.dt_s());
    let mut safety = PerRole::<SafetyTally>::default();
    let limit = sc.safety.max_torque_nm;
    // The tracking figures stop at the first fault (a side that went
    // non-finite); the safety tally and the CSVs keep every tick.
    let mut valid_until_k = u64::MAX;
    let mut wm = RecordWriter::create::<2>(&dir.join("master.csv"))?;
    let mut ws = RecordWriter::create::<2>(&dir.join("slave.csv"))?;
    let mut io_error = None;
    sim.run(sc.ticks(), |m, s| {
        safety.master.observe(&m.record, limit);
        safety.slave.observe(&s.record, limit);
        if [&m.record, &s.record].iter().any(|r| r.mode == teleop_common::safety::Mode::Faulted) {
            valid_until_k = valid_until_k.min(m.record.k);
        }
        if m.record.k < valid_until_k {
            metrics.observe(&m.record, &s.record);
        }
        if io_error.is_none()
            && let Err(e) = wm.write(&m.record).and_then(|()| ws.write(&s.record))
        {
            io_error = Some(e);
        }
    });
    if let Some(e) = io_error {
        return Err(e);
    }
    wm.finish()?;
    ws.finish()?;
    metrics.finish(sim.master().state().q.into(), sim.slave().state().q.into());
    let mut summary = Summary::new(&sc, &metrics, &safety, prediction.as_ref());
    let (faults, diverged) = side_faults(&safety, &sc.faults, sc.timing.rate_hz);
    if !faults.is_empty() {
        let until = faults.iter().filter_map(|f| f.t_s).fold(sc.duration_s, f64::min);
        let kind = if diverged { RunOutcome::Diverged } else { RunOutcome::Faulted };
        summary.record_outcome(kind, faults, until);
    }
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    let path = dir.join("summary.json");
    std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
    Ok(summary)
}

/// `teleop sim`: runs, then prints the comparison table, each side's state time
/// line where it left tracking, and where the results are. Exit code 1 if a run
/// faulted (a side caught a non-finite value), 0 with a warning line after link
/// losses that all resumed.
pub fn run(args: &SimArgs) -> Result<ExitCode> {
    let (sc, summaries, out) = run_quiet(args)?;
    let net = |p: Option<&teleop_common::network::Profile>, t: f64| {
        p.map_or_else(|| format!("{t} s"), |p| format!("profile {}", p.name))
    };
    println!(
        "scenario {} — m2s {}, s2m {}, {} ticks at {} Hz",
        sc.name,
        net(sc.network.m2s.as_ref(), sc.network.tm_s),
        net(sc.network.s2m.as_ref(), sc.network.ts_s),
        sc.ticks(),
        sc.timing.rate_hz
    );
    print!("{}", comparison_table(&summaries));
    for s in &summaries {
        let sides = [&s.safety.master, &s.safety.slave];
        if sides.iter().any(|side| side.timeline.len() > 1) || s.outcome != RunOutcome::Completed {
            for line in safety_lines(s).lines() {
                println!("{:<7} {line}", s.controller_label());
            }
        }
    }
    println!("results in {}", out.display());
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
        eprintln!("teleop: error: {}", faulted.join("; "));
        let diverged = summaries.iter().any(|s| s.outcome == RunOutcome::Diverged);
        return Ok(ExitCode::from(if diverged { 3 } else { 1 }));
    }
    let losses: usize = summaries.iter().map(|s| s.safety.link_losses()).sum();
    if losses > 0 {
        eprintln!("teleop: warning: {losses} link loss(es), all resumed; see safety in each summary.json");
    }
    Ok(ExitCode::SUCCESS)
}

/// `teleop sim` without printing: the scenario, one summary per controller, and the
/// output directory.
pub fn run_quiet(args: &SimArgs) -> Result<(Scenario, Vec<Summary>, PathBuf)> {
    // `--controller` is not an override here: `all` and `scenario` are sim's own.
    let sc = args.scenario.overrides().load(args.scenario.scenario.as_deref())?;
    let kinds = controllers(&args.controller)?;
    let all = args.controller == "all";
    let files = 2 * kinds.len() as u64;
    crate::output::check_disk(
        args.out.as_deref().unwrap_or(Path::new("runs")),
        &[crate::output::DiskNeed {
            what: format!("{files} CSVs of {} rows", sc.ticks() + 1),
            bytes: files * (sc.ticks() + 1) * crate::output::CSV_ROW_BYTES,
        }],
    )?;
    let out: PathBuf = match &args.out {
        Some(d) => {
            crate::output::check_out_dir(d, args.force)?;
            d.clone()
        }
        None => fresh_run_dir(&format!("sim-{}", sc.name))?,
    };
    let summaries = if all {
        // The six runs are independent: spread them over the cores.
        let results: Vec<Result<Summary>> = std::thread::scope(|scope| {
            let handles: Vec<_> = kinds
                .iter()
                .map(|&k| {
                    let (sc, dir) = (&sc, out.join(k.map_or("scenario", |k| k.name())));
                    scope.spawn(move || simulate_into(sc, k, &dir))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a simulation thread panicked"))))
                .collect()
        });
        results.into_iter().collect::<Result<Vec<_>>>()?
    } else {
        vec![simulate_into(&sc, kinds[0], &out)?]
    };
    Ok((sc, summaries, out))
}
