//! What crosses shared memory between the three processes: fixed-size
//! `#[repr(C)]` payloads (iceoryx2 `ZeroCopySend`), modules named by direction,
//! and the service names of one run instance.
//!
//! Every service name carries the instance, `teleop/<instance>/<service>`, and the
//! iceoryx2 configuration of an instance uses the prefix `teleop_<instance>_`
//! (the prefix is what separates `/dev/shm` files; the name alone does not).

use iceoryx2::prelude::*;

use teleop_common::safety::SideState;
use teleop_common::tick::Sample;
use teleop_common::vocab::{Direction, Process};

/// Joints on the wire (the shipped arm).
pub const N: usize = teleop_common::SHIPPED_JOINTS;

/// The layout version of every payload in this module, carried by every
/// Teleop service as the attribute [`WIRE_LAYOUT_KEY`]. It changes whenever a
/// payload's fields, order, types or meaning change (docs/WIRE.md records each
/// version); a reader of another version is refused with both versions named.
pub const WIRE_LAYOUT_VERSION: u32 = 1;

/// The service attribute that carries [`WIRE_LAYOUT_VERSION`] (decimal text).
pub const WIRE_LAYOUT_KEY: &str = "teleop.wire_layout";

/// The iceoryx2 node names of Teleop's own processes start with this; any other
/// node of an instance is a foreign one (a tap such as `teleop watch`'s, which
/// is named `tap.watch`, or a Python `teleop_tap`).
pub const NODE_PREFIX: &str = "teleop.";

/// The iceoryx2 type name of payload `T` (what a reader's type must be
/// called: `teleop::WireSample`, …).
#[allow(unsafe_code)]
pub fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` only returns the string the derive recorded; the
    // trait marks it unsafe because iceoryx2 trusts it for type checks, which
    // reading it does not touch.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The node name of a Teleop process part: `teleop.<what>`.
pub fn node_name(what: &str) -> String {
    format!("{NODE_PREFIX}{what}")
}

/// One side's state sample as it travels (MODEL §7 step 4), used in all four
/// data directions: master → channel, slave → channel, channel → slave, channel
/// → master.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("teleop::WireSample")]
pub struct WireSample {
    /// The sender's tick index `k`.
    pub seq: u64,
    /// The sender's tick time `t_k` as an absolute CLOCK_MONOTONIC time (ns):
    /// `epoch + k · period` (the epoch is 0 in virtual time).
    pub tick_mono_ns: u64,
    /// When the sender actually published it (ns, CLOCK_MONOTONIC).
    pub publish_ns: u64,
    /// When the channel released it (ns, CLOCK_MONOTONIC); 0 on the way in.
    pub release_ns: u64,
    /// The receiver's tick time from which it may be used (ns, MODEL §7 "Real
    /// time"): the first tick of the receiver's grid at or after the sender's
    /// tick plus the delay its direction gave it in whole ticks (virtual clock:
    /// the due tick times the period); 0 on the way in. The channel may hand it
    /// over up to its release lead earlier; the receiver holds it until then.
    /// The receiver's watchdog measures its age from this.
    pub due_ns: u64,
    /// The sender's state, a `SideState` code: 0 tracking, 1 link_lost,
    /// 2 faulted, 3 stopped.
    pub state: u32,
    /// [`WireSample::WITHHELD`] or 0.
    pub flags: u32,
    /// `q` (rad).
    pub q: [f64; N],
    /// `q'` (rad/s).
    pub qd: [f64; N],
    /// `q''` (rad/s²).
    pub qdd: [f64; N],
    /// `tau` (N m).
    pub tau: [f64; N],
}

impl WireSample {
    /// Virtual clock only: a `freeze` drill of the sender; the channel drops
    /// the sample (the sender hands it over only so that the clock goes on).
    pub const WITHHELD: u32 = 1;

    /// The tick sample with its absolute tick time and publish time.
    pub fn from_sample(s: &Sample<N>, tick_mono_ns: u64, publish_ns: u64) -> Self {
        Self {
            seq: s.seq,
            tick_mono_ns,
            publish_ns,
            release_ns: 0,
            due_ns: 0,
            state: s.state.code(),
            flags: 0,
            q: s.q,
            qd: s.qd,
            qdd: s.qdd,
            tau: s.tau,
        }
    }

