//! `teleop sweep SPEC.toml --out DIR`: many simulations over a grid (or zip)
//! of scenario and profile parameters, on every core, keeping summaries only;
//! `sweep.csv`, `sweep.json`, heat maps and lines of every metric, each
//! controller's stability region, a ranking, all in `sweep.html` (issue 12).
//!
//! Each point's result is written to `DIR/points/<index>.json` as it finishes
//! (atomically: a killed sweep leaves only whole files), so `--resume` skips
//! what is done, `--shard I/N` runs every N-th point, and `teleop sweep merge`
//! joins shards. The points are deterministic simulations and the outputs are
//! assembled in point order: one thread or many give byte-identical files.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, anyhow, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cli::{SweepArgs, SweepCmd};

pub mod cluster;
pub use teleop_record::sweep::spec::{Point, Spec};
pub use teleop_record::sweep::{PointOutcome, PointResult};

/// The spec's copy in a sweep directory (a resume or a merge must match it).
pub const SPEC_FILE: &str = teleop_record::dir::SWEEP_SPEC;
/// The directory of per-point results.
pub const POINTS_DIR: &str = teleop_record::dir::SWEEP_POINTS;

/// Writes `sweep.csv` and `sweep.json` (the record) and, with `plots`, the
/// figures and `sweep.html` (the drawing) into `out`.
fn write(
    out: &Path,
    spec: &Spec,
    results: &[PointResult],
    shard: Option<(usize, usize)>,
    plots: bool,
) -> Result<()> {
    teleop_record::sweep::output::write_tables(out, spec, results, shard)?;
    if plots {
        teleop_viz::sweep::draw(out, spec, results, shard)?;
    }
    Ok(())
}

fn point_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(POINTS_DIR).join(format!("{index:07}.json"))
}

/// Writes a point's result atomically (a temporary file renamed into place).
fn save_point(dir: &Path, r: &PointResult) -> Result<()> {
    let path = point_path(dir, r.index);
    teleop_record::dir::write_atomic(&path, serde_json::to_string(r)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}

/// The results already in `dir/points`, by index; a point of another sweep
/// than `identity` (a changed spec, base scenario or profile) is refused,
/// naming both, and so is an index beyond the spec's `len`.
fn saved_points(dir: &Path, identity: &str, len: usize) -> Result<Vec<PointResult>> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir.join(POINTS_DIR)) else { return Ok(out) };
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "json") {
            let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            let r: PointResult = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a point result", p.display()))?;
            if !r.sweep.is_empty() && r.sweep != identity {
                bail!(
                    "{} belongs to sweep {}, not to this one ({}): its spec, base scenario or profile has \
                     changed since; files of two sweeps are never mixed (run into a new --out, or --force to \
                     start over)",
                    p.display(),
                    short_id(&r.sweep),
                    short_id(identity)
                );
            }
            if r.index >= len {
                bail!("{}: point {} of a sweep of {len} points: not this sweep's", p.display(), r.index);
            }
            out.push(r);
        }
    }
    out.sort_by_key(|r: &PointResult| r.index);
    Ok(out)
}

/// The first 12 hex digits of an identity, for messages.
fn short_id(id: &str) -> &str {
    &id[..id.len().min(12)]
}

/// Where a sweep directory records where its spec was, so that relative
/// paths in it (`base`, `profile`) resolve when it is reported or merged
/// from elsewhere.
pub const SOURCE_FILE: &str = teleop_record::dir::SWEEP_SOURCE;

/// `DIR/sweep-source.json`: the spec's directory and the sweep's identity.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Source {
    spec_dir: PathBuf,
    identity: String,
}

/// The spec a sweep directory ran, read back: its text from `SPEC_FILE`,
/// relative paths resolved where the spec was.
fn saved_spec(dir: &Path) -> Result<Spec> {
    let text = std::fs::read_to_string(dir.join(SPEC_FILE))
        .with_context(|| format!("{}: not a sweep directory (no {SPEC_FILE})", dir.display()))?;
    let source: Option<Source> =
        std::fs::read_to_string(dir.join(SOURCE_FILE)).ok().and_then(|t| serde_json::from_str(&t).ok());
    let spec_dir = source.as_ref().map_or_else(|| dir.to_path_buf(), |s| s.spec_dir.clone());
    let spec = Spec::parse(&text, &spec_dir).with_context(|| format!("{}", dir.join(SPEC_FILE).display()))?;
    if let Some(s) = source
        && s.identity != spec.identity()
    {
        bail!(
            "{}: the sweep ran as {}, but its spec with today's base scenario and profile (in {}) is {}: \
             one of them changed since the sweep ran",
            dir.display(),
            short_id(&s.identity),
            spec_dir.display(),
            short_id(&spec.identity())
        );
    }
    Ok(spec)
}

