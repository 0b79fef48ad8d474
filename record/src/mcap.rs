//! `teleop export DIR --mcap FILE` (and `--mcap` on `run` and `sim`): a run's
//! or a simulation's recording as MCAP in Foxglove's schemas (protobuf,
//! schemas embedded): the topics of the live view (`crate::foxglove`), so a
//! recorded run replays in Foxglove's 3-D panel and plots in PlotJuggler
//! without plugins.
//!
//! Every message's log and publish time is wall-clock: tick 0's instant
//! (`summary.json`'s `started_unix_ns`; for a directory written before it
//! existed, the time in its run id, to the second) plus the run time. What a
//! recording holds that the live view cannot:
//!
//! - `/<side>/arm` has every CSV row, held ticks included (`held`), and
//!   `/<side>/controller` the controller's internals (`ed`, `s`, `w_hat`,
//!   `theta`, `f_ext`).
//! - `/tf`'s remote arm (`<side>/remote/…`) is the remote sample each tick
//!   used (`q + e`), at the tick.
//! - `/m2s/delay`, `/s2m/delay` (`teleop run` only: the simulator has no
//!   channel process) hold every sample the channel took in, at its send
//!   time, with its fate; `late_us` is its release error.
//! - `/events` holds each profile segment coming into force, every safety
//!   event of each side and of the channel's watch, refused live swaps,
//!   faults, and the outcome at the end, from `summary.json`.
//!
//! Teleop before issue 28 wrote JSON-schema topics (`/<side>/tick`,
//! `/channel/<dir>`) with run-time log times; `teleop export DIR` of the same
//! directory writes the new format (README, "MCAP").

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::Value;
use teleop_common::control::Role;
use teleop_common::telemetry::DropCause;
use teleop_common::vocab::{Direction, PerDirection, PerRole};

use crate::foxglove::{ArmGeometry, ArmState, ControllerState, DelaySample, McapSink, Severity, View};
use crate::summary::{RunOutcome, Summary};

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct McapStats {
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Tick 0's wall-clock instant the log times start from (ns since 1970).
    pub started_unix_ns: u64,
    /// What the export had to assume (an older directory's start time, the
    /// paper's arm for a directory without its scenario).
    pub notes: Vec<String>,
}

/// A value's name as `summary.json` spells it (`live_swap`, `completed`).
fn serde_name<T: serde::Serialize>(x: &T) -> String {
    match serde_json::to_value(x) {
        Ok(Value::String(s)) => s,
        Ok(v) => v.to_string(),
        Err(_) => String::new(),
    }
}

/// One event: `(t_s, source, severity, text)`.
type Event = (f64, String, Severity, String);

