//! The Foxglove view of a run (issue 28): the topics both `teleop foxglove`
//! (live, over Foxglove's WebSocket protocol) and `teleop export --mcap` (a
//! recording) write, their protobuf messages, and the two-link arm's forward
//! kinematics (MODEL §1) as transforms for the 3-D panel.
//!
//! One [`View`] writes every message to a [`Sink`]: the live tap's sink is
//! Foxglove's WebSocket server, the export's an MCAP file, so the two write
//! the same topics with the same schemas (protobuf, schemas embedded;
//! PlotJuggler reads them without plugins). Log times are wall-clock
//! (ns since 1970 UTC): tick 0's instant plus the run time.
//!
//! | topic | message | what |
//! |---|---|---|
//! | `/master/arm`, `/slave/arm` | `armstate.ArmState` | a side's tick: `q`, `qd`, `qdd`, `tau`, `e = q_remote - q_own`, `max_abs_e`, `remote_age_ms`, `held`, `state` |
//! | `/master/controller`, `/slave/controller` | `controllerstate.ControllerState` | a recording only (not on the wire): `ed`, `s`, `w_hat`, `theta`, `f_ext` |
//! | `/m2s/delay`, `/s2m/delay` | `delaysample.DelaySample` | a sample through the channel at its send time: `fate`, the achieved `delay_ms` |
//! | `/tf` | `foxglove.FrameTransforms` | each arm `world → <arm>/base → link1 → link2 → tool`, and the remote arm as each side has it (`master/remote/…` on the master's base) |
//! | `/events` | `foxglove.Log` | profile switches, safety events, faults, the start and the end |

use std::collections::BTreeMap;

use foxglove::Encode;
use foxglove::messages::{FrameTransform, FrameTransforms, Log, Quaternion, Timestamp, Vector3};
use teleop_common::control::Role;
use teleop_common::plant::TwoLinkParams;
use teleop_common::vocab::{Direction, PerRole};

/// The topics, by name.
pub mod topic {
    use teleop_common::control::Role;
    use teleop_common::vocab::Direction;

    /// Every arm's transforms.
    pub const TF: &str = "/tf";
    /// Profile switches, safety events, faults, start and end.
    pub const EVENTS: &str = "/events";

    /// A side's tick.
    pub fn arm(role: Role) -> &'static str {
        match role {
            Role::Master => "/master/arm",
            Role::Slave => "/slave/arm",
        }
    }

    /// A side's controller internals (recordings only).
    pub fn controller(role: Role) -> &'static str {
        match role {
            Role::Master => "/master/controller",
            Role::Slave => "/slave/controller",
        }
    }

    /// A direction's samples through the channel.
    pub fn delay(d: Direction) -> &'static str {
        match d {
            Direction::MasterToSlave => "/m2s/delay",
            Direction::SlaveToMaster => "/s2m/delay",
        }
    }
}

/// One tick of one side (a row of `master.csv` / `slave.csv`, or a sample
/// the side published, live). Units: rad, rad/s, rad/s², N m, ms.
#[derive(Debug, Clone, Default, PartialEq, Encode)]
pub struct ArmState {
    /// Run time of the tick (s since tick 0).
    pub t_s: f64,
    /// The tick `k`.
    pub tick: u64,
    /// Joint angles `q` (rad, from the horizontal).
    pub q: [f64; 2],
    /// Joint velocities `q'` (rad/s).
    pub qd: [f64; 2],
    /// Joint accelerations `q''` (rad/s²).
    pub qdd: [f64; 2],
    /// The controller's torque `tau` (N m).
    pub tau: [f64; 2],
    /// The tracking error `e = q_remote - q_own` (rad; NaN before a remote
    /// sample came).
    pub e: [f64; 2],
    /// `max_j |e_j|` (rad).
    pub max_abs_e: f64,
    /// The age of the remote sample the error uses (ms): the achieved delay.
    pub remote_age_ms: f64,
    /// The loop did not run this tick (a recording's held rows; live, a held
    /// tick publishes nothing).
    pub held: bool,
    /// The side's mode (MODEL §7a): `tracking`, `resuming`, `link_lost`,
    /// `faulted`, `stopped`.
    pub state: String,
}