    /// The tick sample (its stamp is its sequence number).
    pub fn sample(&self) -> Sample<N> {
        Sample {
            seq: self.seq,
            q: self.q,
            qd: self.qd,
            qdd: self.qdd,
            tau: self.tau,
            state: SideState::from_code(self.state),
        }
    }
}

/// Virtual clock only: the channel allows a side to run every tick up to `tick`
/// (all samples due by then are in place).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("teleop::Grant")]
pub struct Grant {
    /// The last tick the side may run.
    pub tick: u64,
}

/// Launcher → processes.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("teleop::Control")]
pub struct Control {
    /// [`Control::START`] or [`Control::STOP`].
    pub command: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// With START: tick 0 is due at this CLOCK_MONOTONIC time (ns).
    pub epoch_ns: u64,
}

impl Control {
    /// Start ticking at `epoch_ns`.
    pub const START: u32 = 1;
    /// Stop now.
    pub const STOP: u32 = 2;
}

/// Processes → launcher.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("teleop::Status")]
pub struct Status {
    /// [`process_code`] of the sender.
    pub process: u32,
    /// [`Status::READY`] (ports created, waiting for START), [`Status::DONE`]
    /// or [`Status::STOPPED`].
    pub state: u32,
    /// The sender's pid.
    pub pid: u64,
}

impl Status {
    /// Ports are up; waiting for the start command.
    pub const READY: u32 = 1;
    /// Ran to the end; its log is complete.
    pub const DONE: u32 = 2;
    /// Ended before its last tick (a stop request or a signal); its log is
    /// complete up to there.
    pub const STOPPED: u32 = 3;
}

/// Longest profile name carried by [`ProfileState`] (bytes; longer names are cut).
pub const PROFILE_NAME_LEN: usize = 48;

/// Channel → taps: the delay profile in force in each direction, published
/// when the channel starts and whenever a direction switches (a schedule entry
/// or a live swap); history 1, so a tap attaching late gets the current one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("teleop::ProfileState")]
pub struct ProfileState {
    /// Master → slave: the first sequence number under its profile.
    pub m2s_from_seq: u64,
    /// Slave → master: the first sequence number under its profile.
    pub s2m_from_seq: u64,
    /// Bytes of `m2s_name` in use.
    pub m2s_len: u32,
    /// Bytes of `s2m_name` in use.
    pub s2m_len: u32,
    /// Master → slave: the profile's name, UTF-8.
    pub m2s_name: [u8; PROFILE_NAME_LEN],
    /// Slave → master: the profile's name, UTF-8.
    pub s2m_name: [u8; PROFILE_NAME_LEN],
}

impl ProfileState {
    /// The state of both directions (names cut to [`PROFILE_NAME_LEN`] at a
    /// character boundary); copies only, no allocation.
    pub fn new(m2s: (u64, &str), s2m: (u64, &str)) -> Self {
        fn fit(name: &str) -> ([u8; PROFILE_NAME_LEN], u32) {
            let mut n = name.len().min(PROFILE_NAME_LEN);
            while !name.is_char_boundary(n) {
                n -= 1;
            }
            let mut buf = [0u8; PROFILE_NAME_LEN];
            buf[..n].copy_from_slice(&name.as_bytes()[..n]);
            (buf, n as u32)
        }
        let ((m2s_name, m2s_len), (s2m_name, s2m_len)) = (fit(m2s.1), fit(s2m.1));
        Self { m2s_from_seq: m2s.0, s2m_from_seq: s2m.0, m2s_len, s2m_len, m2s_name, s2m_name }
    }

    /// The profile in force in `direction` and its first sequence number.
    pub fn get(&self, direction: Direction) -> (u64, String) {
        let (seq, name, len) = match direction {
            Direction::MasterToSlave => (self.m2s_from_seq, &self.m2s_name, self.m2s_len),
            Direction::SlaveToMaster => (self.s2m_from_seq, &self.s2m_name, self.s2m_len),
        };
        (seq, String::from_utf8_lossy(&name[..(len as usize).min(PROFILE_NAME_LEN)]).into_owned())
    }
}

/// Longest profile name or path carried by [`ProfileRequest`] (bytes).
pub const PROFILE_PATH_LEN: usize = 1024;
/// Longest message carried by [`ProfileResponse`] (bytes).
pub const PROFILE_MESSAGE_LEN: usize = 2048;