/// The run's events from its summary, in time order.
fn events(summary: &Summary) -> Vec<Event> {
    let mut out: Vec<Event> = Vec::new();
    let mut push = |t_s: f64, source: &str, severity: Severity, kind: &str, detail: String| {
        out.push((t_s, source.to_string(), severity, format!("{kind}: {detail}")));
    };
    for (dir, net) in summary.network.directions().iter().map(|(d, n)| (d.name(), *n)) {
        for seg in &net.segments {
            let detail =
                format!("{} ({}, {}): {}", seg.profile, dir, serde_name(&seg.source), seg.description);
            push(seg.from_t_s, dir, Severity::Info, "profile", detail);
        }
    }
    for r in &summary.network.refused_swaps {
        push(r.t_s, "channel", Severity::Warning, "refused_swap", format!("{}: {}", r.request, r.error));
    }
    for (side, s) in summary.safety.sides().iter().map(|(r, s)| (r.name(), *s)) {
        for e in &s.events {
            push(e.t_s, side, Severity::Warning, e.kind.name(), e.detail.clone());
        }
    }
    for e in summary.safety.channel.iter().flatten() {
        push(e.t_s, "channel", Severity::Warning, e.kind.name(), e.detail.clone());
    }
    for f in &summary.faults {
        let source = f.process.map_or("run".to_string(), |p| p.name().to_string());
        push(f.t_s.unwrap_or(0.0), &source, Severity::Error, "fault", f.cause.clone());
    }
    let end = summary.ticks as f64 / summary.rate_hz;
    let severity = if summary.outcome == RunOutcome::Completed { Severity::Info } else { Severity::Error };
    push(
        end.min(summary.valid_until_s.max(0.0)).max(0.0),
        "run",
        severity,
        "outcome",
        serde_name(&summary.outcome),
    );
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// A channel message to write: `(t_s sent, seq, sample)`.
type Timed = (f64, u64, DelaySample);

/// Every sample the channel took in, per direction, in send order; `None`
/// for a directory without a channel log (a simulation).
fn channel_messages(
    dir: &Path,
    rate_hz: f64,
    run_id: Option<&str>,
) -> Result<Option<PerDirection<Vec<Timed>>>> {
    let has_log =
        std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?.flatten().any(|e| {
            e.file_name().to_string_lossy().starts_with("channel")
                && e.file_name().to_string_lossy().ends_with(crate::dir::LOG_SUFFIX)
        });
    if !has_log {
        return Ok(None);
    }
    let log = crate::logs::read_channel_logs(dir)?;
    // The channel's logs must be of the run the summary is of.
    let summary_file = dir.join(crate::dir::SUMMARY).display().to_string();
    teleop_common::run_id::check_one_run(
        run_id
            .map(|id| (summary_file, id))
            .into_iter()
            .chain(log.run_ids.iter().map(|(f, id)| (f.clone(), id.as_str()))),
    )
    .map_err(anyhow::Error::msg)?;
    let period_ns = 1e9 / rate_hz;
    let mut out: PerDirection<Vec<Timed>> = PerDirection::from_fn(|_| Vec::new());
    // The epoch: tick_mono_ns = epoch + seq · period.
    let epoch_ns =
        log.samples.first().map(|s| s.tick_mono_ns as f64 - s.seq as f64 * period_ns).unwrap_or(0.0);
    let lead_ns = log.release_lead_ns();
    for s in &log.samples {
        let sent = s.seq as f64 / rate_hz;
        out[s.direction].push((
            sent,
            s.seq,
            DelaySample {
                seq: s.seq,
                sent_t_s: sent,
                fate: "released".into(),
                delay_ms: (s.usable_ns() as f64 - s.tick_mono_ns as f64) / 1e6,
                release_t_s: (s.release_ns as f64 - epoch_ns) / 1e9,
                late_us: s.release_error_ns(lead_ns) as f64 / 1e3,
            },
        ));
    }
    for d in Direction::ALL {
        let fate = |seq: u64, fate: &str| {
            let sent = seq as f64 / rate_hz;
            let sample = DelaySample {
                seq,
                sent_t_s: sent,
                fate: fate.into(),
                delay_ms: f64::NAN,
                release_t_s: f64::NAN,
                late_us: f64::NAN,
            };
            (sent, seq, sample)
        };
        let lost = log.lost[d].iter().map(|&q| fate(q, "lost_by_profile"));
        let dropped = log.dropped[d].iter().map(|&(q, cause)| {
            fate(q, if cause == DropCause::QueueFull { "dropped_queue_full" } else { "dropped_by_drill" })
        });
        out[d].extend(lost.chain(dropped).collect::<Vec<_>>());
    }
    for (_, v) in out.iter_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }
    Ok(Some(out))
}

/// Where a CSV column of `master.csv` / `slave.csv` lands.
#[derive(Debug, Default)]
struct Layout {
    t_s: Option<usize>,
    joints: BTreeMap<&'static str, [Option<usize>; 2]>,
    w_hat: Option<usize>,
    theta: Vec<usize>,
    remote_age_ms: Option<usize>,
    held: Option<usize>,
    state: Option<usize>,
}

const JOINT_COLUMNS: [&str; 8] = ["q", "qd", "qdd", "tau", "e", "ed", "s", "f_ext"];

impl Layout {
    fn of(headers: &csv::StringRecord) -> Self {
        let mut l = Layout::default();
        for (i, h) in headers.iter().enumerate() {
            match h {
                "t_s" => l.t_s = Some(i),
                "w_hat" => l.w_hat = Some(i),
                "remote_age_ms" => l.remote_age_ms = Some(i),
                "held" => l.held = Some(i),
                "state" => l.state = Some(i),
                _ if h.starts_with("theta_r") => l.theta.push(i),
                _ => {
                    for stem in JOINT_COLUMNS {
                        if let Some(j) = h.strip_prefix(stem).and_then(|j| j.parse::<usize>().ok())
                            && (1..=2).contains(&j)
                        {
                            l.joints.entry(stem).or_default()[j - 1] = Some(i);
                        }
                    }
                }
            }
        }
        l
    }

