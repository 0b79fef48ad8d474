//! `teleop export DIR --mcap FILE` (and `--mcap` on `run` and `sim`): a run's
//! or a simulation's recording as MCAP, the container Foxglove, PlotJuggler
//! and Rerun open, with JSON-schema channels so any field can be plotted.
//!
//! Topics (every message's log and publish time is its run time, ns since
//! tick 0; JSON numbers, `null` for a value the controller does not have):
//!
//! - `/master/tick`, `/slave/tick` (`teleop.Tick`): every CSV row of the side
//!   (`master.csv`, `slave.csv`), columns grouped as the CSV names them:
//!   `q`, `qd`, `qdd`, `tau`, `e`, `ed`, `s`, `f_ext` as joint arrays, `theta`
//!   as rules × joints, `w_hat`, `remote_age_ms`, `held`, `state`.
//! - `/channel/m2s`, `/channel/s2m` (`teleop.ChannelSample`, `teleop run`
//!   only: the simulator has no channel process): every sample the channel
//!   took in, at its send time: `fate` (`released`, `lost_by_profile`,
//!   `dropped_by_drill`), the achieved `delay_ms`, `late_us` behind its due
//!   time, its release time.
//! - `/events` (`teleop.Event`): each profile segment coming into force, every
//!   safety event of each side and of the channel's watch, refused live swaps,
//!   faults, and the outcome at the end, from `summary.json`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use teleop_common::control::Role;
use teleop_common::telemetry::DropCause;
use teleop_common::vocab::Direction;

