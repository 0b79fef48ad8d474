//! Scenarios: the TOML file format (MODEL §8 is the default) and its validation.
//!
//! A scenario is parsed into raw serde structs that refuse unknown keys, then
//! validated into [`Scenario`], which cannot hold an invalid value. Every error
//! names the field path (`master.controller.surface.g1`), the value and what is
//! allowed, and all of a file's invalid fields are reported at once.
//!
//! The shipped default is `scenarios/paper.toml`, compiled in as [`PAPER_TOML`].

pub mod diagnose;
pub mod limits;
mod overrides;
mod raw;
mod validate;

pub use overrides::Overrides;

use std::fmt;
use std::path::Path;

use crate::control::{
    AdaptiveFuzzyGains, AdaptiveFuzzySmc, Controller, ControllerKind, Dff, PPlusD, PdPlusD, Role,
    SlidingSurface, SurfaceParams,
};
use crate::forces::{Environment, ExternalTorque, HumanTorque};
use crate::network::Profile;
use crate::plant::{ArmState, Joints, ModelPlant, Plant, TwoLinkArm, TwoLinkParams};
use crate::safety::{SafeState, SafetyLimits};
use crate::sim::Simulation;
use crate::tick::{Side, Timing};
use crate::vocab::{Direction, Process};

/// The paper's scenario (MODEL §8), exactly as shipped in `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// Joints of the scenario format's arm (the shipped planar 2-link arm).
pub const N: usize = crate::SHIPPED_JOINTS;

/// A side of the shipped arm driving the built-in plant: the scenario's arm
/// under the outside load `L`.
pub type ModelSide<L, R> = Side<TwoLinkArm, ModelPlant<TwoLinkArm, L, N>, R, N>;

/// One invalid field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the field, e.g. `master.controller.surface.g1`.
    pub path: String,
    /// The value found, as written.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: allowed: {}", self.path, self.value, self.allowed)
    }
}

impl std::error::Error for FieldError {}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not TOML, has an unknown key, or a value of the wrong type.
    #[error("scenario {origin}: at {path}: {message}")]
    Syntax {
        /// The file (or `<built-in paper>`).
        origin: String,
        /// Dotted path of the offending key (`.` for the top level).
        path: String,
        /// The parser's message.
        message: String,
    },
    /// Some values are out of their allowed range.
    #[error("scenario {origin}: {} invalid field(s):\n  {}", errors.len(), errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid {
        /// The file (or `<built-in paper>`).
        origin: String,
        /// Every invalid field.
        errors: Vec<FieldError>,
    },
}

/// The network: MODEL §2's constant delays, or a delay profile per direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// `T_m`, master to slave (s), used when there is no `m2s` profile.
    pub tm_s: f64,
    /// `T_s`, slave to master (s), used when there is no `s2m` profile.
    pub ts_s: f64,
    /// Delay profile master → slave, replacing `tm_s`.
    pub m2s: Option<Profile>,
    /// Delay profile slave → master, replacing `ts_s`.
    pub s2m: Option<Profile>,
}

impl Network {
    /// The profile in force in `direction` at the start: its profile, or the
    /// constant `tm_s` (`ts_s`).
    pub fn profile(&self, direction: Direction) -> Profile {
        match direction {
            Direction::MasterToSlave => {
                self.m2s.clone().unwrap_or_else(|| Profile::constant("constant", self.tm_s))
            }
            Direction::SlaveToMaster => {
                self.s2m.clone().unwrap_or_else(|| Profile::constant("constant", self.ts_s))
            }
        }
    }

    /// The scheduled switches of `direction`: `(at_s, profile)`.
    pub fn direction_schedule(schedule: &[Switch], direction: Direction) -> Vec<(f64, Profile)> {
        schedule
            .iter()
            .filter_map(|s| {
                match direction {
                    Direction::MasterToSlave => s.m2s.clone(),
                    Direction::SlaveToMaster => s.s2m.clone(),
                }
                .map(|p| (s.at_s, p))
            })
            .collect()
    }
}