    /// A row as the side's arm state and controller state.
    fn read(
        &self,
        row: &csv::StringRecord,
        tick: u64,
        line: u64,
        path: &Path,
    ) -> Result<(ArmState, ControllerState)> {
        let num = |i: Option<usize>| -> Result<f64> {
            let Some(i) = i else { return Ok(f64::NAN) };
            let field = row.get(i).unwrap_or_default();
            field
                .parse::<f64>()
                .with_context(|| format!("{}: line {line}: not a number: {field:?}", path.display()))
        };
        let joints = |stem: &str| -> Result<[f64; 2]> {
            let c = self.joints.get(stem).copied().unwrap_or_default();
            Ok([num(c[0])?, num(c[1])?])
        };
        let t_s = num(self.t_s)?;
        let e = joints("e")?;
        let arm = ArmState {
            t_s,
            tick,
            q: joints("q")?,
            qd: joints("qd")?,
            qdd: joints("qdd")?,
            tau: joints("tau")?,
            e,
            max_abs_e: e[0].abs().max(e[1].abs()),
            remote_age_ms: num(self.remote_age_ms)?,
            held: self.held.and_then(|i| row.get(i)) == Some("1"),
            state: self.state.and_then(|i| row.get(i)).unwrap_or_default().to_string(),
        };
        let controller = ControllerState {
            t_s,
            tick,
            ed: joints("ed")?,
            s: joints("s")?,
            w_hat: num(self.w_hat)?,
            theta: self.theta.iter().map(|&i| num(Some(i))).collect::<Result<_>>()?,
            f_ext: joints("f_ext")?,
        };
        Ok((arm, controller))
    }
}

/// The sub-directories of `dir` that hold a run (a `summary.json`), sorted:
/// the runs of a `teleop sim --controller all`.
pub fn run_dirs(dir: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.path()).filter(|p| p.join(crate::dir::SUMMARY).exists()).collect())
        .unwrap_or_default();
    dirs.sort();
    dirs
}

