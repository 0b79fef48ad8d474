//! Sweeps beyond one machine (issue 29): the shard a batch scheduler's task
//! is (`--shard-from-env`), a Slurm array job and its merge written as batch
//! scripts (`--slurm`, and `--submit` hands them to `sbatch`), and `teleop
//! sweep status DIR`: what each shard has done, from the files alone.
//!
//! The layout a `--slurm` sweep leaves in `DIR`:
//!
//! - `slurm/sweep.sbatch`: an array job of N tasks; task `i` runs `teleop
//!   sweep SPEC --out DIR/shards/<i> --shard-from-env --resume --no-plots`, so a
//!   requeued task recomputes nothing it finished;
//! - `slurm/merge.sbatch`: `teleop sweep merge --out DIR/merged DIR/shards/*`,
//!   submitted `afterok` on the array;
//! - `shards/<i>/`: each task's sweep directory (a shard's, as `--shard i/N`
//!   writes it); `merged/`: the whole sweep, byte for byte what one machine
//!   writes.
//!
//! The scripts are plain bash (`#SBATCH` lines are comments to bash), so they
//! also run by hand with the task's variables set.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

/// The directory of the batch scripts in a `--slurm` sweep directory.
pub const SLURM_DIR: &str = "slurm";
/// The array job's script.
pub const SWEEP_SBATCH: &str = "sweep.sbatch";
/// The merge job's script.
pub const MERGE_SBATCH: &str = "merge.sbatch";
/// The shards' directories.
pub const SHARDS_DIR: &str = "shards";
/// The merged sweep.
pub const MERGED_DIR: &str = "merged";

/// Which scheduler's variables name the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduler {
    /// Slurm array jobs: `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`
    /// (and `SLURM_ARRAY_TASK_MIN`, the first id).
    Slurm,
    /// Kubernetes Indexed Jobs: `JOB_COMPLETION_INDEX` (the count is the
    /// Job's `completions`, given with `--shards`).
    Kubernetes,
    /// PBS job arrays: `PBS_ARRAY_INDEX` (the count given with `--shards`).
    Pbs,
}

impl Scheduler {
    /// The variable that names the task's index.
    pub fn index_var(self) -> &'static str {
        match self {
            Scheduler::Slurm => "SLURM_ARRAY_TASK_ID",
            Scheduler::Kubernetes => "JOB_COMPLETION_INDEX",
            Scheduler::Pbs => "PBS_ARRAY_INDEX",
        }
    }
}

fn integer(get: &dyn Fn(&str) -> Option<String>, var: &str) -> Result<Option<usize>> {
    match get(var) {
        None => Ok(None),
        Some(v) => v
            .trim()
            .parse::<usize>()
            .map(Some)
            .map_err(|_| anyhow!("--shard-from-env: {var} = {v:?}: allowed: a whole number 0 or more")),
    }
}

/// The shard `(index, count)` of this task, from the scheduler's variables
/// (`get` reads one, `std::env::var` in use); `shards` is `--shards`, the
/// count where the scheduler does not give it. A missing variable, one that
/// is not a number, an index past the count, a count that disagrees with
/// `--shards`, or two schedulers' variables at once are refused, naming them.
pub fn shard_from_env(get: &dyn Fn(&str) -> Option<String>, shards: Option<usize>) -> Result<(usize, usize)> {
    let set: Vec<Scheduler> = [Scheduler::Slurm, Scheduler::Kubernetes, Scheduler::Pbs]
        .into_iter()
        .filter(|s| get(s.index_var()).is_some())
        .collect();
    let scheduler = match set.as_slice() {
        [one] => *one,
        [] => bail!(
            "--shard-from-env: none of SLURM_ARRAY_TASK_ID (Slurm), JOB_COMPLETION_INDEX (a Kubernetes Indexed \
             Job) or PBS_ARRAY_INDEX (PBS) is set; allowed: run as an array task, or give --shard I/N"
        ),
        more => bail!(
            "--shard-from-env: {} are all set: which scheduler's task this is is ambiguous; allowed: one of them",
            more.iter().map(|s| s.index_var()).collect::<Vec<_>>().join(" and ")
        ),
    };
    let var = scheduler.index_var();
    let raw = integer(get, var)?.expect("set");
    let (index, count) = match scheduler {
        Scheduler::Slurm => {
            let min = integer(get, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let count = integer(get, "SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                anyhow!("--shard-from-env: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (Slurm 18.08 or later sets both)")
            })?;
            if raw < min {
                bail!("--shard-from-env: SLURM_ARRAY_TASK_ID = {raw} is below SLURM_ARRAY_TASK_MIN = {min}");
            }
            if let Some(n) = shards
                && n != count
            {
                bail!(
                    "--shard-from-env: SLURM_ARRAY_TASK_COUNT = {count} but --shards {n}: allowed: the array's size \
                     (--array=0-{}) or no --shards",
                    n.saturating_sub(1)
                );
            }
            (raw - min, count)
        }
        Scheduler::Kubernetes | Scheduler::Pbs => {
            let count = shards.ok_or_else(|| {
                anyhow!("--shard-from-env: {var} = {raw} names the task but not how many there are; allowed: --shards N (the job's completions or array size)")
            })?;
            (raw, count)
        }
    };
    if count == 0 || index >= count {
        bail!(
            "--shard-from-env: {var} = {raw} makes shard {index} of {count}; allowed: 0 <= shard < {count}"
        );
    }
    Ok((index, count))
}