/// `teleop profile set` → channel: replace a direction's delay profile.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("teleop::ProfileRequest")]
pub struct ProfileRequest {
    /// [`ProfileRequest::M2S`], [`ProfileRequest::S2M`] or both bits.
    pub directions: u32,
    /// Bytes of `path` in use.
    pub len: u32,
    /// A library name or an absolute file path, UTF-8.
    pub path: [u8; PROFILE_PATH_LEN],
}

impl ProfileRequest {
    /// Master → slave.
    pub const M2S: u32 = 1;
    /// Slave → master.
    pub const S2M: u32 = 2;

    /// A request, or `None` if `path` is too long.
    pub fn new(directions: u32, path: &str) -> Option<Self> {
        let bytes = path.as_bytes();
        (bytes.len() <= PROFILE_PATH_LEN).then(|| {
            let mut buf = [0u8; PROFILE_PATH_LEN];
            buf[..bytes.len()].copy_from_slice(bytes);
            Self { directions, len: bytes.len() as u32, path: buf }
        })
    }

    /// The directions the request names.
    pub fn directions(&self) -> impl Iterator<Item = Direction> + '_ {
        Direction::ALL.into_iter().filter(|d| self.directions & Self::bit(*d) != 0)
    }

    /// The bit of `direction` in [`ProfileRequest::directions`].
    pub fn bit(direction: Direction) -> u32 {
        match direction {
            Direction::MasterToSlave => Self::M2S,
            Direction::SlaveToMaster => Self::S2M,
        }
    }

    /// The name or path.
    pub fn path(&self) -> String {
        String::from_utf8_lossy(&self.path[..(self.len as usize).min(PROFILE_PATH_LEN)]).into_owned()
    }
}

/// Channel → `teleop profile set`: accepted, or the validation error.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("teleop::ProfileResponse")]
pub struct ProfileResponse {
    /// 1 if the profile is in force from the next sample, 0 if refused.
    pub accepted: u32,
    /// Bytes of `message` in use.
    pub len: u32,
    /// What happened, UTF-8 (the validation error when refused).
    pub message: [u8; PROFILE_MESSAGE_LEN],
}

impl ProfileResponse {
    /// A response (the message is cut to fit).
    pub fn new(accepted: bool, message: &str) -> Self {
        let bytes = message.as_bytes();
        let n = bytes.len().min(PROFILE_MESSAGE_LEN);
        let mut buf = [0u8; PROFILE_MESSAGE_LEN];
        buf[..n].copy_from_slice(&bytes[..n]);
        Self { accepted: u32::from(accepted), len: n as u32, message: buf }
    }

    /// The message.
    pub fn message(&self) -> String {
        String::from_utf8_lossy(&self.message[..(self.len as usize).min(PROFILE_MESSAGE_LEN)]).into_owned()
    }
}

/// The code a process carries in [`Status::process`].
pub fn process_code(p: Process) -> u32 {
    match p {
        Process::Master => 1,
        Process::Slave => 2,
        Process::Channel => 3,
    }
}

/// The bridge's code in [`Status::process`] (a run across two hosts; the
/// bridge is no [`Process`]: it carries the samples, it runs no loop of MODEL §7).
pub const BRIDGE_CODE: u32 = 4;

/// The code of a plant Teleop launched for `role`'s side (`[<side>.plant]
/// launch`) in [`Status::process`]: 5 for the master's, 6 for the slave's.
pub fn plant_code(role: teleop_common::control::Role) -> u32 {
    match role {
        teleop_common::control::Role::Master => 5,
        teleop_common::control::Role::Slave => 6,
    }
}

/// The inverse of [`plant_code`].
pub fn plant_from_code(code: u32) -> Option<teleop_common::control::Role> {
    [teleop_common::control::Role::Master, teleop_common::control::Role::Slave]
        .into_iter()
        .find(|r| plant_code(*r) == code)
}

/// The inverse of [`process_code`].
pub fn process_from_code(code: u32) -> Option<Process> {
    Process::ALL.into_iter().find(|p| process_code(*p) == code)
}

/// The longest instance name (the iceoryx2 prefix and file names stay short).
pub const MAX_INSTANCE_LEN: usize = 32;

/// Checks an instance name: 1 to 32 ASCII letters, digits, `-` or `_`,
/// beginning with a letter or digit (a leading `-` would read as a flag).
pub fn check_instance(name: &str) -> Result<(), String> {
    if name.is_empty()
        || name.len() > MAX_INSTANCE_LEN
        || !name.starts_with(|c: char| c.is_ascii_alphanumeric())
        || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(format!(
            "--instance {name:?}: allowed: 1 to {MAX_INSTANCE_LEN} ASCII letters, digits, '-' or '_', beginning with a letter or digit"
        ));
    }
    Ok(())
}