use crate::summary::Summary;

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct McapStats {
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

/// How a CSV column lands in a tick message.
#[derive(Debug, Clone)]
enum Column {
    /// A number under its own name.
    Scalar(String),
    /// Element `j` (0-based) of the joint array `name`.
    Joint(String, usize),
    /// `theta[rule][joint]`.
    Theta(usize, usize),
    /// `held`: 0/1 to a boolean.
    Held,
    /// `state`: text.
    State,
}

fn column(name: &str) -> Column {
    if name == "held" {
        return Column::Held;
    }
    if name == "state" {
        return Column::State;
    }
    if let Some(rest) = name.strip_prefix("theta_r")
        && let Some((r, j)) = rest.split_once("_j")
        && let (Ok(r), Ok(j)) = (r.parse::<usize>(), j.parse::<usize>())
    {
        return Column::Theta(r - 1, j - 1);
    }
    let digits = name.len() - name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    if digits > 0 && digits < name.len() {
        let (stem, j) = name.split_at(name.len() - digits);
        if let Ok(j) = j.parse::<usize>()
            && j >= 1
        {
            return Column::Joint(stem.to_string(), j - 1);
        }
    }
    Column::Scalar(name.to_string())
}

fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// The JSON schema of a tick message for the CSV header `cols`.
fn tick_schema(cols: &[Column]) -> Value {
    let num = json!({"type": ["number", "null"]});
    let mut props = serde_json::Map::new();
    for c in cols {
        match c {
            Column::Scalar(n) => {
                props.insert(n.clone(), num.clone());
            }
            Column::Joint(n, _) => {
                props.insert(n.clone(), json!({"type": "array", "items": num}));
            }
            Column::Theta(..) => {
                props.insert(
                    "theta".into(),
                    json!({"type": "array", "description": "fuzzy weights θ, rules × joints (MODEL §4)", "items": {"type": "array", "items": num}}),
                );
            }
            Column::Held => {
                props.insert(
                    "held".into(),
                    json!({"type": "boolean", "description": "the loop did not run this tick"}),
                );
            }
            Column::State => {
                props.insert(
                    "state".into(),
                    json!({"type": "string", "description": "tracking, resuming, link_lost or faulted"}),
                );
            }
        }
    }
    json!({"title": "teleop.Tick", "description": "One tick of one side (a row of master.csv / slave.csv; units as in README's CSV table)", "type": "object", "properties": props})
}

/// One CSV row as a tick message.
fn tick_message(cols: &[Column], row: &csv::StringRecord, line: u64, path: &Path) -> Result<(f64, Value)> {
    let mut obj = serde_json::Map::new();
    let mut t_s = 0.0;
    for (c, field) in cols.iter().zip(row.iter()) {
        let x = || -> Result<f64> {
            field
                .parse::<f64>()
                .with_context(|| format!("{}: line {line}: not a number: {field:?}", path.display()))
        };
        match c {
            Column::Scalar(n) => {
                let v = x()?;
                if n == "t_s" {
                    t_s = v;
                }
                obj.insert(n.clone(), number(v));
            }
            Column::Joint(n, j) => {
                let v = x()?;
                let arr = obj.entry(n.clone()).or_insert_with(|| Value::Array(vec![]));
                if let Value::Array(a) = arr {
                    a.resize(a.len().max(j + 1), Value::Null);
                    a[*j] = number(v);
                }
            }
            Column::Theta(r, j) => {
                let v = x()?;
                let arr = obj.entry("theta").or_insert_with(|| Value::Array(vec![]));
                if let Value::Array(rules) = arr {
                    rules.resize(rules.len().max(r + 1), Value::Array(vec![]));
                    if let Value::Array(a) = &mut rules[*r] {
                        a.resize(a.len().max(j + 1), Value::Null);
                        a[*j] = number(v);
                    }
                }
            }
            Column::Held => {
                obj.insert("held".into(), Value::Bool(field == "1"));
            }
            Column::State => {
                obj.insert("state".into(), Value::String(field.to_string()));
            }
        }
    }
    Ok((t_s, Value::Object(obj)))
}

fn channel_schema() -> Value {
    json!({
        "title": "teleop.ChannelSample",
        "description": "One sample through the channel, at its send time",
        "type": "object",
        "properties": {
            "seq": {"type": "integer", "description": "the sender's tick"},
            "sent_t_s": {"type": "number", "description": "its tick time (s)"},
            "fate": {"type": "string", "enum": ["released", "lost_by_profile", "dropped_by_drill", "dropped_queue_full"]},
            "delay_ms": {"type": ["number", "null"], "description": "release time minus tick time (ms)"},
            "late_us": {"type": ["number", "null"], "description": "release time minus due time (µs)"},
            "release_t_s": {"type": ["number", "null"], "description": "when the channel released it (s)"},
            "transit_us": {"type": ["number", "null"], "description": "publish to arrival at the channel (µs)"}
        }
    })
}

fn event_schema() -> Value {
    json!({
        "title": "teleop.Event",
        "description": "A profile segment, safety event, refused swap, fault or the outcome",
        "type": "object",
        "properties": {
            "t_s": {"type": "number"},
            "source": {"type": "string", "description": "master, slave, channel, m2s, s2m or run"},
            "kind": {"type": "string"},
            "detail": {"type": "string"}
        }
    })
}

/// A value's name as `summary.json` spells it (`live_swap`, `completed`).
fn serde_name<T: serde::Serialize>(x: &T) -> String {
    match serde_json::to_value(x) {
        Ok(Value::String(s)) => s,
        Ok(v) => v.to_string(),
        Err(_) => String::new(),
    }
}

/// The run's events from its summary, in time order.
fn events(summary: &Summary) -> Vec<(f64, Value)> {
    let mut out = Vec::new();
    let mut push = |t_s: f64, source: &str, kind: &str, detail: String| {
        out.push((t_s, json!({"t_s": t_s, "source": source, "kind": kind, "detail": detail})));
    };
    for (dir, net) in summary.network.directions().iter().map(|(d, n)| (d.name(), *n)) {
        for seg in &net.segments {
            push(
                seg.from_t_s,
                dir,
                "profile",
                format!("{} ({}, {}): {}", seg.profile, dir, serde_name(&seg.source), seg.description),
            );
        }
    }
    for r in &summary.network.refused_swaps {
        push(r.t_s, "channel", "refused_swap", format!("{}: {}", r.request, r.error));
    }
    for (side, s) in summary.safety.sides().iter().map(|(r, s)| (r.name(), *s)) {
        for e in &s.events {
            push(e.t_s, side, e.kind.name(), e.detail.clone());
        }
    }
    for e in summary.safety.channel.iter().flatten() {
        push(e.t_s, "channel", e.kind.name(), e.detail.clone());
    }
    for f in &summary.faults {
        let source = f.process.map_or("run".to_string(), |p| p.name().to_string());
        push(f.t_s.unwrap_or(0.0), &source, "fault", f.cause.clone());
    }
    let end = summary.ticks as f64 / summary.rate_hz;
    push(end.min(summary.valid_until_s.max(0.0)).max(0.0), "run", "outcome", serde_name(&summary.outcome));
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// Channel messages per direction, in send order.
/// A message to write: `(t_s, sequence, JSON)`.
type Timed = (f64, u64, Value);

fn channel_messages(dir: &Path, rate_hz: f64, run_id: Option<&str>) -> Result<Option<[Vec<Timed>; 2]>> {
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
    let mut out: [Vec<Timed>; 2] = [vec![], vec![]];
    let idx = |d: Direction| match d {
        Direction::MasterToSlave => 0,
        Direction::SlaveToMaster => 1,
    };
    // The epoch: tick_mono_ns = epoch + seq · period.
    let epoch_ns =
        log.samples.first().map(|s| s.tick_mono_ns as f64 - s.seq as f64 * period_ns).unwrap_or(0.0);
    let lead_ns = log.release_lead_ns();
    for s in &log.samples {
        let sent = s.seq as f64 / rate_hz;
        out[idx(s.direction)].push((
            sent,
            s.seq,
            json!({
                "seq": s.seq,
                "sent_t_s": sent,
                "fate": "released",
                "delay_ms": (s.usable_ns() as f64 - s.tick_mono_ns as f64) / 1e6,
                "late_us": s.release_error_ns(lead_ns) as f64 / 1e3,
                "release_t_s": (s.release_ns as f64 - epoch_ns) / 1e9,
                "transit_us": (s.arrival_ns as f64 - s.publish_ns as f64) / 1e3,
            }),
        ));
    }
    for d in Direction::ALL {
        let fate = |seq: u64, fate: &str| {
            let sent = seq as f64 / rate_hz;
            (
                sent,
                seq,
                json!({"seq": seq, "sent_t_s": sent, "fate": fate, "delay_ms": null, "late_us": null, "release_t_s": null, "transit_us": null}),
            )
        };
        let lost = log.lost[d].iter().map(|&q| fate(q, "lost_by_profile"));
        let dropped = log.dropped[d].iter().map(|&(q, cause)| {
            fate(q, if cause == DropCause::QueueFull { "dropped_queue_full" } else { "dropped_by_drill" })
        });
        out[idx(d)].extend(lost.chain(dropped).collect::<Vec<_>>());
    }
    for v in &mut out {
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }
    Ok(Some(out))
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

/// Writes `dir`'s recording (a `teleop run` or `teleop sim` directory) to
/// `out` as MCAP.
pub fn export(dir: &Path, out: &Path) -> Result<McapStats> {
    let summary = read_one_summary(dir)?;
    let file = File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(format!("teleop {}", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(BufWriter::new(file))
        .with_context(|| format!("writing {}", out.display()))?;
    let mut stats = McapStats::default();
    let no_meta = BTreeMap::new();

    // The two sides' CSVs, read in lockstep (one row a tick each).
    let mut sides = Vec::new();
    for role in [Role::Master, Role::Slave] {
        let side = role.name();
        let path = crate::dir::RunDir::new(dir).csv(role);
        let mut reader = csv::Reader::from_path(&path)
            .with_context(|| format!("reading {} (run teleop report first?)", path.display()))?;
        let cols: Vec<Column> = reader.headers()?.iter().map(column).collect();
        let schema = w.add_schema("teleop.Tick", "jsonschema", tick_schema(&cols).to_string().as_bytes())?;
        let topic = format!("/{side}/tick");
        let mut meta = BTreeMap::new();
        meta.insert("controller".to_string(), summary.controller[role].clone());
        let channel = w.add_channel(schema, &topic, "json", &meta)?;
        sides.push((topic, channel, cols, reader.into_records(), path));
    }
    let channel_topics = match channel_messages(dir, summary.rate_hz, summary.run_id.as_deref())? {
        Some(msgs) => {
            let schema =
                w.add_schema("teleop.ChannelSample", "jsonschema", channel_schema().to_string().as_bytes())?;
            let mut v = Vec::new();
            for (topic, m) in ["/channel/m2s", "/channel/s2m"].into_iter().zip(msgs) {
                v.push((
                    topic.to_string(),
                    w.add_channel(schema, topic, "json", &no_meta)?,
                    m.into_iter().peekable(),
                ));
            }
            v
        }
        None => vec![],
    };
    let mut channel_topics = channel_topics;
    let ev_schema = w.add_schema("teleop.Event", "jsonschema", event_schema().to_string().as_bytes())?;
    let ev_channel = w.add_channel(ev_schema, "/events", "json", &no_meta)?;
    let mut events = events(&summary).into_iter().peekable();

    let mut write =
        |w: &mut mcap::Writer<BufWriter<File>>, topic: &str, channel: u16, seq: u64, t_s: f64, v: &Value| {
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: seq as u32,
                log_time: ns(t_s),
                publish_time: ns(t_s),
            };
            *stats.messages.entry(topic.to_string()).or_insert(0) += 1;
            w.write_to_known_channel(&header, v.to_string().as_bytes())
        };
    let mut line = 1u64;
    loop {
        line += 1;
        let mut t_now = None;
        for (topic, channel, cols, rows, path) in &mut sides {
            if let Some(row) = rows.next() {
                let row = row.with_context(|| format!("{}: line {line}", path.display()))?;
                let (t_s, msg) = tick_message(cols, &row, line, path)?;
                write(&mut w, topic, *channel, line - 2, t_s, &msg)?;
                t_now = Some(t_s);
            }
        }
        let horizon = t_now.unwrap_or(f64::INFINITY);
        for (topic, channel, msgs) in &mut channel_topics {
            while let Some((t, _, _)) = msgs.peek()
                && *t <= horizon
            {
                let (t, seq, m) = msgs.next().expect("peeked");
                write(&mut w, topic, *channel, seq, t, &m)?;
            }
        }
        let mut n = 0;
        while let Some((t, _)) = events.peek()
            && *t <= horizon
        {
            let (t, m) = events.next().expect("peeked");
            write(&mut w, "/events", ev_channel, n, t, &m)?;
            n += 1;
        }
        if t_now.is_none() {
            break;
        }
    }
    w.finish().with_context(|| format!("writing {}", out.display()))?;
    Ok(stats)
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
