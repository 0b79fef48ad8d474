//! The safety layer of a side (MODEL §7a): the communication watchdog, the
//! side's state, the torque rate limit and the events a run reports.
//!
//! Every tick a side asks its [`Watchdog`] how old its freshest remote sample is
//! relative to when that sample was *due* (its send time plus the delay the
//! channel gave it). Past `link_timeout_ms` the link is lost and the side leaves
//! tracking for its role's safe state (a [`SafeState`]: the slave brakes where it
//! is, the master lets go of the operator's hand). Fresh samples for
//! `resume_after_ms` bring it back, bumplessly: while the side is not simply
//! tracking, its torque moves at most `max_torque_rate_nm_per_s`. A non-finite
//! quantity faults the side for good. Nothing here allocates.
//!
//! Times are nanoseconds in the side's own timebase: tick `k` is at `k · period`.
//! The simulator and the virtual clock feed the same numbers, so the watchdog
//! runs bit-identically in `teleop sim` and `teleop run --clock virtual`.

use bincode::{Decode, Encode};
use serde::{Deserialize, Serialize};

use crate::plant::Joints;

/// What a side is doing, carried in every published sample.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Encode, Decode, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SideState {
    /// Following the remote side (the paper's control law).
    #[default]
    Tracking = 0,
    /// The link is lost: the side is in its safe state and may resume.
    LinkLost = 1,
    /// A non-finite quantity was seen: safe state for the rest of the run.
    Faulted = 2,
    /// The process is ending (this is its last sample).
    Stopped = 3,
}

impl SideState {
    /// All four, in wire-code order.
    pub const ALL: [Self; 4] = [Self::Tracking, Self::LinkLost, Self::Faulted, Self::Stopped];

    /// `"tracking"`, `"link_lost"`, `"faulted"` or `"stopped"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tracking => "tracking",
            Self::LinkLost => "link_lost",
            Self::Faulted => "faulted",
            Self::Stopped => "stopped",
        }
    }

    /// The wire code (the `#[repr(u32)]` discriminant).
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The state of a wire code; an unknown code reads as `Faulted` (a sample
    /// whose state cannot be understood is not one to follow).
    pub fn from_code(code: u32) -> Self {
        Self::ALL.into_iter().find(|s| s.code() == code).unwrap_or(Self::Faulted)
    }

    /// True if the sender's samples can be followed: it is tracking, or holding
    /// in its safe state (its position is real). A faulted or stopped sender's
    /// samples are not commands.
    pub fn followable(self) -> bool {
        matches!(self, Self::Tracking | Self::LinkLost)
    }
}

/// What a side does in a tick: the wire's [`SideState`] plus `resuming`, the
/// bumpless return from the safe state to tracking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Encode, Decode, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The control law, unrestricted.
    #[default]
    Tracking,
    /// The control law, its torque rate-limited until it meets the demand.
    Resuming,
    /// The role's safe state, rate-limited; resumes on fresh samples.
    LinkLost,
    /// The role's safe state for the rest of the run.
    Faulted,
}

impl Mode {
    /// `"tracking"`, `"resuming"`, `"link_lost"` or `"faulted"` (the `state`
    /// column of `master.csv`/`slave.csv`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Tracking => "tracking",
            Self::Resuming => "resuming",
            Self::LinkLost => "link_lost",
            Self::Faulted => "faulted",
        }
    }

    /// The state its samples carry (resuming is tracking to the peer).
    pub fn wire_state(self) -> SideState {
        match self {
            Self::Tracking | Self::Resuming => SideState::Tracking,
            Self::LinkLost => SideState::LinkLost,
            Self::Faulted => SideState::Faulted,
        }
    }

    /// True in the safe state (link lost or faulted).
    pub fn is_safe(self) -> bool {
        matches!(self, Self::LinkLost | Self::Faulted)
    }
}

/// Why a side declared its link lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossCause {
    /// No fresh sample for `link_timeout_ms`.
    Timeout,
    /// The peer's samples say it is faulted or stopped.
    PeerNotFollowable,
    /// The side itself missed its deadlines for longer than `link_timeout_ms`
    /// (its process was frozen): the drive fell back to the safe state.
    OwnStall,
    /// The process was restarted and has no fresh sample yet.
    Restarted,
}

/// Which quantity was not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Encode, Decode, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// The side's own state `q`, `q'` or `q''`.
    State,
    /// The remote sample.
    RemoteSample,
    /// The controller's torque.
    Torque,
}