/// The summary of the one run `dir` holds; a directory of several runs is
/// refused naming them.
fn read_one_summary(dir: &Path) -> Result<Summary> {
    let summary_path = dir.join(crate::dir::SUMMARY);
    if !summary_path.exists() {
        let names: Vec<String> = run_dirs(dir)
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        let Some(first) = names.first() else {
            bail!("{}: not a run or simulation directory (no summary.json)", dir.display());
        };
        bail!(
            "{}: holds several runs, not one: export each of {} (e.g. teleop export {} --mcap {first}.mcap)",
            dir.display(),
            names.join(", "),
            dir.join(first).display(),
        );
    }
    let text = std::fs::read_to_string(&summary_path)
        .with_context(|| format!("reading {}", summary_path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a summary Teleop wrote", summary_path.display()))
}

fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// Tick 0's wall-clock instant (ns since 1970): the summary's, or for a
/// directory written before it was kept, the time in its run id (the
/// invocation's, to the second), said in a note.
fn started_unix_ns(summary: &Summary, notes: &mut Vec<String>) -> u64 {
    if let Some(t) = summary.started_unix_ns {
        return t;
    }
    if let Some(t) = summary.run_id.as_deref().and_then(teleop_common::run_id::unix_s_of) {
        notes.push(format!(
            "summary.json has no started_unix_ns (written before Teleop kept it): log times start at its run id's \
             time, {}",
            summary.run_id.as_deref().unwrap_or_default()
        ));
        return t * 1_000_000_000;
    }
    notes.push("summary.json has neither started_unix_ns nor a run id: log times start at 1970".into());
    0
}

/// The arms as the run's scenario has them (`DIR/scenario.toml`, or its
/// parent's for one run of a `teleop sim --controller all`), else the paper's.
fn geometry(dir: &Path, notes: &mut Vec<String>) -> PerRole<ArmGeometry> {
    let copy = [dir.join(crate::dir::SCENARIO_COPY), dir.join("..").join(crate::dir::SCENARIO_COPY)]
        .into_iter()
        .find(|p| p.exists());
    let sc = match copy.map(|p| (teleop_common::scenario::Scenario::from_file(&p), p)) {
        Some((Ok(sc), _)) => sc,
        Some((Err(e), p)) => {
            notes.push(format!("{}: {e}; the 3-D arms have the paper's links", p.display()));
            teleop_common::scenario::Scenario::paper()
        }
        None => {
            notes.push(format!("{}: no scenario.toml; the 3-D arms have the paper's links", dir.display()));
            teleop_common::scenario::Scenario::paper()
        }
    };
    PerRole::from_fn(|r| ArmGeometry::of(r, &sc.side_spec(r).arm))
}

/// Writes `dir`'s recording (a `teleop run` or `teleop sim` directory) to
/// `out` as MCAP.
pub fn export(dir: &Path, out: &Path) -> Result<McapStats> {
    let summary = read_one_summary(dir)?;
    let mut notes = Vec::new();
    let start_ns = started_unix_ns(&summary, &mut notes);
    let at = |t_s: f64| start_ns + ns(t_s);
    let geometry = geometry(dir, &mut notes);
    let file = File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let sink = McapSink::new(BufWriter::new(file)).with_context(|| format!("writing {}", out.display()))?;
    let mut view = View::new(sink, geometry, Some(summary.controller.clone()));
    let failed = |e: anyhow::Error| e.context(format!("writing {}", out.display()));

    // The two sides' CSVs, read in lockstep (one row a tick each).
    let mut sides = Vec::new();
    for role in [Role::Master, Role::Slave] {
        let path = crate::dir::RunDir::new(dir).csv(role);
        let mut reader = csv::Reader::from_path(&path)
            .with_context(|| format!("reading {} (run teleop report first?)", path.display()))?;
        let layout = Layout::of(reader.headers()?);
        sides.push((role, layout, reader.into_records(), path));
    }
    let mut channel = channel_messages(dir, summary.rate_hz, summary.run_id.as_deref())?
        .map(|m| m.iter().map(|(d, v)| (d, v.clone().into_iter().peekable())).collect::<Vec<_>>())
        .unwrap_or_default();
    let mut events = events(&summary).into_iter().peekable();
    let mut line = 1u64;
    loop {
        line += 1;
        let mut t_now = None;
        for (role, layout, rows, path) in &mut sides {
            if let Some(row) = rows.next() {
                let row = row.with_context(|| format!("{}: line {line}", path.display()))?;
                let (arm, controller) = layout.read(&row, line - 2, line, path)?;
                let t = at(arm.t_s);
                view.arm(*role, &arm, t).map_err(failed)?;
                view.controller(*role, &controller, t).map_err(failed)?;
                if arm.e.iter().all(|x| x.is_finite()) {
                    view.remote(*role, [arm.q[0] + arm.e[0], arm.q[1] + arm.e[1]], t).map_err(failed)?;
                }
                t_now = Some(arm.t_s);
            }
        }
        let horizon = t_now.unwrap_or(f64::INFINITY);
        for (d, msgs) in &mut channel {
            while let Some((t, _, _)) = msgs.peek()
                && *t <= horizon
            {
                let (t, _, m) = msgs.next().expect("peeked");
                view.delay(*d, &m, at(t)).map_err(failed)?;
            }
        }
        while let Some((t, ..)) = events.peek()
            && *t <= horizon
        {
            let (t, source, severity, text) = events.next().expect("peeked");
            view.event(&source, severity, text, at(t)).map_err(failed)?;
        }
        if t_now.is_none() {
            break;
        }
    }
    let sink = view.into_sink();
    let messages = sink.messages.clone();
    sink.finish().map_err(failed)?;
    Ok(McapStats { messages, started_unix_ns: start_ns, notes })
}

/// `--mcap` on `run` and `sim`: writes `dir/recording.mcap`; returns its path
/// and what went in.
pub fn export_beside(dir: &Path) -> Result<(PathBuf, McapStats)> {
    let out = dir.join(crate::dir::RECORDING);
    let stats = export(dir, &out)?;
    Ok((out, stats))
}

/// Where `teleop export` may write: never over one of the run's own files
/// (what it reads), and over another existing file only with `--force`.
pub fn check_destination(dir: &Path, out: &Path, force: bool) -> Result<()> {
    if !out.exists() {
        return Ok(());
    }
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let inside = match (parent.canonicalize(), dir.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if inside && out.extension().is_none_or(|e| e != "mcap") {
        bail!(
            "--mcap {}: is one of the run's own files, which export reads; allowed: a new file or an .mcap \
             (e.g. --mcap {})",
            out.display(),
            dir.join(crate::dir::RECORDING).display()
        );
    }
    if !force {
        bail!(
            "--mcap {}: exists; allowed: a file that does not exist yet, or --force to replace it",
            out.display()
        );
    }
    Ok(())
}