/// The runtime's real-time setup (`[realtime]`, or `--rt-priority`, `--cpu`,
/// `--mlock`, `--spin-us`, `--stagger`, `--cpu-dma-latency`); every part is optional and falls back gracefully.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Realtime {
    /// SCHED_FIFO priority (1-99) for every loop.
    pub rt_priority: Option<i32>,
    /// CPUs for `[master, slave, channel]` (one entry: all three).
    pub cpu: Vec<usize>,
    /// `mlockall`.
    pub mlock: bool,
    /// Spin window before each deadline (µs).
    pub spin_us: u64,
    /// The slave ticks half a period after the master instead of at the same
    /// instants (see `runtime::side`).
    pub stagger: bool,
    /// How early the channel hands a sample over before its due tick (µs;
    /// MODEL §7 "Real time"): the receiver takes it from that tick on, never
    /// before, so the lead only absorbs the channel's own wake-up latency.
    /// 0 releases at the due instant (the receiver then races the release).
    /// `None`: [`default_release_lead_us`] at the run's rate.
    pub release_lead_us: Option<u64>,
    /// The PM QoS bound each process holds on `/dev/cpu_dma_latency` (µs):
    /// `Some(0)` (the default, as cyclictest) keeps idle CPUs out of sleep
    /// states a wake-up would have to leave; `None` leaves power management
    /// alone.
    pub cpu_dma_latency_us: Option<u32>,
}

impl Default for Realtime {
    fn default() -> Self {
        Self {
            rt_priority: None,
            cpu: Vec::new(),
            mlock: false,
            spin_us: 0,
            stagger: false,
            release_lead_us: None,
            cpu_dma_latency_us: Some(0),
        }
    }
}

impl Realtime {
    /// The CPU of `process`, if any: the one CPU given, or the process's entry
    /// of `[master, slave, channel]`.
    pub fn cpu_of(&self, process: Process) -> Option<usize> {
        cpu_of(&self.cpu, process)
    }
}

/// The release lead when none is set (µs): [`limits::DEFAULT_RELEASE_LEAD_PERIODS`]
/// periods at `rate_hz`, at most [`limits::MAX_RELEASE_LEAD_US`] (1.5 ms at
/// 1 kHz, 375 µs at 4 kHz).
pub fn default_release_lead_us(rate_hz: f64) -> u64 {
    ((limits::DEFAULT_RELEASE_LEAD_PERIODS * 1e6 / rate_hz).round() as u64).min(limits::MAX_RELEASE_LEAD_US)
}

/// The longest release lead allowed at `rate_hz` (µs): [`limits::MAX_RELEASE_LEAD_US`],
/// and at most [`limits::MAX_RELEASE_LEAD_PERIODS`] periods.
pub fn max_release_lead_us(rate_hz: f64) -> u64 {
    let periods = (limits::MAX_RELEASE_LEAD_PERIODS as f64 * 1e6 / rate_hz).floor() as u64;
    limits::MAX_RELEASE_LEAD_US.min(periods)
}

/// Why `lead_us` is not a release lead at `rate_hz` (what is allowed), if it is not.
pub fn release_lead_error(lead_us: i64, rate_hz: f64) -> Option<String> {
    let max = max_release_lead_us(rate_hz);
    (!(0..=max as i64).contains(&lead_us)).then(|| {
        format!(
            "a release lead from 0 to {max} µs (at most {} µs, and {} periods at {rate_hz} Hz)",
            limits::MAX_RELEASE_LEAD_US,
            limits::MAX_RELEASE_LEAD_PERIODS
        )
    })
}

/// The CPU of `process` in a `--cpu`/`cpu` list: its one entry for all three, or
/// the process's place in `[master, slave, channel]`.
pub fn cpu_of(cpus: &[usize], process: Process) -> Option<usize> {
    let index = match process {
        Process::Master => 0,
        Process::Slave => 1,
        Process::Channel => 2,
    };
    match cpus.len() {
        0 => None,
        1 => Some(cpus[0]),
        _ => cpus.get(index).copied(),
    }
}

/// A scheduled profile switch (`[[channel.schedule]]`): samples sent at or after
/// `at_s` follow the new profile(s); samples already in flight keep their
/// release times.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    /// When (s, the senders' tick time).
    pub at_s: f64,
    /// The new master → slave profile, if it changes.
    pub m2s: Option<Profile>,
    /// The new slave → master profile, if it changes.
    pub s2m: Option<Profile>,
}