/// A side's controller internals at one tick (recordings only: they are not
/// on the wire).
#[derive(Debug, Clone, Default, PartialEq, Encode)]
pub struct ControllerState {
    /// Run time (s since tick 0).
    pub t_s: f64,
    /// The tick `k`.
    pub tick: u64,
    /// `e'` (rad/s).
    pub ed: [f64; 2],
    /// The sliding surface `s` (MODEL §3).
    pub s: [f64; 2],
    /// The adaptive gain estimate `ŵ` (MODEL §5).
    pub w_hat: f64,
    /// The fuzzy weights `θ` (MODEL §4), rule-major: `theta[r * 2 + j]`.
    pub theta: Vec<f64>,
    /// The outside world's torque on the arm `F_ext` (N m): the operator's on
    /// the master, the environment's on the slave.
    pub f_ext: [f64; 2],
}

/// One sample through the channel, at its send time.
#[derive(Debug, Clone, Default, PartialEq, Encode)]
pub struct DelaySample {
    /// The sender's tick.
    pub seq: u64,
    /// Its tick time (s since tick 0).
    pub sent_t_s: f64,
    /// `released`, `lost_by_profile`, `dropped_by_drill` or `dropped_queue_full`.
    pub fate: String,
    /// When it was usable at the receiver minus its tick time (ms; NaN if not
    /// released).
    pub delay_ms: f64,
    /// When the channel released it (s since tick 0; NaN if not released).
    pub release_t_s: f64,
    /// Its release minus its due time less the channel's lead (µs; NaN live,
    /// where the lead is not on the wire, and if not released).
    pub late_us: f64,
}

/// Where an arm is drawn and how long its links are (MODEL §1: the planar
/// arm in its vertical plane, angles from the horizontal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmGeometry {
    /// `l1` (m).
    pub l1_m: f64,
    /// `l2` (m).
    pub l2_m: f64,
    /// The base in the `world` frame (m).
    pub base_m: [f64; 3],
}

/// How far apart the two arms stand in the 3-D panel (m, along `world`'s y).
pub const ARM_SPACING_M: f64 = 2.0;

impl ArmGeometry {
    /// A side's arm from its parameters: the master at `y = -1 m`, the slave
    /// at `y = +1 m`, each in its own `x`-`z` plane.
    pub fn of(role: Role, p: &TwoLinkParams) -> Self {
        let y = match role {
            Role::Master => -ARM_SPACING_M / 2.0,
            Role::Slave => ARM_SPACING_M / 2.0,
        };
        Self { l1_m: p.l1_m, l2_m: p.l2_m, base_m: [0.0, y, 0.0] }
    }

    /// The tool's position in the base frame (m): `(l1 cos q1 + l2 cos(q1 +
    /// q2), 0, l1 sin q1 + l2 sin(q1 + q2))`.
    pub fn tool_in_base(&self, q: [f64; 2]) -> [f64; 3] {
        let (a, b) = (q[0], q[0] + q[1]);
        [self.l1_m * a.cos() + self.l2_m * b.cos(), 0.0, self.l1_m * a.sin() + self.l2_m * b.sin()]
    }
}

/// A rotation by `angle` about `-y`: it turns `x` toward `+z`, so a joint
/// angle from the horizontal lifts its link (MODEL §1).
fn about_minus_y(angle_rad: f64) -> Quaternion {
    let h = angle_rad / 2.0;
    Quaternion { x: 0.0, y: -h.sin(), z: 0.0, w: h.cos() }
}