/// The iceoryx2 file prefix of an instance.
pub fn instance_prefix(instance: &str) -> String {
    format!("teleop_{instance}_")
}

/// A side's torque to its outside plant (issue 27, MODEL §7 step 5): hold
/// `tau` over tick `seq`'s period. Published once a tick, after the limits.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("teleop::PlantTorque")]
pub struct PlantTorque {
    /// The tick `k` whose period the torque is held over.
    pub seq: u64,
    /// `t_k` as an absolute CLOCK_MONOTONIC time (ns): `epoch + k · period`
    /// (the epoch is 0 in virtual time).
    pub tick_mono_ns: u64,
    /// The period (ns): how long the torque is held.
    pub period_ns: u64,
    /// `tau_k` (N m), already clamped to `±max_torque_nm`.
    pub tau: [f64; N],
}

/// An outside plant's state (issue 27, MODEL §7 step 1): where the arm is at
/// `t_seq`. The plant publishes `seq = 0` (its initial state) when it starts
/// and `seq = k + 1` after holding tick `k`'s torque for a period.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("teleop::PlantState")]
pub struct PlantState {
    /// The tick `k` whose start this is the state at.
    pub seq: u64,
    /// When the plant published it (ns, CLOCK_MONOTONIC).
    pub publish_ns: u64,
    /// `q(t_k)` (rad).
    pub q: [f64; N],
    /// `q'(t_k)` (rad/s).
    pub qd: [f64; N],
    /// `q''(t_k)` with tick `k-1`'s torque (rad/s², 0 at `k = 0`).
    pub qdd: [f64; N],
    /// The measured outside torque `F_ext(t_k)` (N m).
    pub f_ext: [f64; N],
}

/// Service names of one instance.
pub mod services {
    /// `teleop/<instance>/<leaf>`.
    pub fn name(instance: &str, leaf: &str) -> String {
        format!("teleop/{instance}/{leaf}")
    }
    /// Master's samples into the channel.
    pub const MASTER_TO_CHANNEL: &str = "master_to_channel";
    /// Slave's samples into the channel.
    pub const SLAVE_TO_CHANNEL: &str = "slave_to_channel";
    /// Delayed master samples out to the slave.
    pub const CHANNEL_TO_SLAVE: &str = "channel_to_slave";
    /// Delayed slave samples out to the master.
    pub const CHANNEL_TO_MASTER: &str = "channel_to_master";
    /// Virtual clock: grants to the master.
    pub const GRANT_TO_MASTER: &str = "grant_to_master";
    /// Virtual clock: grants to the slave.
    pub const GRANT_TO_SLAVE: &str = "grant_to_slave";
    /// Event: a side published (wakes the channel); across two hosts, the
    /// bridge published a sample from the other host.
    pub const CHANNEL_WAKE: &str = "channel_wake";
    /// Event: across two hosts, this host's side published (wakes the
    /// bridge's sending thread, not the channel, which does not hold the
    /// outgoing direction).
    pub const BRIDGE_WAKE: &str = "bridge_wake";
    /// Event: the channel released or granted to the master (virtual clock).
    pub const MASTER_WAKE: &str = "master_wake";
    /// Event: the channel released or granted to the slave (virtual clock).
    pub const SLAVE_WAKE: &str = "slave_wake";
    /// Launcher → processes.
    pub const CONTROL: &str = "control";
    /// Processes → launcher.
    pub const STATUS: &str = "status";
    /// Request-response: `teleop profile set` → channel.
    pub const PROFILE: &str = "profile";
    /// Channel → taps: the profile in force per direction.
    pub const PROFILES: &str = "profiles";
    /// Master → its outside plant: the torque of each tick.
    pub const MASTER_PLANT_TORQUE: &str = "master_plant_torque";
    /// The master's outside plant → master: its state at each tick.
    pub const MASTER_PLANT_STATE: &str = "master_plant_state";
    /// Slave → its outside plant: the torque of each tick.
    pub const SLAVE_PLANT_TORQUE: &str = "slave_plant_torque";
    /// The slave's outside plant → slave: its state at each tick.
    pub const SLAVE_PLANT_STATE: &str = "slave_plant_state";
    /// Event: a side published a torque (wakes its plant).
    pub const MASTER_PLANT_WAKE: &str = "master_plant_wake";
    /// Event: the master's plant published a state (wakes the master).
    pub const MASTER_PLANT_READY: &str = "master_plant_ready";
    /// Event: the slave published a torque (wakes its plant).
    pub const SLAVE_PLANT_WAKE: &str = "slave_plant_wake";
    /// Event: the slave's plant published a state (wakes the slave).
    pub const SLAVE_PLANT_READY: &str = "slave_plant_ready";