/// Every controller's gains for one side; the kind in force picks which are used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSpec {
    /// The kind the scenario selects (the command line may override it).
    pub kind: ControllerKind,
    /// Surface parameters for NFTSM/NTSM/FTSM.
    pub surface: SurfaceParams,
    /// Adaptive fuzzy gains for NFTSM/NTSM/FTSM.
    pub adaptive: AdaptiveFuzzyGains<N>,
    /// P+d gains.
    pub pd: PPlusD<N>,
    /// PD+d gains.
    pub pdd: PdPlusD<N>,
    /// DFF gains `(b, d, f)`.
    pub dff: [Joints<N>; 3],
}

impl ControllerSpec {
    /// The controller of `kind` for the side `role`.
    pub fn build(&self, kind: ControllerKind, role: Role) -> Controller<N> {
        match kind {
            ControllerKind::Nftsm | ControllerKind::Ntsm | ControllerKind::Ftsm => {
                let surface_kind = kind.surface().unwrap_or(crate::control::SurfaceKind::Nftsm);
                Controller::Smc(AdaptiveFuzzySmc::new(
                    SlidingSurface::new(surface_kind, self.surface),
                    self.adaptive,
                ))
            }
            ControllerKind::PPlusD => Controller::PPlusD(self.pd),
            ControllerKind::PdPlusD => Controller::PdPlusD(self.pdd),
            ControllerKind::Dff => {
                let [b, d, f] = self.dff;
                Controller::Dff(Dff { role, b, d, f })
            }
        }
    }
}

/// One side of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct SideSpec {
    /// Master or slave.
    pub role: Role,
    /// The arm's parameters.
    pub arm: TwoLinkParams,
    /// The state at `t = 0`.
    pub initial: ArmState<N>,
    /// The controller.
    pub controller: ControllerSpec,
    /// What the side's loop drives (`[<side>.plant]`).
    pub plant: PlantSpec,
}

/// `[<side>.plant]`: the plant a side drives (issue 27, MODEL §7 steps 1 and 5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantSpec {
    /// The scenario's arm under the role's outside load, in the side's process.
    BuiltIn,
    /// An outside plant over iceoryx2 (docs/WIRE.md's plant services): the
    /// mirror `teleop process plant`, a Python plant, a simulator or a device.
    External {
        /// Virtual clock: how long the side waits for each state before the
        /// run fails naming the plant (ms).
        wait_ms: f64,
        /// Who starts the plant (`launch`): the user (`None`), or Teleop.
        launch: Option<PlantLaunch>,
    },
}

/// `[<side>.plant] launch`: an outside plant Teleop starts with the run and
/// supervises as one of its parts (MODEL §7a: restarted under `on_fault =
/// "hold"`, rejoining where the side last saw its arm).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantLaunch {
    /// `"mirror"`: `teleop plant --model two-link`, the built-in arm as an
    /// outside process.
    Mirror,
}

impl PlantSpec {
    /// The plant Teleop starts for this side, if it starts one.
    pub fn launched(&self) -> Option<PlantLaunch> {
        match self {
            Self::BuiltIn => None,
            Self::External { launch, .. } => *launch,
        }
    }
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// A short name for tables and file names.
    pub name: String,
    /// Run length (s). Paper: 6.
    pub duration_s: f64,
    /// Rate and integration (MODEL §7).
    pub timing: Timing,
    /// The delays.
    pub network: Network,
    /// Profile switches over the run, in time order.
    pub schedule: Vec<Switch>,
    /// The runtime's real-time setup.
    pub realtime: Realtime,
    /// The master side.
    pub master: SideSpec,
    /// The slave side.
    pub slave: SideSpec,
    /// The operator's scripted push on the master (`[master.human]`).
    pub human: HumanTorque<N>,
    /// What the slave touches (`[slave.environment]`).
    pub environment: Environment,
    /// Limits, guards, the watchdog and the fault policy (`[safety]`).
    pub safety: Safety,
    /// Drills injected from inside (`[[faults]]`).
    pub faults: FaultPlan,
}

/// The largest `max_torque_nm` a scenario may set (N m): far above what the
/// shipped 1.5 kg arm can use, low enough to catch a unit error.
pub const MAX_TORQUE_LIMIT_NM: f64 = 1e4;