impl Quantity {
    /// In words.
    pub fn name(self) -> &'static str {
        match self {
            Self::State => "state (q, q', q'')",
            Self::RemoteSample => "remote sample",
            Self::Torque => "control torque",
        }
    }
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub enum EventKind {
    /// The link was declared lost.
    LinkLost {
        /// Why.
        cause: LossCause,
        /// The age of the freshest sample past its due time at the declaration
        /// (ns): the detection latency.
        latency_ns: u64,
    },
    /// Back to tracking after fresh samples for `resume_after_ms`.
    Resumed {
        /// How long the side was in its safe state (ns).
        safe_for_ns: u64,
    },
    /// A non-finite quantity was caught before it was applied or published.
    NonFinite {
        /// Which.
        quantity: Quantity,
    },
    /// A joint's torque reached the limit (the first tick of a run of clamped
    /// ticks).
    TorqueLimited {
        /// The joint (0-based).
        joint: u8,
        /// What the controller asked for (N m).
        demanded_nm: f64,
    },
    /// The side entered `faulted` and stays there.
    Faulted,
    /// The process was restarted and rejoined at this tick.
    Restarted {
        /// Restarts of this side so far (1 for the first).
        count: u32,
    },
    /// The outside plant's state for this tick had not come (real time,
    /// issue 27): the side acts on the newest it has (the first tick of a run
    /// of late ticks; format 10).
    PlantLate {
        /// How many ticks older than `t_k` the newest state is.
        behind_ticks: u64,
    },
    /// The outside plant gave no state for `link_timeout_ms`: the side left
    /// tracking for its safe state, as on a lost link (format 10).
    PlantLost {
        /// The newest state's age past its tick at the declaration (ns).
        latency_ns: u64,
    },
}

impl EventKind {
    /// The `kind` of `summary.json`'s event list.
    pub fn name(&self) -> &'static str {
        match self {
            Self::LinkLost { .. } => "link_lost",
            Self::Resumed { .. } => "resumed",
            Self::NonFinite { .. } => "non_finite",
            Self::TorqueLimited { .. } => "torque_limited",
            Self::Faulted => "faulted",
            Self::Restarted { .. } => "restarted",
            Self::PlantLate { .. } => "plant_late",
            Self::PlantLost { .. } => "plant_lost",
        }
    }

    /// The `detail` of `summary.json`'s event list.
    pub fn detail(&self) -> String {
        match self {
            Self::LinkLost { cause: LossCause::Timeout, latency_ns } => {
                format!(
                    "no fresh remote sample: the freshest was {:.1} ms past its due time",
                    *latency_ns as f64 / 1e6
                )
            }
            Self::LinkLost { cause: LossCause::PeerNotFollowable, .. } => {
                "the peer's samples say it is faulted or stopped".into()
            }
            Self::LinkLost { cause: LossCause::OwnStall, latency_ns } => format!(
                "this side missed its deadlines for more than {:.1} ms (its process stalled)",
                *latency_ns as f64 / 1e6
            ),
            Self::LinkLost { cause: LossCause::Restarted, .. } => {
                "restarted without a fresh remote sample".into()
            }
            Self::Resumed { safe_for_ns } => {
                format!("tracking again after {:.1} ms in the safe state", *safe_for_ns as f64 / 1e6)
            }
            Self::NonFinite { quantity } => {
                format!("non-finite {}: not applied, not published", quantity.name())
            }
            Self::TorqueLimited { joint, demanded_nm } => {
                format!("joint {} asked for {demanded_nm:.3} N m; clamped", joint + 1)
            }
            Self::Faulted => "safe state for the rest of the run".into(),
            Self::Restarted { count } => {
                format!("process restarted (restart {count}); arm state from its last sample")
            }
            Self::PlantLate { behind_ticks } => format!(
                "the outside plant's state for this tick had not come: acting on its newest, {behind_ticks} tick(s) old"
            ),
            Self::PlantLost { latency_ns } => format!(
                "no state from the outside plant: the newest was {:.1} ms past its tick",
                *latency_ns as f64 / 1e6
            ),
        }
    }
}

/// One safety event of one side.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub struct SafetyEvent {
    /// The tick at which it happened.
    pub k: u64,
    /// What happened.
    pub kind: EventKind,
}

