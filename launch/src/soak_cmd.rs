//! `teleop soak`: the three processes for minutes or hours, the scenario's human
//! input repeating, with a live progress line and a `soak.json` of every loop's
//! timing (hdrhistogram, serialised), misses, losses, memory and CPU.
//!
//! The sides log timing only (a few dozen bytes a tick); the launcher follows the
//! logs while they grow for the live figures and samples each process's RSS and
//! CPU time from `/proc` once a second.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use base64::Engine;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use serde::Serialize;
use teleop_common::telemetry::{SideEntry, decode_frames};
use teleop_common::wire::Process;

use crate::cli::{RunArgs, SoakArgs, parse_duration_s};
use crate::logs::{Quantiles, read_channel_log, read_side_log};

/// How often the live figures and the /proc samples are taken.
const SAMPLE_EVERY: Duration = Duration::from_secs(1);

/// Follows a side's log as it grows, keeping live histograms.
#[derive(Debug)]
struct Tail {
    path: PathBuf,
    offset: u64,
    wake: Histogram<u64>,
    missed: u64,
}

impl Tail {
    fn new(path: PathBuf) -> Result<Self> {
        Ok(Self { path, offset: 0, wake: Histogram::new(3)?, missed: 0 })
    }

    fn update(&mut self) {
        let Ok(mut f) = File::open(&self.path) else { return };
        let mut buf = Vec::new();
        if f.seek(SeekFrom::Start(self.offset)).is_err() || f.read_to_end(&mut buf).is_err() {
            return;
        }
        let mut start = 0;
        if self.offset == 0 {
            // Preamble and header frame.
            if buf.len() < 16 {
                return;
            }
            let hlen = u32::from_le_bytes([buf[12], buf[13], buf[14], buf[15]]) as usize;
            if buf.len() < 16 + hlen {
                return;
            }
            start = 16 + hlen;
        }
        if let Ok((entries, used)) = decode_frames::<SideEntry>(&buf[start..]) {
            for e in entries {
                if let SideEntry::Timing(t) = e {
                    let _ = self.wake.record(t.wake_latency_ns.max(0) as u64);
                    self.missed += t.missed_before;
                }
            }
            self.offset += (start + used) as u64;
        }
    }
}

/// RSS (KiB) and CPU time (s) of a process from /proc, if it is alive.
fn proc_sample(pid: u32) -> Option<(u64, f64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss =
        status.lines().find_map(|l| l.strip_prefix("VmRSS:"))?.split_whitespace().next()?.parse().ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start after ')'.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks_per_s = 100.0; // USER_HZ on Linux
    let cpu = (fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / ticks_per_s;
    Some((rss, cpu))
}

/// Memory and CPU of one process over the soak.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Resources {
    /// `[t_s, rss_kib, cpu_s]` once a second.
    pub samples: Vec<(f64, u64, f64)>,
    /// RSS at the first sample after warm-up (5 s) (KiB).
    pub rss_after_warmup_kib: Option<u64>,
    /// RSS at the last sample (KiB).
    pub rss_end_kib: Option<u64>,
    /// Growth from warm-up to the end (KiB).
    pub rss_growth_kib: Option<i64>,
    /// CPU time at the first and last sample (s).
    pub cpu_s: (f64, f64),
}

/// One latency histogram: its quantiles and the histogram itself.
#[derive(Debug, Clone, Serialize)]
pub struct Hist {
    /// p50/p99/p99.9/max (µs).
    pub quantiles: Option<Quantiles>,
    /// hdrhistogram V2 + deflate, base64 (values in ns).
    pub hdr_v2_deflate_base64: String,
}

fn hist(values_ns: impl Iterator<Item = i64>) -> Result<Hist> {
    let mut h = Histogram::<u64>::new(3)?;
    for v in values_ns {
        let _ = h.record(v.max(0) as u64);
    }
    let mut bytes = Vec::new();
    V2DeflateSerializer::new()
        .serialize(&h, &mut bytes)
        .map_err(|e| anyhow!("serialising a histogram: {e:?}"))?;
    let us = |ns: u64| ns as f64 / 1000.0;
    let quantiles = (!h.is_empty()).then(|| Quantiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
        count: h.len(),
    });
    Ok(Hist { quantiles, hdr_v2_deflate_base64: base64::engine::general_purpose::STANDARD.encode(bytes) })
}