/// What the launcher does when a process dies or ends early (`[safety]
/// on_fault`, `--on-fault`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnFault {
    /// Keep the survivors in their safe states and restart the dead process (at
    /// most `max_restarts` times); the run goes on to its end.
    #[default]
    Hold,
    /// Stop all three and exit 1.
    Stop,
}

impl OnFault {
    /// `"hold"` or `"stop"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Stop => "stop",
        }
    }
}

impl std::str::FromStr for OnFault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hold" => Ok(Self::Hold),
            "stop" => Ok(Self::Stop),
            other => Err(format!("{other:?}: allowed: hold, stop")),
        }
    }
}

/// Limits, guards, the watchdog and the fault policy of a run (`[safety]`,
/// MODEL §7a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    /// The largest torque a controller may apply to a joint (N m); the applied
    /// torque is clamped to `±max_torque_nm` and the ticks at the limit are
    /// counted. Default 100: every controller of the paper's scenario stays
    /// below it (FTSM highest, about 65 N m), so the paper's results stand.
    pub max_torque_nm: f64,
    /// A side whose freshest remote sample is this far past its due time has
    /// lost its link (ms). Default 50.
    pub link_timeout_ms: f64,
    /// Fresh samples for this long bring a side back to tracking (ms). Default 100.
    pub resume_after_ms: f64,
    /// Outside plain tracking (safe state, resuming) the torque changes at most
    /// this fast per joint (N m/s). Default 1000 (1 N m a tick at 1 kHz).
    pub max_torque_rate_nm_per_s: f64,
    /// The slave's brake stiffness about the held position (N m/rad). Default 100.
    pub brake_kp_nm_per_rad: f64,
    /// The slave's brake damping (N m s/rad). Default 20.
    pub brake_kd_nm_s_per_rad: f64,
    /// What the launcher does when a process dies. Default hold.
    pub on_fault: OnFault,
    /// Restarts per process under `hold` (then the run stops). Default 3.
    pub max_restarts: u32,
}

impl Default for Safety {
    fn default() -> Self {
        Self {
            max_torque_nm: 100.0,
            link_timeout_ms: 50.0,
            resume_after_ms: 100.0,
            max_torque_rate_nm_per_s: 1000.0,
            brake_kp_nm_per_rad: 100.0,
            brake_kd_nm_s_per_rad: 20.0,
            on_fault: OnFault::Hold,
            max_restarts: 3,
        }
    }
}

impl Safety {
    /// The limits in a tick's units at `timing`'s rate.
    pub fn limits(&self, timing: &Timing) -> SafetyLimits {
        SafetyLimits {
            max_torque_nm: self.max_torque_nm,
            link_timeout_ns: (self.link_timeout_ms * 1e6).round() as u64,
            resume_after_ns: (self.resume_after_ms * 1e6).round() as u64,
            max_torque_step_nm: self.max_torque_rate_nm_per_s * timing.dt_s(),
        }
    }
}

/// What a `[[faults]]` entry injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// Samples sent in one or both directions during the window are dropped.
    Blackout(Option<Direction>),
    /// The process stops publishing (a side) or releasing (the channel) during
    /// the window.
    Freeze(Process),
    /// A non-finite value in the side's state at `at_s`.
    NonFinite(Role),
}

/// One `[[faults]]` entry: a drill injected from inside the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// When it starts (s).
    pub at_s: f64,
    /// How long it lasts (s; 0 for a non-finite value).
    pub duration_s: f64,
    /// What it does.
    pub kind: FaultKind,
}

impl FaultSpec {
    fn covers(&self, t_s: f64) -> bool {
        t_s >= self.at_s && t_s < self.at_s + self.duration_s
    }
}

/// The drills of a run, asked tick by tick (a few comparisons; no allocation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// The entries, in file order.
    pub faults: Vec<FaultSpec>,
}

impl FaultPlan {
    /// True if a sample sent at `t_s` in `direction` is blacked out.
    #[inline]
    pub fn blackout(&self, direction: Direction, t_s: f64) -> bool {
        self.faults.iter().any(|f| {
            matches!(f.kind, FaultKind::Blackout(d) if d.is_none_or(|d| d == direction)) && f.covers(t_s)
        })
    }