/// `--shard I/N`.
fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || anyhow!("--shard {s}: allowed: I/N with 0 <= I < N, e.g. 0/4");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.parse().map_err(|_| bad())?, n.parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// How fast a sweep ran, as printed: `1800 points in 43.0 s (41.9 points/s)`.
#[derive(Debug, Clone, Copy)]
struct Rate {
    points: usize,
    elapsed_s: f64,
}

impl std::fmt::Display for Rate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rate = self.points as f64 / self.elapsed_s.max(1e-9);
        write!(f, "{} points in {:.1} s ({rate:.1} points/s)", self.points, self.elapsed_s)
    }
}

/// `teleop sweep …`.
pub fn run(args: &SweepArgs) -> Result<ExitCode> {
    match &args.cmd {
        Some(SweepCmd::Merge { out, dirs, force, no_plots }) => return merge(out, dirs, *force, !no_plots),
        Some(SweepCmd::Status { dir }) => return status(dir),
        None => {}
    }
    let spec_path =
        args.spec.as_ref().ok_or_else(|| anyhow!("teleop sweep: give SPEC.toml (or `merge`, `status`)"))?;
    let out = args.out.as_ref().ok_or_else(|| anyhow!("teleop sweep: give --out DIR"))?;
    let spec = Spec::load(spec_path)?;
    if args.shards == Some(0) {
        bail!("--shards 0: allowed: 1 or more");
    }
    if args.slurm {
        return slurm(args, &spec, spec_path, out);
    }
    if args.shards.is_some() && !args.shard_from_env {
        bail!("--shards: allowed with --slurm or --shard-from-env only (--shard I/N gives the count itself)");
    }
    let shard = if args.shard_from_env {
        Some(cluster::shard_from_env(&|k| std::env::var(k).ok(), args.shards)?)
    } else {
        args.shard.as_deref().map(parse_shard).transpose()?
    };
    let threads = match args.threads {
        Some(0) => bail!("--threads 0: allowed: 1 or more"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let identity = spec.identity();
    let done = prepare_dir(args, &spec, spec_path, out, &identity)?;
    let todo: Vec<usize> = (0..spec.len())
        .filter(|i| shard.is_none_or(|(s, n)| i % n == s))
        .filter(|i| !done.contains(i))
        .collect();
    // Every point this run will run validates before any runs.
    spec.validate(&todo)?;
    crate::console::out(&format!(
        "sweep: {} points ({} combinations × {} controllers){}, {} to run on {threads} thread(s){}",
        spec.len(),
        spec.combinations(),
        spec.controllers.len(),
        shard.map_or_else(String::new, |(i, n)| format!(", shard {i}/{n}")),
        todo.len(),
        if done.is_empty() { String::new() } else { format!(", {} done before", done.len()) }
    ));
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} points, {per_sec}, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let stop = AtomicBool::new(false);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| anyhow!("{e}"))?;
    let keep = args.keep_traces;
    let plots = !args.no_plots;
    let started = std::time::Instant::now();
    let results: Vec<Result<()>> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                if stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                let r = run_point(&spec, i, out, &identity, keep, plots);
                if r.is_err() {
                    stop.store(true, Ordering::Relaxed);
                }
                bar.inc(1);
                r.with_context(|| format!("point {i}"))
            })
            .collect()
    });
    bar.finish_and_clear();
    results.into_iter().collect::<Result<Vec<()>>>()?;
    let elapsed_s = started.elapsed().as_secs_f64();
    if !todo.is_empty() {
        crate::console::out(&format!("{}", Rate { points: todo.len(), elapsed_s }));
    }
    let all = saved_points(out, &identity, spec.len())?;
    let expected = shard.map_or(spec.len(), |(s, n)| (0..spec.len()).filter(|i| i % n == s).count());
    if all.len() != expected {
        bail!("{}: {} of {expected} points have results", out.display(), all.len());
    }
    write(out, &spec, &all, shard, !args.no_plots)?;
    if keep && plots && spec.controllers.len() > 1 {
        pool.install(|| compare_kept(out, &spec, shard))?;
    }
    crate::console::out(&teleop_record::sweep::output::ranking_text(&spec, &all));
    crate::console::out(&format!("results in {}", out.display()));
    Ok(ExitCode::SUCCESS)
}