/// p50 and p99 of the first and last tenth of a run (µs).
#[derive(Debug, Clone, Serialize)]
pub struct Drift {
    /// First tenth.
    pub first_tenth: Option<Quantiles>,
    /// Last tenth.
    pub last_tenth: Option<Quantiles>,
}

/// One side over the soak.
#[derive(Debug, Clone, Serialize)]
pub struct SideSoak {
    /// Ticks run.
    pub ticks: u64,
    /// Deadlines missed.
    pub missed_ticks: u64,
    /// Tick indices after which periods were missed (the first 1000).
    pub missed_at_tick: Vec<u64>,
    /// The same as times since the run's epoch (s).
    pub missed_at_s: Vec<f64>,
    /// Wake-up latency.
    pub wake_latency: Hist,
    /// Period between consecutive wake-ups.
    pub period: Hist,
    /// Wake-up to publish.
    pub compute: Hist,
    /// Wake latency drift.
    pub wake_latency_drift: Drift,
    /// The real-time settings in force.
    pub realtime: Option<String>,
    /// The process ended in order.
    pub ended_in_order: bool,
    /// Memory and CPU.
    pub resources: Resources,
}

/// One direction through the channel over the soak.
#[derive(Debug, Clone, Serialize)]
pub struct DirectionSoak {
    /// Samples taken in.
    pub samples_in: u64,
    /// Samples released.
    pub samples_out: u64,
    /// Sequence numbers the sender never published (held ticks) or lost.
    pub sequence_gaps: u64,
    /// Gaps not explained by held ticks: lost.
    pub lost: u64,
    /// Extra copies.
    pub duplicated: u64,
    /// Release minus due time.
    pub delay_error: Hist,
}

/// The whole `soak.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Requested duration (s).
    pub duration_s: f64,
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Instance.
    pub instance: String,
    /// Master and slave.
    pub sides: BTreeMap<String, SideSoak>,
    /// The channel's settings, end and resources.
    pub channel: ChannelSoak,
    /// Per direction.
    pub directions: BTreeMap<String, DirectionSoak>,
}

/// The channel process over the soak.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelSoak {
    /// Samples released.
    pub released: u64,
    /// The real-time settings in force.
    pub realtime: Option<String>,
    /// The process ended in order.
    pub ended_in_order: bool,
    /// Memory and CPU.
    pub resources: Resources,
}

fn quantiles_of(values: &[i64]) -> Option<Quantiles> {
    crate::logs::quantiles_us(values.iter().copied())
}

fn side_soak(path: &Path, period_ns: u64, resources: Resources) -> Result<SideSoak> {
    let log = read_side_log(path)?;
    let t: Vec<_> = log.tick_timings().collect();
    let wake: Vec<i64> = t.iter().map(|x| x.wake_latency_ns).collect();
    let period = t.windows(2).map(|w| {
        let dk = (w[1].k - w[0].k) as i64;
        dk * period_ns as i64 + w[1].wake_latency_ns - w[0].wake_latency_ns
    });
    let tenth = (wake.len() / 10).max(1);
    Ok(SideSoak {
        ticks: t.len() as u64,
        missed_ticks: t.iter().map(|x| x.missed_before).sum(),
        missed_at_tick: t.iter().filter(|x| x.missed_before > 0).map(|x| x.k).take(1000).collect(),
        missed_at_s: t
            .iter()
            .filter(|x| x.missed_before > 0)
            .map(|x| (x.k * period_ns) as f64 * 1e-9)
            .take(1000)
            .collect(),
        wake_latency: hist(wake.iter().copied())?,
        period: hist(period)?,
        compute: hist(t.iter().map(|x| x.compute_ns as i64))?,
        wake_latency_drift: Drift {
            first_tenth: quantiles_of(&wake[..tenth.min(wake.len())]),
            last_tenth: quantiles_of(&wake[wake.len().saturating_sub(tenth)..]),
        },
        realtime: log.header.as_ref().map(|h| h.realtime.clone()),
        ended_in_order: log.end.is_some(),
        resources,
    })
}