    /// The plant services of `role`'s side: (torque, state, wake, ready).
    pub fn plant(
        role: teleop_common::control::Role,
    ) -> (&'static str, &'static str, &'static str, &'static str) {
        match role {
            teleop_common::control::Role::Master => {
                (MASTER_PLANT_TORQUE, MASTER_PLANT_STATE, MASTER_PLANT_WAKE, MASTER_PLANT_READY)
            }
            teleop_common::control::Role::Slave => {
                (SLAVE_PLANT_TORQUE, SLAVE_PLANT_STATE, SLAVE_PLANT_WAKE, SLAVE_PLANT_READY)
            }
        }
    }

    /// The iceoryx2 messaging pattern of a service.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Pattern {
        /// Publish-subscribe, with its payload's type name.
        PublishSubscribe(&'static str),
        /// Event (no payload).
        Event,
        /// Request-response, with the request's and the response's type names.
        RequestResponse(&'static str, &'static str),
    }

    /// Every service of an instance, with its pattern (docs/WIRE.md lists the same).
    pub const ALL: [(&str, Pattern); 22] = [
        (MASTER_TO_CHANNEL, Pattern::PublishSubscribe("teleop::WireSample")),
        (SLAVE_TO_CHANNEL, Pattern::PublishSubscribe("teleop::WireSample")),
        (CHANNEL_TO_SLAVE, Pattern::PublishSubscribe("teleop::WireSample")),
        (CHANNEL_TO_MASTER, Pattern::PublishSubscribe("teleop::WireSample")),
        (GRANT_TO_MASTER, Pattern::PublishSubscribe("teleop::Grant")),
        (GRANT_TO_SLAVE, Pattern::PublishSubscribe("teleop::Grant")),
        (CONTROL, Pattern::PublishSubscribe("teleop::Control")),
        (STATUS, Pattern::PublishSubscribe("teleop::Status")),
        (PROFILES, Pattern::PublishSubscribe("teleop::ProfileState")),
        (CHANNEL_WAKE, Pattern::Event),
        (BRIDGE_WAKE, Pattern::Event),
        (MASTER_WAKE, Pattern::Event),
        (SLAVE_WAKE, Pattern::Event),
        (PROFILE, Pattern::RequestResponse("teleop::ProfileRequest", "teleop::ProfileResponse")),
        (MASTER_PLANT_TORQUE, Pattern::PublishSubscribe("teleop::PlantTorque")),
        (MASTER_PLANT_STATE, Pattern::PublishSubscribe("teleop::PlantState")),
        (SLAVE_PLANT_TORQUE, Pattern::PublishSubscribe("teleop::PlantTorque")),
        (SLAVE_PLANT_STATE, Pattern::PublishSubscribe("teleop::PlantState")),
        (MASTER_PLANT_WAKE, Pattern::Event),
        (MASTER_PLANT_READY, Pattern::Event),
        (SLAVE_PLANT_WAKE, Pattern::Event),
        (SLAVE_PLANT_READY, Pattern::Event),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_sample_roundtrips_the_tick_sample() {
        let s = Sample::<N> {
            seq: 7,
            q: [1.0, 2.0],
            qd: [3.0, 4.0],
            qdd: [5.0, 6.0],
            tau: [7.0, 8.0],
            state: SideState::LinkLost,
        };
        let w = WireSample::from_sample(&s, 123, 456);
        assert_eq!(w.sample(), s);
        assert_eq!(w.tick_mono_ns, 123);
        assert_eq!(w.publish_ns, 456);
    }

    #[test]
    fn instance_names_are_checked() {
        assert!(check_instance("run-1_a").is_ok());
        for bad in ["", "a/b", "sp ace", &"x".repeat(33), "-x", "_y"] {
            let e = check_instance(bad).expect_err(bad);
            assert!(e.contains("--instance"), "{e}");
        }
    }
}