/// What `--slurm` asks of the cluster.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmPlan {
    /// Array tasks.
    pub shards: usize,
    /// `--partition`, if given.
    pub partition: Option<String>,
    /// `--time` per task (Slurm's `[D-]HH:MM:SS`).
    pub time: String,
    /// `--cpus` per task (the task's `--threads`).
    pub cpus: usize,
}

/// Simulated ticks one core does in a second (both sides of a tick count
/// one; BENCHMARKS.md "Figures, pages and sweeps": 1 800 points of the
/// paper's 6 s in about 17 s on two cores).
const TICKS_PER_CORE_S: f64 = 300_000.0;
/// What a task aims to take (s): long enough that start-up is nothing, short
/// enough that a requeue loses little.
const TASK_TARGET_S: f64 = 1800.0;

/// The shard count for `points` points of `ticks_per_point` ticks each on
/// tasks of `cpus` cores: about half an hour a task, at least 1, at most 1000
/// (and no more shards than points).
pub fn shards_for(points: usize, ticks_per_point: u64, cpus: usize) -> usize {
    let seconds = points as f64 * ticks_per_point as f64 / (TICKS_PER_CORE_S * cpus.max(1) as f64);
    ((seconds / TASK_TARGET_S).ceil() as usize).clamp(1, 1000).min(points.max(1))
}

fn quote(p: &Path) -> String {
    let s = p.display().to_string();
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `slurm/sweep.sbatch`: the array job.
pub fn sweep_script(teleop: &Path, spec: &Path, out: &Path, plan: &SlurmPlan) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s += "# teleop sweep as a Slurm array job (written by `teleop sweep --slurm`).\n";
    s += "# Task i runs shard i of the sweep into shards/<i>; --resume: a requeued\n";
    s += "# task recomputes nothing it finished. Runs by hand too:\n";
    s += &format!("#   SLURM_ARRAY_TASK_ID=0 SLURM_ARRAY_TASK_COUNT={} bash sweep.sbatch\n", plan.shards);
    s += "#SBATCH --job-name=teleop-sweep\n";
    s += &format!("#SBATCH --array=0-{}\n", plan.shards - 1);
    s += &format!("#SBATCH --cpus-per-task={}\n", plan.cpus);
    s += &format!("#SBATCH --time={}\n", plan.time);
    s += "#SBATCH --requeue\n";
    if let Some(p) = &plan.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    s += &format!("#SBATCH --output={}/slurm/sweep-%a.out\n", out.display());
    s += "set -euo pipefail\n";
    s += &format!(
        "exec {} sweep {} --out {}/shards/\"$SLURM_ARRAY_TASK_ID\" --shard-from-env --resume --no-plots --threads {}\n",
        quote(teleop),
        quote(spec),
        quote(out),
        plan.cpus
    );
    s
}

/// `slurm/merge.sbatch`: the merge, after the array.
pub fn merge_script(teleop: &Path, out: &Path, plan: &SlurmPlan) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s += "# Merges the array's shards into merged/ (written by `teleop sweep --slurm`;\n";
    s += "# submitted with --dependency=afterok on the array).\n";
    s += "#SBATCH --job-name=teleop-sweep-merge\n";
    s += "#SBATCH --cpus-per-task=1\n";
    s += &format!("#SBATCH --time={}\n", plan.time);
    if let Some(p) = &plan.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    s += &format!("#SBATCH --output={}/slurm/merge.out\n", out.display());
    s += "set -euo pipefail\n";
    let shards: Vec<String> = (0..plan.shards).map(|i| format!("{}/shards/{i}", quote(out))).collect();
    s += &format!("exec {} sweep merge --out {}/merged {}\n", quote(teleop), quote(out), shards.join(" "));
    s
}

/// Writes `DIR/slurm/sweep.sbatch` and `merge.sbatch`; returns their paths.
pub fn write_scripts(teleop: &Path, spec: &Path, out: &Path, plan: &SlurmPlan) -> Result<(PathBuf, PathBuf)> {
    let dir = out.join(SLURM_DIR);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let (a, b) = (dir.join(SWEEP_SBATCH), dir.join(MERGE_SBATCH));
    teleop_record::dir::write_atomic(&a, sweep_script(teleop, spec, out, plan))
        .with_context(|| format!("writing {}", a.display()))?;
    teleop_record::dir::write_atomic(&b, merge_script(teleop, out, plan))
        .with_context(|| format!("writing {}", b.display()))?;
    Ok((a, b))
}