/// `teleop soak`.
pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let duration_s = parse_duration_s(&args.duration).map_err(|e| anyhow!(e))?;
    let run_args = RunArgs {
        scenario: args.scenario.clone(),
        controller: None,
        instance: args.instance.clone(),
        tm: None,
        ts: None,
        out: args.out.clone(),
        clock: teleop_runtime::args::ClockMode::Realtime,
        profile: args.profile.clone(),
        rt: args.rt.clone(),
        soak_s: Some(duration_s),
        rate: args.rate,
    };
    let bar = indicatif::ProgressBar::new(duration_s.ceil() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} / {len}s [{bar:24}] {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let plain = bar.is_hidden();
    let started = Instant::now();
    let mut last = Instant::now() - SAMPLE_EVERY;
    let mut tails: Option<[Tail; 2]> = None;
    let resources: std::cell::RefCell<BTreeMap<&'static str, Resources>> =
        std::cell::RefCell::new(BTreeMap::new());
    let mut poll = |pids: &[(Process, u32)], out: &Path| {
        if last.elapsed() < SAMPLE_EVERY {
            return;
        }
        last = Instant::now();
        let t = started.elapsed().as_secs_f64();
        for (p, pid) in pids {
            if let Some((rss, cpu)) = proc_sample(*pid) {
                let mut map = resources.borrow_mut();
                let r = map.entry(p.name()).or_default();
                r.samples.push((t, rss, cpu));
            }
        }
        if tails.is_none() {
            tails = Tail::new(out.join("master.tlog"))
                .ok()
                .zip(Tail::new(out.join("slave.tlog")).ok())
                .map(|(a, b)| [a, b]);
        }
        let mut msg = String::new();
        if let Some(ts) = tails.as_mut() {
            for (name, tail) in ["master", "slave"].iter().zip(ts.iter_mut()) {
                tail.update();
                msg.push_str(&format!(
                    "{name} p99 {:.0} max {:.0} µs, missed {} | ",
                    tail.wake.value_at_quantile(0.99) as f64 / 1e3,
                    tail.wake.max() as f64 / 1e3,
                    tail.missed
                ));
            }
        }
        bar.set_position(t as u64);
        bar.set_message(msg.clone());
        if plain && (t as u64).is_multiple_of(10) {
            eprintln!("[soak] {t:.0} s / {duration_s:.0} s: {msg}");
        }
    };
    let out_dir: std::cell::RefCell<Option<(PathBuf, u64)>> = std::cell::RefCell::new(None);
    let mut finish = |out: &Path, sc: &teleop_common::scenario::Scenario, _: &RunArgs| -> Result<()> {
        *out_dir.borrow_mut() = Some((out.to_path_buf(), sc.timing.period_ns() / 1000));
        let period_ns = sc.timing.period_ns();
        let res = |name: &str| {
            let mut r = resources.borrow().get(name).cloned().unwrap_or_default();
            r.rss_after_warmup_kib = r.samples.iter().find(|s| s.0 >= 5.0).or(r.samples.first()).map(|s| s.1);
            r.rss_end_kib = r.samples.last().map(|s| s.1);
            r.rss_growth_kib = r.rss_after_warmup_kib.zip(r.rss_end_kib).map(|(a, b)| b as i64 - a as i64);
            r.cpu_s = (r.samples.first().map_or(0.0, |s| s.2), r.samples.last().map_or(0.0, |s| s.2));
            r
        };
        let mut sides = BTreeMap::new();
        for name in ["master", "slave"] {
            sides.insert(
                name.to_string(),
                side_soak(&out.join(format!("{name}.tlog")), period_ns, res(name))?,
            );
        }
        let ch = read_channel_log(&out.join("channel.tlog"))?;
        let mut directions = BTreeMap::new();
        for (dir, sender) in [("m2s", "master"), ("s2m", "slave")] {
            let samples: Vec<_> = ch.samples.iter().filter(|s| s.direction.name() == dir).collect();
            let gaps: u64 = ch.gaps.iter().filter(|(d, _)| d.name() == dir).map(|(_, n)| n).sum();
            let held = sides.get(sender).map_or(0, |s| s.missed_ticks);
            let counts = ch.counts.get(dir).copied().unwrap_or_default();
            directions.insert(
                dir.to_string(),
                DirectionSoak {
                    samples_in: counts.received,
                    samples_out: samples.len() as u64,
                    sequence_gaps: gaps,
                    lost: gaps.saturating_sub(held),
                    duplicated: counts.duplicated,
                    delay_error: hist(samples.iter().map(|s| s.release_ns as i64 - s.due_ns as i64))?,
                },
            );
        }
        let report = SoakReport {
            duration_s,
            rate_hz: sc.timing.rate_hz,
            instance: args.instance.clone(),
            sides,
            channel: ChannelSoak {
                released: ch.samples.len() as u64,
                realtime: ch.header.as_ref().map(|h| h.realtime.clone()),
                ended_in_order: ch.end.is_some(),
                resources: res("channel"),
            },
            directions,
        };
        std::fs::write(out.join("soak.json"), serde_json::to_string_pretty(&report)? + "\n")
            .context("writing soak.json")?;
        bar.finish_and_clear();
        println!("soak of {duration_s} s at {} Hz", sc.timing.rate_hz);
        println!(
            "{:<8} {:>9} {:>7} {:>9} {:>9} {:>9} {:>9} {:>10}",
            "process", "ticks", "missed", "wake p50", "wake p99", "p99.9", "max", "RSS Δ KiB"
        );
        for (name, s) in &report.sides {
            let q = s.wake_latency.quantiles.clone();
            let f = |v: Option<f64>| v.map_or_else(|| "-".into(), |x| format!("{x:.1}"));
            println!(
                "{name:<8} {:>9} {:>7} {:>9} {:>9} {:>9} {:>9} {:>10}",
                s.ticks,
                s.missed_ticks,
                f(q.as_ref().map(|q| q.p50)),
                f(q.as_ref().map(|q| q.p99)),
                f(q.as_ref().map(|q| q.p999)),
                f(q.as_ref().map(|q| q.max)),
                s.resources.rss_growth_kib.map_or_else(|| "-".into(), |g| g.to_string())
            );
        }
        for (d, s) in &report.directions {
            let q = s.delay_error.quantiles.clone();
            println!(
                "{d:<8} in {} out {} lost {} duplicated {} delay error p99 {} µs",
                s.samples_in,
                s.samples_out,
                s.lost,
                s.duplicated,
                q.map_or_else(|| "-".into(), |q| format!("{:.1}", q.p99))
            );
        }
        Ok(())
    };
    let code = crate::run_cmd::execute(&run_args, &mut poll, &mut finish)?;
    let dir = out_dir.borrow().clone();
    if let (true, Some((out, period_us))) = (args.baseline, dir) {
        baseline(&out, duration_s, period_us, args.rt.rt_priority)?;
    }
    Ok(code)
}