    /// True if `process` is frozen at `t_s`.
    #[inline]
    pub fn frozen(&self, process: Process, t_s: f64) -> bool {
        self.faults.iter().any(|f| f.kind == FaultKind::Freeze(process) && f.covers(t_s))
    }

    /// True if a non-finite value is injected into `role`'s state before tick
    /// `k` at `rate_hz` (at tick `round(at_s · rate)`).
    #[inline]
    pub fn non_finite(&self, role: Role, k: u64, rate_hz: f64) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == FaultKind::NonFinite(role) && (f.at_s * rate_hz).round() as u64 == k)
    }

    /// The longest freeze of the channel (s): its queues need room for it.
    pub fn longest_channel_freeze_s(&self) -> f64 {
        self.faults
            .iter()
            .filter(|f| f.kind == FaultKind::Freeze(Process::Channel))
            .map(|f| f.duration_s)
            .fold(0.0, f64::max)
    }
}

impl Scenario {
    /// The paper's scenario (MODEL §8).
    pub fn paper() -> Self {
        // The shipped file is validated by a test; failing here is a build defect.
        #[allow(clippy::expect_used)]
        Self::from_toml_str(PAPER_TOML, "<built-in paper>", Path::new("."))
            .expect("scenarios/paper.toml is valid")
    }

    /// Reads and validates a scenario file; relative paths inside it (CSV tables)
    /// are resolved against the file's directory.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Io { path: path.display().to_string(), source })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_str(&text, &path.display().to_string(), dir)
    }

    /// Parses and validates scenario text. `origin` names it in errors; `base_dir`
    /// resolves relative paths.
    pub fn from_toml_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, ScenarioError> {
        let de = toml::Deserializer::parse(text).map_err(|e| ScenarioError::Syntax {
            origin: origin.into(),
            path: ".".into(),
            message: e.to_string(),
        })?;
        let raw: raw::RawScenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let (path, message) =
                diagnose::explain(text, &e.path().to_string(), e.inner().to_string().trim());
            ScenarioError::Syntax { origin: origin.into(), path, message }
        })?;
        validate::validate(raw, base_dir)
            .map_err(|errors| ScenarioError::Invalid { origin: origin.into(), errors })
    }

    /// Number of ticks, `round(duration * rate)`.
    pub fn ticks(&self) -> u64 {
        (self.duration_s * self.timing.rate_hz).round() as u64
    }

    /// The same scenario with both sides switched to `kind`.
    pub fn with_controller(mut self, kind: ControllerKind) -> Self {
        self.master.controller.kind = kind;
        self.slave.controller.kind = kind;
        self
    }

    /// The specification of the side `role`.
    pub fn side_spec(&self, role: Role) -> &SideSpec {
        match role {
            Role::Master => &self.master,
            Role::Slave => &self.slave,
        }
    }

    /// The side `role` at tick 0, with the controller kind the scenario selects
    /// and `load` as its outside world (the role crates give the operator to the
    /// master and the environment to the slave), driving the built-in plant:
    /// the scenario's arm under that load.
    pub fn side_with<L: ExternalTorque<N>, R: SafeState<N>>(
        &self,
        role: Role,
        load: L,
        safe: R,
    ) -> ModelSide<L, R> {
        let me = self.side_spec(role);
        let plant = ModelPlant::new(TwoLinkArm::new(me.arm), load, self.timing, me.initial);
        self.side_with_plant(role, plant, safe)
    }

    /// The side `role` at tick 0 driving `plant` (which starts where the
    /// scenario's `initial` puts it), with the scenario's controller, limits
    /// and the controller's model of the arm.
    pub fn side_with_plant<P: Plant<N>, R: SafeState<N>>(
        &self,
        role: Role,
        plant: P,
        safe: R,
    ) -> Side<TwoLinkArm, P, R, N> {
        let (me, other) = match role {
            Role::Master => (&self.master, &self.slave),
            Role::Slave => (&self.slave, &self.master),
        };
        Side::new(
            role,
            TwoLinkArm::new(me.arm),
            me.controller.build(me.controller.kind, role),
            plant,
            safe,
            self.timing,
            other.initial.q,
        )
        .with_safety(self.safety.limits(&self.timing), self.first_due_ns(Direction::to_receiver(role)))
    }

    /// When the first sample of `direction` is due at the latest (ns after tick
    /// 0): the longest delay of the profile in force at `t = 0`. Before it, MODEL
    /// §2's initial history stands in and the watchdog waits.
    pub fn first_due_ns(&self, direction: Direction) -> u64 {
        let at_start = Network::direction_schedule(&self.schedule, direction)
            .into_iter()
            .rev()
            .find(|(at, _)| *at <= 0.0)
            .map(|(_, p)| p)
            .unwrap_or_else(|| self.network.profile(direction));
        (at_start.max_delay_s() * 1e9).ceil() as u64
    }

    /// Both sides joined by the scenario's network and its schedule, at tick 0.
    pub fn simulation_of<PM: Plant<N>, RM: SafeState<N>, PS: Plant<N>, RS: SafeState<N>>(
        &self,
        master: Side<TwoLinkArm, PM, RM, N>,
        slave: Side<TwoLinkArm, PS, RS, N>,
    ) -> Simulation<TwoLinkArm, PM, RM, PS, RS, N> {
        let mut sim = Simulation::with_profiles(
            master,
            slave,
            self.network.profile(Direction::MasterToSlave),
            self.network.profile(Direction::SlaveToMaster),
        );
        sim.schedule(&self.schedule);
        sim.inject(self.faults.clone());
        sim
    }
}

