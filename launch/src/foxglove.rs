//! `teleop foxglove`: a live run served to Foxglove over its WebSocket
//! protocol (issue 28). A tap process, never inside a loop: it reads the
//! instance through the documented wire (docs/WIRE.md, `teleop_runtime::tap`)
//! and writes the view's topics (`teleop_record::foxglove`, the same topics
//! and schemas `teleop export --mcap` writes) to Foxglove's server.
//!
//! - It attaches to a run already going (its run time from the sequence
//!   numbers until it sees a START) and to the next run of the instance.
//! - It is slow never at the run's expense: the tap's own subscribers lose
//!   their oldest samples when it lags (iceoryx2 safe overflow), and the
//!   server's queue for each client drops that client's oldest messages when
//!   the client reads too slowly (`--backlog` messages).
//! - Log times are wall-clock: the sample's CLOCK_MONOTONIC instant plus the
//!   offset of the two clocks on this host.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result, anyhow, bail};
use foxglove::{Context, RawChannel, Schema, WebSocketServer};
use teleop_common::control::Role;
use teleop_common::safety::SideState;
use teleop_common::scenario::Scenario;
use teleop_common::vocab::{Direction, PerRole};
use teleop_record::foxglove::{ArmGeometry, ArmState, DelaySample, Severity, Sink, View};
use teleop_runtime::tap::{Seen, Stream, Tap};
use teleop_runtime::wire::{Control, Status, WireSample};

use crate::cli::FoxgloveArgs;
use crate::live::LiveState;

/// Foxglove's server as a [`Sink`]: one raw channel a topic, made on the
/// first message.
pub struct ServerSink {
    ctx: Arc<Context>,
    channels: Vec<(&'static str, Arc<RawChannel>)>,
    /// Messages written per topic.
    pub messages: BTreeMap<&'static str, u64>,
}

impl std::fmt::Debug for ServerSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerSink").field("messages", &self.messages).finish_non_exhaustive()
    }
}

impl ServerSink {
    /// A sink on `ctx`.
    pub fn new(ctx: Arc<Context>) -> Self {
        Self { ctx, channels: Vec::new(), messages: BTreeMap::new() }
    }
}

impl Sink for ServerSink {
    fn write(
        &mut self,
        topic: &'static str,
        schema: &Schema,
        metadata: &BTreeMap<String, String>,
        data: &[u8],
        unix_ns: u64,
    ) -> Result<()> {
        let i = self.channel(topic, schema, metadata)?;
        self.channels[i].1.log_with_meta(data, foxglove::PartialMetadata::with_log_time(unix_ns));
        *self.messages.entry(topic).or_insert(0) += 1;
        Ok(())
    }

    fn announce(
        &mut self,
        topic: &'static str,
        schema: &Schema,
        metadata: &BTreeMap<String, String>,
    ) -> Result<()> {
        self.channel(topic, schema, metadata).map(|_| ())
    }
}

impl ServerSink {
    fn channel(
        &mut self,
        topic: &'static str,
        schema: &Schema,
        metadata: &BTreeMap<String, String>,
    ) -> Result<usize> {
        if let Some(i) = self.channels.iter().position(|(t, _)| *t == topic) {
            return Ok(i);
        }
        let ch = self
            .ctx
            .channel_builder(topic)
            .schema(schema.clone())
            .message_encoding("protobuf")
            .metadata(metadata.clone())
            .build_raw()
            .map_err(|e| anyhow!("advertising {topic}: {e}"))?;
        self.channels.push((topic, ch));
        Ok(self.channels.len() - 1)
    }
}

/// `CLOCK_REALTIME - CLOCK_MONOTONIC` now (ns).
fn wall_minus_monotonic_ns() -> i128 {
    teleop_common::run_id::unix_now_ns() as i128 - teleop_runtime::clock::monotonic_ns() as i128
}

/// What the tap makes of the run for Foxglove: the live state (`crate::live`)
/// and the view it writes.
pub struct LiveView<S: Sink> {
    view: View<S>,
    state: LiveState,
    /// `CLOCK_REALTIME - CLOCK_MONOTONIC` (ns), measured at the start.
    offset_ns: i128,
    /// The least run time between two messages of one stream (s; 0: every
    /// sample).
    min_interval_s: f64,
    /// The run time last written per stream ([`Stream::ALL`] order).
    last_t_s: [f64; 4],
    /// Each side's state as last written, to tell its changes.
    side_state: PerRole<Option<&'static str>>,
}