/// Runs cyclictest back to back with the soak and adds it, with ratios, to
/// `soak.json`.
fn baseline(out: &Path, duration_s: f64, period_us: u64, priority: Option<i32>) -> Result<()> {
    eprintln!("[soak] baseline: cyclictest for {duration_s} s, period {period_us} µs");
    let path = out.join("soak.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).context("reading soak.json")?)
            .context("parsing soak.json")?;
    match crate::baseline::run(duration_s, period_us, priority) {
        Ok(c) => {
            let mut ratios = serde_json::Map::new();
            for side in ["master", "slave"] {
                let q = &json["sides"][side]["wake_latency"]["quantiles"];
                let ratio = |key: &str, base: f64| q[key].as_f64().map(|v| v / base.max(1.0));
                ratios.insert(
                    side.to_string(),
                    serde_json::json!({ "p50": ratio("p50", c.p50), "p99": ratio("p99", c.p99), "p999": ratio("p999", c.p999), "max": ratio("max", c.max) }),
                );
                println!(
                    "{side}: p99 {:.1} µs = {:.2} × cyclictest's {:.1} µs",
                    q["p99"].as_f64().unwrap_or(f64::NAN),
                    ratio("p99", c.p99).unwrap_or(f64::NAN),
                    c.p99
                );
            }
            json["baseline"] = serde_json::json!({ "cyclictest": c, "ratios": ratios });
        }
        Err(why) => {
            eprintln!("[soak] {why}");
            json["baseline"] = serde_json::json!({ "skipped": why });
        }
    }
    std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n").context("writing soak.json")?;
    Ok(())
}