fn frame(stamp: Timestamp, parent: String, child: String, t: [f64; 3], r: Quaternion) -> FrameTransform {
    FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: parent,
        child_frame_id: child,
        translation: Some(Vector3 { x: t[0], y: t[1], z: t[2] }),
        rotation: Some(r),
    }
}

/// The chain `parent → <name>/base → <name>/link1 → <name>/link2 →
/// <name>/tool` of an arm at `q`, its base at `base_m` in `parent`.
pub fn arm_chain(
    name: &str,
    parent: &str,
    base_m: [f64; 3],
    g: &ArmGeometry,
    q: [f64; 2],
    unix_ns: u64,
) -> [FrameTransform; 4] {
    let stamp = timestamp(unix_ns);
    let none = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };
    [
        frame(stamp, parent.into(), format!("{name}/base"), base_m, none),
        frame(stamp, format!("{name}/base"), format!("{name}/link1"), [0.0; 3], about_minus_y(q[0])),
        frame(
            stamp,
            format!("{name}/link1"),
            format!("{name}/link2"),
            [g.l1_m, 0.0, 0.0],
            about_minus_y(q[1]),
        ),
        frame(stamp, format!("{name}/link2"), format!("{name}/tool"), [g.l2_m, 0.0, 0.0], none),
    ]
}

/// A Foxglove timestamp of a wall-clock instant (ns since 1970).
pub fn timestamp(unix_ns: u64) -> Timestamp {
    Timestamp::new((unix_ns / 1_000_000_000) as u32, (unix_ns % 1_000_000_000) as u32)
}

/// How serious an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// Information: a start, a profile switch, a completed end.
    Info,
    /// A safety event or a refused swap.
    Warning,
    /// A fault.
    Error,
}

/// Where a [`View`]'s messages go: Foxglove's WebSocket server (the live
/// tap) or an MCAP file (the export).
pub trait Sink {
    /// Writes one encoded message on `topic` at `unix_ns`; the first on a
    /// topic announces it with `schema` (protobuf, embedded) and `metadata`.
    fn write(
        &mut self,
        topic: &'static str,
        schema: &foxglove::Schema,
        metadata: &BTreeMap<String, String>,
        data: &[u8],
        unix_ns: u64,
    ) -> anyhow::Result<()>;

    /// Makes `topic` known before its first message (a live server
    /// advertises it, so a client subscribes before the run starts); an
    /// MCAP file adds a channel on its first message instead.
    fn announce(
        &mut self,
        _topic: &'static str,
        _schema: &foxglove::Schema,
        _metadata: &BTreeMap<String, String>,
    ) -> anyhow::Result<()> {
        Ok(())
    }
}

/// Writes every topic (module docs) to a [`Sink`].
pub struct View<S> {
    sink: S,
    geometry: PerRole<ArmGeometry>,
    controllers: Option<PerRole<String>>,
    /// Each topic's schema, made once.
    schemas: Vec<(&'static str, foxglove::Schema)>,
    buf: Vec<u8>,
}

impl<S> std::fmt::Debug for View<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("View").field("geometry", &self.geometry).finish_non_exhaustive()
    }
}

impl<S: Sink> View<S> {
    /// A view for arms of `geometry` writing to `sink`; `controllers` names
    /// each side's controller (the arm topics' metadata) when known.
    pub fn new(sink: S, geometry: PerRole<ArmGeometry>, controllers: Option<PerRole<String>>) -> Self {
        Self { sink, geometry, controllers, schemas: Vec::new(), buf: Vec::new() }
    }

    /// The arms' geometry.
    pub fn geometry(&self) -> &PerRole<ArmGeometry> {
        &self.geometry
    }

    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// The sink, to finish it.
    pub fn into_sink(self) -> S {
        self.sink
    }

    fn schema_of<T: Encode>(&mut self, topic: &'static str) -> anyhow::Result<usize> {
        Ok(match self.schemas.iter().position(|(t, _)| *t == topic) {
            Some(i) => i,
            None => {
                let schema =
                    T::get_schema().ok_or_else(|| anyhow::anyhow!("{topic}: a message without a schema"))?;
                self.schemas.push((topic, schema));
                self.schemas.len() - 1
            }
        })
    }