/// `sbatch --parsable ARGS`: the job id it prints.
fn sbatch(args: &[&str]) -> Result<String> {
    let o = std::process::Command::new("sbatch").arg("--parsable").args(args).output().map_err(|e| {
        anyhow!("--submit: running sbatch: {e} (is Slurm's sbatch on PATH? The scripts are written: submit them where Slurm runs)")
    })?;
    if !o.status.success() {
        bail!("--submit: sbatch {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim());
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let id = text.trim().split(';').next().unwrap_or_default().to_string();
    if id.is_empty() {
        bail!("--submit: sbatch {} printed no job id", args.join(" "));
    }
    Ok(id)
}

/// Submits the array and its merge (`afterok`); returns both job ids.
pub fn submit(sweep: &Path, merge: &Path) -> Result<(String, String)> {
    let array = sbatch(&[&sweep.display().to_string()])?;
    let dependency = format!("--dependency=afterok:{array}");
    let merged = sbatch(&[&dependency, &merge.display().to_string()])?;
    Ok((array, merged))
}

/// One shard as its files say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardStatus {
    /// Its index.
    pub index: usize,
    /// Points with results.
    pub done: usize,
    /// Points it has to run.
    pub expected: usize,
    /// Its tables are written (it finished).
    pub finished: bool,
}

impl ShardStatus {
    /// `done`, `partial` (running, or killed: the files cannot tell) or
    /// `missing`.
    pub fn state(&self) -> &'static str {
        if self.finished && self.done == self.expected {
            "done"
        } else if self.done > 0 {
            "partial"
        } else {
            "missing"
        }
    }
}

/// The shards of a `--slurm` sweep in `dir`, from their files.
pub fn status(dir: &Path, points: usize, shards: usize) -> Vec<ShardStatus> {
    (0..shards)
        .map(|i| {
            let d = dir.join(SHARDS_DIR).join(i.to_string());
            let done = std::fs::read_dir(d.join(teleop_record::dir::SWEEP_POINTS))
                .map(|r| r.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count())
                .unwrap_or(0);
            ShardStatus {
                index: i,
                done,
                expected: (0..points).filter(|p| p % shards == i).count(),
                finished: d.join(teleop_record::dir::SWEEP_JSON).exists(),
            }
        })
        .collect()
}

/// `slurm/sweep.json`: what `--slurm` wrote the scripts for, for `teleop
/// sweep status`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SlurmRecord {
    /// The spec (absolute).
    pub spec: PathBuf,
    /// The sweep's identity (`Spec::identity`).
    pub identity: String,
    /// Its points.
    pub points: usize,
    /// The array's tasks.
    pub shards: usize,
}

/// The record's file in `DIR/slurm`.
pub const SLURM_RECORD: &str = "sweep.json";

impl SlurmRecord {
    /// Writes it into `dir/slurm`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(SLURM_DIR).join(SLURM_RECORD);
        teleop_record::dir::write_atomic(&path, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("writing {}", path.display()))
    }

    /// `dir/slurm`'s.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(SLURM_DIR).join(SLURM_RECORD);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!("{}: not a --slurm sweep directory (no {})", dir.display(), path.display())
        })?;
        serde_json::from_str(&text).with_context(|| format!("{}: not a record Teleop wrote", path.display()))
    }
}