/// The events of one tick (at most [`Events::CAPACITY`]; a tick can lose its
/// link and its plant, catch a non-finite value and fault, and clamp, but not
/// more).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Events {
    items: [Option<SafetyEvent>; Events::CAPACITY],
}

impl Events {
    /// Room for this many events a tick.
    pub const CAPACITY: usize = 6;

    /// Adds an event (a seventh one in a tick is dropped; none can occur).
    #[inline]
    pub fn push(&mut self, e: SafetyEvent) {
        if let Some(slot) = self.items.iter_mut().find(|s| s.is_none()) {
            *slot = Some(e);
        }
    }

    /// The events in order.
    pub fn iter(&self) -> impl Iterator<Item = &SafetyEvent> {
        self.items.iter().flatten()
    }

    /// True if the tick had none.
    pub fn is_empty(&self) -> bool {
        self.items[0].is_none()
    }
}

/// The limits of `[safety]` in the units a tick uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// `max_torque_nm` (N m per joint).
    pub max_torque_nm: f64,
    /// `link_timeout_ms` (ns).
    pub link_timeout_ns: u64,
    /// `resume_after_ms` (ns).
    pub resume_after_ns: u64,
    /// `max_torque_rate_nm_per_s · dt`: the largest torque change a tick while
    /// not simply tracking (N m).
    pub max_torque_step_nm: f64,
}

impl SafetyLimits {
    /// No watchdog and no limits (a side built outside a scenario).
    pub const NONE: Self = Self {
        max_torque_nm: f64::INFINITY,
        link_timeout_ns: u64::MAX,
        resume_after_ns: 0,
        max_torque_step_nm: f64::INFINITY,
    };
}

/// Moves `from` towards `target` by at most `max_step` per joint (N m); a
/// joint within one step lands on the target exactly.
#[inline]
pub fn rate_limited<const N: usize>(from: &Joints<N>, target: &Joints<N>, max_step: f64) -> Joints<N> {
    Joints::<N>::from_fn(|j, _| {
        let d = target[j] - from[j];
        if d.abs() <= max_step { target[j] } else { from[j] + max_step.copysign(d) }
    })
}

/// What a role does when it must not track: the torque it wants (before the
/// rate limit and the torque limit). The master and slave crates implement it.
pub trait SafeState<const N: usize> {
    /// The safe torque at `q`, `q'` for a side that entered its safe state at
    /// `hold_q`, with `gravity` the arm's gravity torque at `q` (N m).
    fn safe_torque(
        &self,
        hold_q: &Joints<N>,
        q: &Joints<N>,
        qd: &Joints<N>,
        gravity: &Joints<N>,
    ) -> Joints<N>;
}

/// A change of the link's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkChange {
    /// Declared lost.
    Lost {
        /// Why.
        cause: LossCause,
        /// The freshest sample's age past its due time (ns).
        latency_ns: u64,
    },
    /// Fresh for `resume_after_ns`: back.
    Resumed,
}

/// The communication watchdog of one side (MODEL §7a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    timeout_ns: u64,
    resume_after_ns: u64,
    /// When the first remote sample is due at the latest (ns): before it MODEL
    /// §2's initial history stands in and nothing is lost.
    first_due_ns: u64,
    lost: bool,
    /// Since when every tick has seen a fresh, followable sample (while lost).
    fresh_since_ns: Option<u64>,
}

impl Watchdog {
    /// A watchdog whose first sample is due by `first_due_ns`.
    pub fn new(limits: &SafetyLimits, first_due_ns: u64) -> Self {
        Self {
            timeout_ns: limits.link_timeout_ns,
            resume_after_ns: limits.resume_after_ns,
            first_due_ns,
            lost: false,
            fresh_since_ns: None,
        }
    }

    /// True while the link is lost.
    pub fn lost(&self) -> bool {
        self.lost
    }

    /// Declares the link lost from outside (a stall, a restart): fresh samples
    /// must then stand for `resume_after_ms` before the side tracks again.
    pub fn force_lost(&mut self) {
        self.lost = true;
        self.fresh_since_ns = None;
    }