    fn metadata(&self, role: Option<Role>) -> BTreeMap<String, String> {
        match (role, &self.controllers) {
            (Some(r), Some(c)) => BTreeMap::from([("controller".to_string(), c[r].clone())]),
            _ => BTreeMap::new(),
        }
    }

    fn put<T: Encode>(
        &mut self,
        topic: &'static str,
        role: Option<Role>,
        msg: &T,
        unix_ns: u64,
    ) -> anyhow::Result<()> {
        let i = self.schema_of::<T>(topic)?;
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| anyhow::anyhow!("{topic}: encoding: {e}"))?;
        // The metadata matters on a topic's first message only (no
        // allocation when there is none).
        let metadata = self.metadata(role);
        self.sink.write(topic, &self.schemas[i].1, &metadata, &self.buf, unix_ns)
    }

    fn announce_one<T: Encode>(&mut self, topic: &'static str, role: Option<Role>) -> anyhow::Result<()> {
        let i = self.schema_of::<T>(topic)?;
        let metadata = self.metadata(role);
        self.sink.announce(topic, &self.schemas[i].1, &metadata)
    }

    /// Makes every topic of a live run known to the sink (all but the
    /// controllers', which are not on the wire).
    pub fn announce_live(&mut self) -> anyhow::Result<()> {
        for role in [Role::Master, Role::Slave] {
            self.announce_one::<ArmState>(topic::arm(role), Some(role))?;
        }
        for d in Direction::ALL {
            self.announce_one::<DelaySample>(topic::delay(d), None)?;
        }
        self.announce_one::<FrameTransforms>(topic::TF, None)?;
        self.announce_one::<Log>(topic::EVENTS, None)
    }

    /// A side's tick and its arm's transforms.
    pub fn arm(&mut self, role: Role, s: &ArmState, unix_ns: u64) -> anyhow::Result<()> {
        self.put(topic::arm(role), Some(role), s, unix_ns)?;
        let g = self.geometry[role];
        let transforms = arm_chain(role.name(), "world", g.base_m, &g, s.q, unix_ns).to_vec();
        self.put(topic::TF, None, &FrameTransforms { transforms }, unix_ns)
    }

    /// The remote arm at `q` as `role` has it (the other side's state, as
    /// delayed by the channel), drawn on `role`'s base at `unix_ns`, when it
    /// is usable there: `<role>/remote/base → link1 → link2 → tool`.
    pub fn remote(&mut self, role: Role, q: [f64; 2], unix_ns: u64) -> anyhow::Result<()> {
        let g = self.geometry[role];
        let name = format!("{}/remote", role.name());
        let transforms =
            arm_chain(&name, &format!("{}/base", role.name()), [0.0; 3], &g, q, unix_ns).to_vec();
        self.put(topic::TF, None, &FrameTransforms { transforms }, unix_ns)
    }

    /// A side's controller internals.
    pub fn controller(&mut self, role: Role, c: &ControllerState, unix_ns: u64) -> anyhow::Result<()> {
        self.put(topic::controller(role), Some(role), c, unix_ns)
    }

    /// A sample through the channel.
    pub fn delay(&mut self, d: Direction, s: &DelaySample, unix_ns: u64) -> anyhow::Result<()> {
        self.put(topic::delay(d), None, s, unix_ns)
    }

    /// An event from `source` (`master`, `slave`, `channel`, `m2s`, `s2m`, `run`).
    pub fn event(
        &mut self,
        source: &str,
        severity: Severity,
        message: String,
        unix_ns: u64,
    ) -> anyhow::Result<()> {
        use foxglove::messages::log::Level;
        let level = match severity {
            Severity::Info => Level::Info,
            Severity::Warning => Level::Warning,
            Severity::Error => Level::Error,
        };
        let log = Log {
            timestamp: Some(timestamp(unix_ns)),
            level: level as i32,
            message,
            name: source.to_string(),
            file: String::new(),
            line: 0,
        };
        self.put(topic::EVENTS, None, &log, unix_ns)
    }
}