/// `--slurm`: the array job and its merge, written (and with `--submit`
/// submitted) instead of run here (`cluster`).
fn slurm(args: &SweepArgs, spec: &Spec, spec_path: &Path, out: &Path) -> Result<ExitCode> {
    if args.cpus == 0 {
        bail!("--cpus 0: allowed: 1 or more");
    }
    spec.validate(&(0..spec.len()).collect::<Vec<_>>())?;
    let ticks = 2 * spec.point(0)?.scenario.ticks();
    let shards = args.shards.unwrap_or_else(|| cluster::shards_for(spec.len(), ticks, args.cpus));
    if shards > spec.len() {
        bail!("--shards {shards}: the sweep has {} points; allowed: 1 to {}", spec.len(), spec.len());
    }
    teleop_record::dir::check_out_dir(out, args.force)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let abs = |p: &Path| std::path::absolute(p).with_context(|| format!("{}", p.display()));
    let (out_abs, spec_abs) = (abs(out)?, abs(spec_path)?);
    let teleop = std::env::current_exe().context("finding the teleop binary")?;
    let plan = cluster::SlurmPlan {
        shards,
        partition: args.partition.clone(),
        time: args.time.clone(),
        cpus: args.cpus,
    };
    let (sweep, merge) = cluster::write_scripts(&teleop, &spec_abs, &out_abs, &plan)?;
    cluster::SlurmRecord { spec: spec_abs, identity: spec.identity(), points: spec.len(), shards }
        .write(&out_abs)?;
    crate::console::out(&format!(
        "sweep: {} points as a Slurm array of {shards} task(s){}: {} and {}",
        spec.len(),
        if args.shards.is_none() { " (from the spec's cost: about half an hour a task)" } else { "" },
        sweep.display(),
        merge.display()
    ));
    if args.submit {
        let (array, merged) = cluster::submit(&sweep, &merge)?;
        crate::console::out(&format!(
            "submitted: array job {array}, merge job {merged} (afterok); teleop sweep status {} shows progress",
            out.display()
        ));
    } else {
        crate::console::out(&format!(
            "submit: sbatch --parsable {} then sbatch --dependency=afterok:<its id> {}",
            sweep.display(),
            merge.display()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// `teleop sweep status DIR`.
fn status(dir: &Path) -> Result<ExitCode> {
    let record = cluster::SlurmRecord::read(dir)?;
    let shards = cluster::status(dir, record.points, record.shards);
    crate::console::out(cluster::status_text(dir, &record, &shards).trim_end());
    Ok(ExitCode::SUCCESS)
}

/// Simulates point `i` of `spec` and saves its result (with `keep`, its traces,
/// figures and page too, under `traces/<i>/`).
fn run_point(spec: &Spec, i: usize, out: &Path, identity: &str, keep: bool, plots: bool) -> Result<()> {
    let p = spec.point(i)?;
    let dir = keep.then(|| out.join("traces").join(format!("{i:07}")));
    let (summary, traces) =
        crate::simulate::simulate(&p.scenario, None, dir.as_deref(), keep && plots, false)?;
    if let (Some(d), Some(t)) = (&dir, &traces) {
        // A kept point is a simulation like any other: its figures and page.
        let figures = teleop_viz::figures::write(d, &teleop_viz::figures::run_figures(t, false))?;
        let values: Vec<String> =
            spec.axes.iter().zip(&p.values).map(|(a, v)| format!("{} = {v}", a.path)).collect();
        teleop_viz::pages::single(
            d,
            &format!("sweep point {i}: {} ({})", values.join(", "), summary.controller_label()),
            &summary,
            None,
            vec![teleop_viz::plots::Section::Pre("The sweep's spec".into(), spec.text.clone())],
            figures,
        )?;
    }
    save_point(out, &PointResult { sweep: identity.to_owned(), ..PointResult::new(&p, &summary) })
}

/// Makes `out` ready for `spec`'s points: a fresh directory, or (with
/// `--resume`) the same spec's, whose finished points are returned. Points of
/// another sweep are refused before anything is written; the spec and its
/// source are written last.
fn prepare_dir(
    args: &SweepArgs,
    spec: &Spec,
    spec_path: &Path,
    out: &Path,
    identity: &str,
) -> Result<HashSet<usize>> {
    // The directory: fresh, or the same spec's when resuming.
    let previous = std::fs::read_to_string(out.join(SPEC_FILE)).ok();
    match (&previous, args.resume) {
        (Some(p), true) if *p != spec.text => bail!(
            "--resume {}: it holds a different sweep ({SPEC_FILE} differs from {})",
            out.display(),
            spec_path.display()
        ),
        (None, true) if out.exists() && std::fs::read_dir(out).is_ok_and(|mut d| d.next().is_some()) => {
            bail!("--resume {}: not a sweep directory (no {SPEC_FILE})", out.display())
        }
        (_, false) => teleop_record::dir::check_out_dir(out, args.force)?,
        _ => {}
    }
    if !args.resume && args.force {
        // --force starts over: another sweep's points never mix with these.
        for d in [POINTS_DIR, "traces"] {
            let p = out.join(d);
            if p.is_dir() {
                std::fs::remove_dir_all(&p).with_context(|| format!("removing {}", p.display()))?;
            }
        }
    }
    // Points of another sweep are refused before anything here is written.
    let done: HashSet<usize> = if args.resume {
        saved_points(out, identity, spec.len())?.iter().map(|r| r.index).collect()
    } else {
        Default::default()
    };
    std::fs::create_dir_all(out.join(POINTS_DIR)).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join(SPEC_FILE), &spec.text).with_context(|| format!("writing {}", out.display()))?;
    let source = Source { spec_dir: spec.dir().to_path_buf(), identity: identity.to_owned() };
    std::fs::write(out.join(SOURCE_FILE), serde_json::to_string_pretty(&source)? + "\n")
        .with_context(|| format!("writing {}", out.join(SOURCE_FILE).display()))?;
    Ok(done)
}

/// With `--keep-traces`, each combination of axis values gets the comparison
/// figures of `teleop sim --controller all` in `traces/combo-<c>/`: every
/// controller's run of it on one axis per quantity, and a page linking each
/// point's own. The runs are simulated again for their traces (deterministic:
/// the same runs as the points', at the cost of a second pass).
fn compare_kept(out: &Path, spec: &Spec, shard: Option<(usize, usize)>) -> Result<()> {
    let k = spec.controllers.len();
    let combos: Vec<usize> = (0..spec.combinations())
        .filter(|c| shard.is_none_or(|(s, n)| (0..k).any(|j| (c * k + j) % n == s)))
        .collect();
    combos
        .par_iter()
        .map(|&c| -> Result<()> {
            let mut runs: Vec<(String, teleop_viz::figures::Traces, usize)> = Vec::new();
            let mut summaries = Vec::new();
            for j in 0..k {
                let p = spec.point(c * k + j)?;
                let (summary, traces) = crate::simulate::simulate(&p.scenario, None, None, true, false)?;
                if let Some(t) = traces {
                    runs.push((summary.controller_label(), t, p.index));
                }
                summaries.push(summary);
            }
            let dir = out.join("traces").join(format!("combo-{c:07}"));
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let labelled: Vec<(String, &teleop_viz::figures::Traces)> =
                runs.iter().map(|(l, t, _)| (l.clone(), t)).collect();
            let figures =
                teleop_viz::figures::write(&dir, &teleop_viz::figures::comparison_figures(&labelled))?;
            let values: Vec<String> =
                spec.axes.iter().zip(spec.values(c)).map(|(a, v)| format!("{} = {v}", a.path)).collect();
            let links: Vec<String> = runs.iter().map(|(_, _, i)| format!("../{i:07}")).collect();
            teleop_viz::pages::comparison(
                &dir,
                &format!("sweep: {}, every controller", values.join(", ")),
                &summaries,
                &links,
                vec![teleop_viz::plots::Section::Pre("The sweep's spec".into(), spec.text.clone())],
                figures,
            )
        })
        .collect()
}

/// `teleop report DIR` on a sweep: `sweep.csv`, `sweep.json`, the figures and
/// `sweep.html` again from `DIR/points` (after a crash, or with a newer
/// teleop). A sweep with points missing is refused, naming how many.
pub fn report(dir: &Path) -> Result<ExitCode> {
    let spec = saved_spec(dir)?;
    let all = saved_points(dir, &spec.identity(), spec.len())?;
    // A shard's directory holds every N-th point: its shard is in sweep.json.
    let shard = std::fs::read_to_string(dir.join(teleop_record::dir::SWEEP_JSON))
        .ok()
        .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
        .and_then(|j| j["shard"].as_str().map(String::from))
        .map(|s| parse_shard(&s))
        .transpose()?;
    let expected = shard.map_or(spec.len(), |(s, n)| (0..spec.len()).filter(|i| i % n == s).count());
    if let (Some((s, n)), Some(r)) =
        (shard, all.iter().find(|r| shard.is_some_and(|(s, n)| r.index % n != s)))
    {
        bail!(
            "{}: point {} is not of shard {s}/{n}: files of two sweeps are never mixed",
            dir.display(),
            r.index
        );
    }
    if all.len() != expected {
        bail!(
            "{}: {} of {expected} points have results ({} missing): finish it with teleop sweep --resume",
            dir.display(),
            all.len(),
            expected.saturating_sub(all.len())
        );
    }
    write(dir, &spec, &all, shard, true)?;
    crate::console::out(&teleop_record::sweep::output::ranking_text(&spec, &all));
    crate::console::out(&format!(
        "rebuilt sweep.csv, sweep.json, the figures and sweep.html in {}",
        dir.display()
    ));
    Ok(ExitCode::SUCCESS)
}

/// `teleop sweep merge --out OUT DIR…`: joins the shards of one sweep.
fn merge(out: &Path, dirs: &[PathBuf], force: bool, plots: bool) -> Result<ExitCode> {
    let first = dirs.first().ok_or_else(|| anyhow!("teleop sweep merge: give the shards' directories"))?;
    let text = std::fs::read_to_string(first.join(SPEC_FILE))
        .with_context(|| format!("{}: not a sweep directory (no {SPEC_FILE})", first.display()))?;
    for d in dirs {
        let t = std::fs::read_to_string(d.join(SPEC_FILE))
            .with_context(|| format!("{}: not a sweep directory (no {SPEC_FILE})", d.display()))?;
        if t != text {
            bail!("{}: a different sweep than {} ({SPEC_FILE} differs)", d.display(), first.display());
        }
    }
    let spec = saved_spec(first)?;
    let identity = spec.identity();
    let out_abs = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    if dirs.iter().any(|d| std::path::absolute(d).is_ok_and(|d| d == out_abs)) {
        bail!("--out {}: is one of the shards merged (an input); allowed: a new directory", out.display());
    }
    teleop_record::dir::check_out_dir(out, force)?;
    let mut all: Vec<PointResult> = Vec::new();
    for d in dirs {
        all.extend(saved_points(d, &identity, spec.len())?);
    }
    std::fs::create_dir_all(out.join(POINTS_DIR)).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join(SPEC_FILE), &text)?;
    let source = Source { spec_dir: spec.dir().to_path_buf(), identity };
    std::fs::write(out.join(SOURCE_FILE), serde_json::to_string_pretty(&source)? + "\n")?;
    all.sort_by_key(|r| r.index);
    all.dedup_by_key(|r| r.index);
    let missing = spec.len() - all.len();
    if missing > 0 {
        bail!(
            "the shards hold {} of {} points: {missing} missing (a shard not run, or not finished: --resume it)",
            all.len(),
            spec.len()
        );
    }
    for r in &all {
        save_point(out, r)?;
    }
    write(out, &spec, &all, None, plots)?;
    crate::console::out(&teleop_record::sweep::output::ranking_text(&spec, &all));
    crate::console::out(&format!("merged {} shards: results in {}", dirs.len(), out.display()));
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::Rate;

    #[test]
    fn the_rate_is_printed_rounded() {
        assert_eq!(
            Rate { points: 1800, elapsed_s: 42.96 }.to_string(),
            "1800 points in 43.0 s (41.9 points/s)"
        );
    }
}