impl<S: Sink> std::fmt::Debug for LiveView<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView").field("min_interval_s", &self.min_interval_s).finish_non_exhaustive()
    }
}

impl<S: Sink> LiveView<S> {
    /// A view writing to `sink`, at most `rate_hz` messages a second per
    /// stream (`None`: every sample).
    pub fn new(sink: S, geometry: PerRole<ArmGeometry>, rate_hz: Option<f64>) -> Result<Self> {
        let mut view = View::new(sink, geometry, None);
        view.announce_live()?;
        Ok(Self {
            view,
            state: LiveState::default(),
            offset_ns: wall_minus_monotonic_ns(),
            min_interval_s: rate_hz.map_or(0.0, |r| 1.0 / r),
            last_t_s: [f64::NEG_INFINITY; 4],
            side_state: PerRole::from_fn(|_| None),
        })
    }

    /// The sink.
    pub fn sink(&self) -> &S {
        self.view.sink()
    }

    fn wall_ns(&self, mono_ns: u64) -> u64 {
        (mono_ns as i128 + self.offset_ns).max(0) as u64
    }

    /// Takes one thing the tap saw and writes what it shows.
    pub fn observe(&mut self, seen: Seen) -> Result<()> {
        self.state.observe(seen);
        match seen {
            Seen::Control(c) if c.command == Control::START => {
                self.offset_ns = wall_minus_monotonic_ns();
                self.last_t_s = [f64::NEG_INFINITY; 4];
                self.side_state = PerRole::from_fn(|_| None);
                let at = self.wall_ns(c.epoch_ns.max(teleop_runtime::clock::monotonic_ns()));
                let text = format!("start: tick 0 at CLOCK_MONOTONIC {} ns", c.epoch_ns);
                self.view.event("run", Severity::Info, text, at)
            }
            Seen::Control(c) if c.command == Control::STOP => {
                let at = self.wall_ns(teleop_runtime::clock::monotonic_ns());
                self.view.event("run", Severity::Warning, "stop: the launcher stopped the run".into(), at)
            }
            Seen::Control(_) => Ok(()),
            Seen::Status(s) => self.status(s),
            Seen::Profiles(p) => {
                let at = self.wall_ns(teleop_runtime::clock::monotonic_ns());
                for d in Direction::ALL {
                    let (from_seq, name) = p.get(d);
                    let text = format!("profile: {name} ({}, from tick {from_seq})", d.name());
                    self.view.event(d.name(), Severity::Info, text, at)?;
                }
                Ok(())
            }
            Seen::Sample(stream, s) => self.sample(stream, s),
        }
    }

    fn status(&mut self, s: Status) -> Result<()> {
        let name = match s.process {
            1..=3 => teleop_runtime::wire::process_from_code(s.process).map(|p| p.name()),
            _ => None,
        };
        let Some(name) = name else { return Ok(()) };
        let at = self.wall_ns(teleop_runtime::clock::monotonic_ns());
        match s.state {
            Status::DONE => self.view.event(name, Severity::Info, "done: ran to the end".into(), at),
            Status::STOPPED => self.view.event(name, Severity::Warning, "stopped: ended early".into(), at),
            _ => Ok(()),
        }
    }

    fn due(&mut self, stream: Stream, t_s: f64) -> bool {
        let last = &mut self.last_t_s[stream as usize];
        if self.min_interval_s > 0.0 && t_s < *last + self.min_interval_s - 1e-9 && t_s >= *last {
            return false;
        }
        *last = t_s;
        true
    }