/// An MCAP file as a [`Sink`] (the export).
pub struct McapSink<W: std::io::Write + std::io::Seek> {
    writer: mcap::Writer<W>,
    channels: Vec<(&'static str, u16, u32)>,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

impl<W: std::io::Write + std::io::Seek> std::fmt::Debug for McapSink<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapSink").field("messages", &self.messages).finish_non_exhaustive()
    }
}

impl<W: std::io::Write + std::io::Seek> McapSink<W> {
    /// An MCAP writer on `w`: zstd chunks as Foxglove writes them, at
    /// level 1 (a 60 s run's recording: 2.0 s at the default level, ZSTD_compressBlock a
    /// third of it; BENCHMARKS.md).
    pub fn new(w: W) -> anyhow::Result<Self> {
        let writer = mcap::WriteOptions::new()
            .profile("")
            .library(format!("teleop {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .create(w)?;
        Ok(Self { writer, channels: Vec::new(), messages: BTreeMap::new() })
    }

    /// Writes the summary and index sections.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.writer.finish()?;
        Ok(())
    }
}

impl<W: std::io::Write + std::io::Seek> Sink for McapSink<W> {
    fn write(
        &mut self,
        topic: &'static str,
        schema: &foxglove::Schema,
        metadata: &BTreeMap<String, String>,
        data: &[u8],
        unix_ns: u64,
    ) -> anyhow::Result<()> {
        let i = match self.channels.iter().position(|(t, _, _)| *t == topic) {
            Some(i) => i,
            None => {
                let schema_id = self.writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
                let id = self.writer.add_channel(schema_id, topic, "protobuf", metadata)?;
                self.channels.push((topic, id, 0));
                self.channels.len() - 1
            }
        };
        let (_, channel_id, seq) = &mut self.channels[i];
        let header = mcap::records::MessageHeader {
            channel_id: *channel_id,
            sequence: *seq,
            log_time: unix_ns,
            publish_time: unix_ns,
        };
        *seq = seq.wrapping_add(1);
        *self.messages.entry(topic.to_string()).or_insert(0) += 1;
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z).
        let u = [q.x, q.y, q.z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let t = cross(u, v);
        let t2 = cross(u, t);
        [0, 1, 2].map(|i| v[i] + 2.0 * q.w * t[i] + 2.0 * t2[i])
    }

    /// Composing the chain's transforms puts the tool where MODEL §1's
    /// kinematics say, in the arm's vertical plane.
    #[test]
    fn the_chain_composes_to_the_forward_kinematics() {
        let g = ArmGeometry::of(Role::Slave, &TwoLinkParams::default());
        for q in [[0.0, 0.0], [0.4, -0.9], [-1.2, 2.5], [std::f64::consts::FRAC_PI_2, 0.3]] {
            let chain = arm_chain("slave", "world", g.base_m, &g, q, 1);
            // Compose from the tool back to the world: p_parent = t + R p_child.
            let mut p = [0.0; 3];
            for f in chain.iter().rev() {
                let r = rotate(f.rotation.as_ref().expect("rotation"), p);
                let t = f.translation.as_ref().expect("translation");
                p = [t.x + r[0], t.y + r[1], t.z + r[2]];
            }
            let want = g.tool_in_base(q);
            for i in 0..3 {
                assert!((p[i] - (g.base_m[i] + want[i])).abs() < 1e-12, "q {q:?}: {p:?} against {want:?}");
            }
            // q1 = π/2 points link 1 straight up.
            if q[0] == std::f64::consts::FRAC_PI_2 {
                assert!(p[2] > 1.0, "{p:?}");
            }
        }
    }
}