/// Why a scenario could not be loaded with command-line overrides.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file is unreadable or invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An override is out of range.
    #[error(transparent)]
    Override(#[from] FieldError),
    /// `--profile` names a profile that is missing or invalid.
    #[error("--profile {arg}: {error}")]
    Profile {
        /// What `--profile` said.
        arg: String,
        /// Why the profile was refused (it names the file). Not a `source`:
        /// the message already holds it, and a chain would print it twice.
        error: crate::network::ProfileError,
    },
}

impl Scenario {
    /// The scenario stretched to `duration_s` for a soak: the human's push repeats
    /// with the scenario's own duration as its period.
    pub fn for_soak(mut self, duration_s: f64) -> Self {
        self.human = HumanTorque::Periodic { inner: Box::new(self.human.clone()), period_s: self.duration_s };
        self.duration_s = duration_s;
        self
    }

    /// The same scenario with `profile` (a library name or a file) on both
    /// directions.
    pub fn with_profile(mut self, profile: &str) -> Result<Self, LoadError> {
        let p = Profile::load(profile).map_err(|error| LoadError::Profile { arg: profile.into(), error })?;
        self.network.m2s = Some(p.clone());
        self.network.s2m = Some(p);
        Ok(self)
    }
}

/// A number as a refusal quotes it: as written for everyday magnitudes,
/// in exponent form beyond them (`1e308`, not 309 digits).
pub fn short_number(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// The longest `link_timeout_ms` (ms).
pub const MAX_LINK_TIMEOUT_MS: f64 = 60_000.0;

/// Checks a link timeout: at least two tick periods at `rate_hz` (a single late
/// tick is not a lost link) and at most [`MAX_LINK_TIMEOUT_MS`].
pub fn check_link_timeout(path: &str, ms: f64, rate_hz: f64) -> Result<f64, FieldError> {
    let min_ms = 2e3 / rate_hz;
    if ms.is_finite() && ms >= min_ms && ms <= MAX_LINK_TIMEOUT_MS {
        Ok(ms)
    } else {
        Err(FieldError {
            path: path.into(),
            value: short_number(ms),
            allowed: format!(
                "a timeout from two tick periods ({min_ms} ms at {rate_hz} Hz) to {MAX_LINK_TIMEOUT_MS} ms"
            ),
        })
    }
}

/// Checks a delay given outside a file (`--tm`, `--ts`): finite, from 0 to
/// [`limits::MAX_DELAY_S`] seconds.
pub fn check_delay(name: &str, value_s: f64) -> Result<f64, FieldError> {
    if value_s.is_finite() && (0.0..=limits::MAX_DELAY_S).contains(&value_s) {
        Ok(value_s)
    } else {
        Err(FieldError {
            path: name.into(),
            value: short_number(value_s),
            allowed: format!("a delay from 0 to {} s", limits::MAX_DELAY_S),
        })
    }
}