    fn sample(&mut self, stream: Stream, s: WireSample) -> Result<()> {
        let t_s = self.state.t_s(&s);
        if !self.due(stream, t_s) {
            return Ok(());
        }
        match stream {
            Stream::MasterOut | Stream::SlaveOut => {
                let role = if stream == Stream::MasterOut { Role::Master } else { Role::Slave };
                let side = if role == Role::Master { &self.state.master } else { &self.state.slave };
                let e = side.error().unwrap_or([f64::NAN; 2]);
                let remote_age_ms =
                    side.remote.map_or(f64::NAN, |r| (s.tick_mono_ns as f64 - r.tick_mono_ns as f64) / 1e6);
                let state = SideState::from_code(s.state).name();
                let arm = ArmState {
                    t_s,
                    tick: s.seq,
                    q: s.q,
                    qd: s.qd,
                    qdd: s.qdd,
                    tau: s.tau,
                    e,
                    max_abs_e: e[0].abs().max(e[1].abs()),
                    remote_age_ms,
                    held: false,
                    state: state.to_string(),
                };
                let at = self.wall_ns(s.tick_mono_ns);
                self.view.arm(role, &arm, at)?;
                let was = self.side_state[role].replace(state);
                if was.is_some_and(|w| w != state) {
                    let severity = if state == "tracking" { Severity::Info } else { Severity::Warning };
                    let text = format!("state: {} -> {state} at t = {t_s:.3} s", was.unwrap_or_default());
                    self.view.event(role.name(), severity, text, at)?;
                }
                Ok(())
            }
            Stream::ToSlave | Stream::ToMaster => {
                let (d, receiver) = if stream == Stream::ToSlave {
                    (Direction::MasterToSlave, Role::Slave)
                } else {
                    (Direction::SlaveToMaster, Role::Master)
                };
                let usable_ns = s.release_ns.max(s.due_ns);
                let release_t_s =
                    self.state.epoch_ns.map_or(f64::NAN, |e| (s.release_ns as f64 - e as f64) / 1e9);
                let sample = DelaySample {
                    seq: s.seq,
                    sent_t_s: t_s,
                    fate: "released".into(),
                    delay_ms: (usable_ns as f64 - s.tick_mono_ns as f64) / 1e6,
                    release_t_s,
                    late_us: f64::NAN,
                };
                self.view.delay(d, &sample, self.wall_ns(s.tick_mono_ns))?;
                self.view.remote(receiver, s.q, self.wall_ns(usable_ns))
            }
        }
    }
}

/// The arms of `scenario` (the paper's when none is given).
fn geometry(scenario: Option<&std::path::Path>) -> Result<PerRole<ArmGeometry>> {
    let sc = match scenario {
        Some(p) => Scenario::from_file(p).map_err(|e| anyhow!("{e}"))?,
        None => Scenario::paper(),
    };
    Ok(PerRole::from_fn(|r| ArmGeometry::of(r, &sc.side_spec(r).arm)))
}

fn check_args(args: &FoxgloveArgs) -> Result<()> {
    teleop_runtime::wire::check_instance(&args.instance).map_err(|e| anyhow!(e))?;
    if let Some(r) = args.rate_hz
        && !(r.is_finite() && r > 0.0 && r <= 100_000.0)
    {
        bail!("--rate-hz = {r}: allowed: more than 0 and at most 100000 messages a second per topic");
    }
    if args.backlog == 0 {
        bail!("--backlog = 0: allowed: at least 1 message queued per client");
    }
    Ok(())
}

/// `teleop foxglove`.
pub fn run(args: &FoxgloveArgs) -> Result<ExitCode> {
    check_args(args)?;
    let geometry = geometry(args.scenario.as_deref())?;
    let stop = teleop_runtime::signals::StopFlag::install().context("installing signal handlers")?;
    let ctx = Context::new();
    let server = WebSocketServer::new()
        .name(format!("teleop {} (instance {})", env!("CARGO_PKG_VERSION"), args.instance))
        .bind(args.host.clone(), args.port)
        .message_backlog_size(args.backlog)
        .context(&ctx)
        .start_blocking()
        .map_err(|e| {
            anyhow!("--host {} --port {}: serving Foxglove's WebSocket protocol: {e}", args.host, args.port)
        })?;
    let mut tap = Tap::new(&args.instance, "tap.foxglove")?;
    let g = &geometry.master;
    crate::console::out(&format!(
        "foxglove: ws://{}:{} (instance {:?}; arms l1 {} m, l2 {} m); in Foxglove: Open connection, Foxglove \
         WebSocket; layout: docs/foxglove/teleop.json; Ctrl-C to leave",
        args.host,
        server.port(),
        args.instance,
        g.l1_m,
        g.l2_m
    ));
    let mut live = LiveView::new(ServerSink::new(ctx.clone()), geometry, args.rate_hz)?;
    let result = (|| -> Result<()> {
        while !stop.is_set() {
            tap.attach()?;
            let mut failed = None;
            let n = tap.poll(|seen| {
                if failed.is_none()
                    && let Err(e) = live.observe(seen)
                {
                    failed = Some(e);
                }
            })?;
            if let Some(e) = failed {
                return Err(e);
            }
            if n == 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        Ok(())
    })();
    server.stop().wait_blocking();
    let total: u64 = live.sink().messages.values().sum();
    crate::console::err(&format!("foxglove: left; {total} messages written"));
    result.map(|()| ExitCode::SUCCESS)
}