    /// One tick at `now_ns`: the freshest remote sample is due at `due_ns`
    /// (`None`: none arrived yet) and comes from a sender in `peer` state.
    #[inline]
    pub fn observe(&mut self, now_ns: u64, due_ns: Option<u64>, peer: SideState) -> Option<LinkChange> {
        let age_ns = now_ns.saturating_sub(due_ns.unwrap_or(self.first_due_ns));
        let timely = age_ns <= self.timeout_ns;
        let followable = due_ns.is_none() || peer.followable();
        if !self.lost {
            if !followable {
                self.force_lost();
                return Some(LinkChange::Lost { cause: LossCause::PeerNotFollowable, latency_ns: age_ns });
            }
            if !timely {
                self.force_lost();
                return Some(LinkChange::Lost { cause: LossCause::Timeout, latency_ns: age_ns });
            }
            return None;
        }
        // Lost: resume only after samples that arrived (not the initial
        // history) stayed fresh and followable for resume_after_ns.
        if due_ns.is_some() && timely && followable {
            let since = *self.fresh_since_ns.get_or_insert(now_ns);
            if now_ns - since >= self.resume_after_ns {
                self.lost = false;
                self.fresh_since_ns = None;
                return Some(LinkChange::Resumed);
            }
        } else {
            self.fresh_since_ns = None;
        }
        None
    }
}

/// What a side's watch decided at a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchVerdict {
    /// Nothing changed.
    Steady,
    /// The link or the plant was declared lost (its event is pushed).
    Lost,
    /// Both the link and the plant are good again for `resume_after_ms`.
    Back,
}

/// The two watchdogs of a side (MODEL §7a, issue 27): its link's (the remote
/// sample, due at its send time plus the delay) and its plant's (the state
/// of tick `k`, due at `t_k`). The side is safe while either is lost and
/// resumes when both are good again. A built-in or lockstep plant's state is
/// never behind, so its watchdog never fires.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideWatch {
    link: Watchdog,
    plant: Watchdog,
    /// True while the plant's state is behind (a run of late ticks).
    plant_late: bool,
}

impl SideWatch {
    /// The watch of a side whose first remote sample is due by `first_due_ns`
    /// and whose plant's state is due every tick from tick 0.
    pub fn new(limits: &SafetyLimits, first_due_ns: u64) -> Self {
        Self { link: Watchdog::new(limits, first_due_ns), plant: Watchdog::new(limits, 0), plant_late: false }
    }

    /// Declares the link lost from outside (a stall, a restart).
    pub fn force_lost(&mut self) {
        self.link.force_lost();
    }