/// The status table and what to do next.
pub fn status_text(dir: &Path, record: &SlurmRecord, shards: &[ShardStatus]) -> String {
    let mut s = format!("{:<6} {:<8} points\n", "shard", "state");
    for sh in shards {
        s += &format!("{:<6} {:<8} {}/{}\n", sh.index, sh.state(), sh.done, sh.expected);
    }
    let done = shards.iter().filter(|s| s.state() == "done").count();
    let points: usize = shards.iter().map(|s| s.done).sum();
    s += &format!("sweep: {done} of {} shards done, {points}/{} points\n", shards.len(), record.points);
    let todo: Vec<String> =
        shards.iter().filter(|s| s.state() != "done").map(|s| s.index.to_string()).collect();
    let slurm = dir.join(SLURM_DIR);
    if todo.is_empty() {
        if dir.join(MERGED_DIR).join(teleop_record::dir::SWEEP_JSON).exists() {
            s += &format!("merged: {}\n", dir.join(MERGED_DIR).display());
        } else {
            s += &format!("every shard is done; merge: sbatch {}\n", slurm.join(MERGE_SBATCH).display());
        }
    } else {
        s += &format!(
            "resubmit what is not done (a partial shard resumes where it stopped): sbatch --parsable --array={} {}\n\
             then the merge after it: sbatch --dependency=afterok:<its job id> {}\n",
            todo.join(","),
            slurm.join(SWEEP_SBATCH).display(),
            slurm.join(MERGE_SBATCH).display()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn each_schedulers_variables_name_the_shard() {
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")]);
        assert_eq!(shard_from_env(&slurm, None).expect("slurm"), (3, 4));
        assert_eq!(shard_from_env(&slurm, Some(4)).expect("agrees"), (3, 4));
        let offset = env(&[
            ("SLURM_ARRAY_TASK_ID", "11"),
            ("SLURM_ARRAY_TASK_MIN", "10"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ]);
        assert_eq!(shard_from_env(&offset, None).expect("array 10-11"), (1, 2));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "0")]);
        assert_eq!(shard_from_env(&k8s, Some(5)).expect("k8s"), (0, 5));
        let pbs = env(&[("PBS_ARRAY_INDEX", "2")]);
        assert_eq!(shard_from_env(&pbs, Some(3)).expect("pbs"), (2, 3));
    }

    #[test]
    fn a_missing_or_inconsistent_variable_is_refused_naming_it() {
        type Case<'a> = (Vec<(&'a str, &'a str)>, Option<usize>, &'a str);
        let cases: Vec<Case> = vec![
            (vec![], None, "none of SLURM_ARRAY_TASK_ID"),
            (vec![("SLURM_ARRAY_TASK_ID", "1")], None, "SLURM_ARRAY_TASK_COUNT is not"),
            (
                vec![("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "2")],
                None,
                "SLURM_ARRAY_TASK_ID = \"x\"",
            ),
            (vec![("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "2")], None, "shard 2 of 2"),
            (vec![("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2")], Some(3), "--shards 3"),
            (
                vec![
                    ("SLURM_ARRAY_TASK_ID", "1"),
                    ("SLURM_ARRAY_TASK_MIN", "5"),
                    ("SLURM_ARRAY_TASK_COUNT", "2"),
                ],
                None,
                "below SLURM_ARRAY_TASK_MIN",
            ),
            (vec![("JOB_COMPLETION_INDEX", "0")], None, "--shards N"),
            (vec![("PBS_ARRAY_INDEX", "-1")], Some(2), "PBS_ARRAY_INDEX = \"-1\""),
            (vec![("PBS_ARRAY_INDEX", "4")], Some(2), "shard 4 of 2"),
            (
                vec![("PBS_ARRAY_INDEX", "0"), ("JOB_COMPLETION_INDEX", "0")],
                Some(2),
                "JOB_COMPLETION_INDEX and PBS_ARRAY_INDEX are all set",
            ),
        ];
        for (vars, shards, want) in cases {
            let e = shard_from_env(&env(&vars), shards).unwrap_err().to_string();
            assert!(e.contains(want), "{vars:?} {shards:?}: {e}");
        }
    }

    #[test]
    fn the_shard_count_follows_the_cost() {
        // The paper's 6 s (12 000 ticks a point): 1 800 points are minutes,
        // one task; 10^6 points are days, many.
        assert_eq!(shards_for(1800, 12_000, 1), 1);
        let many = shards_for(1_000_000, 12_000, 1);
        assert!((20..=30).contains(&many), "{many}");
        assert!(shards_for(1_000_000, 12_000, 4) < many);
        assert_eq!(shards_for(3, 10_000_000_000, 1), 3, "never more shards than points");
        assert_eq!(shards_for(100_000_000, 12_000, 1), 1000, "at most 1000");
    }

    #[test]
    fn the_scripts_run_each_shard_and_merge_them() {
        let plan = SlurmPlan { shards: 4, partition: Some("short".into()), time: "00:30:00".into(), cpus: 2 };
        let (t, spec, out) = (Path::new("/opt/teleop"), Path::new("/s/spec.toml"), Path::new("/o/d"));
        let s = sweep_script(t, spec, out, &plan);
        for want in [
            "#SBATCH --array=0-3",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --time=00:30:00",
            "#SBATCH --partition=short",
            "#SBATCH --requeue",
            "exec '/opt/teleop' sweep '/s/spec.toml' --out '/o/d'/shards/\"$SLURM_ARRAY_TASK_ID\" --shard-from-env --resume --no-plots --threads 2",
        ] {
            assert!(s.contains(want), "{want}\n{s}");
        }
        let m = merge_script(t, out, &plan);
        assert!(m.contains("sweep merge --out '/o/d'/merged '/o/d'/shards/0 '/o/d'/shards/1 '/o/d'/shards/2 '/o/d'/shards/3"), "{m}");
        assert_eq!(quote(Path::new("a'b")), r"'a'\''b'");
    }
}