    /// Tick `k` at `now_ns`: the freshest remote sample is due at `due_ns`
    /// from a sender in `peer` state, and the plant's newest state is
    /// `plant_behind_ticks` ticks (of `period_ns`) older than `t_k`. Pushes
    /// the events of what it declares.
    #[inline]
    pub fn observe(
        &mut self,
        k: u64,
        (now_ns, period_ns): (u64, u64),
        (due_ns, peer): (Option<u64>, SideState),
        plant_behind_ticks: u64,
        events: &mut Events,
    ) -> WatchVerdict {
        let late = plant_behind_ticks > 0;
        if late && !self.plant_late {
            events.push(SafetyEvent { k, kind: EventKind::PlantLate { behind_ticks: plant_behind_ticks } });
        }
        self.plant_late = late;
        let plant_due_ns = now_ns.saturating_sub(plant_behind_ticks.saturating_mul(period_ns));
        let link = self.link.observe(now_ns, due_ns, peer);
        let plant = self.plant.observe(now_ns, Some(plant_due_ns), SideState::Tracking);
        let mut verdict = WatchVerdict::Steady;
        if let Some(LinkChange::Lost { cause, latency_ns }) = link {
            events.push(SafetyEvent { k, kind: EventKind::LinkLost { cause, latency_ns } });
            verdict = WatchVerdict::Lost;
        }
        if let Some(LinkChange::Lost { latency_ns, .. }) = plant {
            events.push(SafetyEvent { k, kind: EventKind::PlantLost { latency_ns } });
            verdict = WatchVerdict::Lost;
        }
        let resumed = link == Some(LinkChange::Resumed) || plant == Some(LinkChange::Resumed);
        if resumed && !self.link.lost() && !self.plant.lost() {
            verdict = WatchVerdict::Back;
        }
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn limits() -> SafetyLimits {
        SafetyLimits { link_timeout_ns: 50 * MS, resume_after_ns: 100 * MS, ..SafetyLimits::NONE }
    }

    #[test]
    fn the_initial_delay_is_not_a_loss() {
        let mut w = Watchdog::new(&limits(), 600 * MS);
        for k in 0..650 {
            assert_eq!(w.observe(k * MS, None, SideState::Tracking), None, "tick {k}");
        }
        assert_eq!(
            w.observe(651 * MS, None, SideState::Tracking),
            Some(LinkChange::Lost { cause: LossCause::Timeout, latency_ns: 51 * MS })
        );
    }

    #[test]
    fn a_blackout_is_detected_one_tick_past_the_timeout_and_resumes_after_fresh_samples() {
        let mut w = Watchdog::new(&limits(), 0);
        // Samples due every ms up to 100 ms, then nothing.
        let mut lost_at = None;
        for k in 0..200u64 {
            let due = k.min(100) * MS;
            if let Some(LinkChange::Lost { latency_ns, .. }) =
                w.observe(k * MS, Some(due), SideState::Tracking)
            {
                lost_at = Some((k, latency_ns));
            }
        }
        assert_eq!(lost_at, Some((151, 51 * MS)));
        // Fresh again from 200 ms: back at 300 ms, not before.
        let mut resumed = None;
        for k in 200..400u64 {
            if w.observe(k * MS, Some(k * MS), SideState::Tracking) == Some(LinkChange::Resumed) {
                resumed = Some(k);
            }
        }
        assert_eq!(resumed, Some(300));
    }

    #[test]
    fn a_backlog_released_late_does_not_count_as_fresh() {
        let mut w = Watchdog::new(&limits(), 0);
        w.force_lost();
        // Samples 400 ms past due keep arriving: never fresh.
        for k in 500..1000u64 {
            assert_eq!(w.observe(k * MS, Some((k - 400) * MS), SideState::Tracking), None);
        }
        assert!(w.lost());
    }

    #[test]
    fn a_faulted_peer_is_not_followed() {
        let mut w = Watchdog::new(&limits(), 0);
        assert!(matches!(
            w.observe(MS, Some(MS), SideState::Faulted),
            Some(LinkChange::Lost { cause: LossCause::PeerNotFollowable, .. })
        ));
        for k in 2..500u64 {
            assert_eq!(w.observe(k * MS, Some(k * MS), SideState::Stopped), None);
        }
    }

    #[test]
    fn a_silent_plant_is_late_then_lost_and_both_watchdogs_must_be_good_to_resume() {
        let mut w = SideWatch::new(&limits(), 0);
        let mut events = Events::default();
        let mut seen = Vec::new();
        let mut verdicts = Vec::new();
        // The link stays fresh; the plant's states stop at tick 100 and come
        // back at tick 300.
        for k in 0..600u64 {
            let behind = if (100..300).contains(&k) { k - 99 } else { 0 };
            let v = w.observe(k, (k * MS, MS), (Some(k * MS), SideState::Tracking), behind, &mut events);
            seen.extend(core::mem::take(&mut events).iter().map(|e| (e.k, e.kind.name())));
            if v != WatchVerdict::Steady {
                verdicts.push((k, v));
            }
        }
        assert_eq!(seen, [(100, "plant_late"), (150, "plant_lost")]);
        // Lost at 150 (51 ms past its tick); fresh states from 300: the plant's
        // watchdog resumes at 400.
        assert_eq!(verdicts, [(150, WatchVerdict::Lost), (400, WatchVerdict::Back)]);
    }

    #[test]
    fn a_plant_on_time_never_changes_the_link_verdicts() {
        let (mut w, mut d) = (SideWatch::new(&limits(), 0), Watchdog::new(&limits(), 0));
        let mut events = Events::default();
        for k in 0..400u64 {
            let due = k.min(100) * MS;
            let v = w.observe(k, (k * MS, MS), (Some(due), SideState::Tracking), 0, &mut events);
            let expected = match d.observe(k * MS, Some(due), SideState::Tracking) {
                Some(LinkChange::Lost { .. }) => WatchVerdict::Lost,
                Some(LinkChange::Resumed) => WatchVerdict::Back,
                None => WatchVerdict::Steady,
            };
            assert_eq!(v, expected, "tick {k}");
        }
    }

    #[test]
    fn the_rate_limit_bounds_every_joint() {
        let from = Joints::<2>::new(0.0, 5.0);
        let to = Joints::<2>::new(10.0, 4.9);
        let r = rate_limited(&from, &to, 0.5);
        assert_eq!(r, Joints::<2>::new(0.5, 4.9));
    }

    #[test]
    fn states_roundtrip_their_codes() {
        for s in SideState::ALL {
            assert_eq!(SideState::from_code(s.code()), s);
        }
        assert_eq!(SideState::from_code(77), SideState::Faulted);
    }
}
