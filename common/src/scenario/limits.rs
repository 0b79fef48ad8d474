//! The physical range of every number a scenario or profile holds. Each bound is
//! far beyond what the shipped 1.5 kg, 1.8 m arm or any teleoperation network
//! meets, and close enough to catch a unit slip (ms for s, g for kg) or a
//! typing error before it becomes a run that allocates gigabytes, never ends,
//! or integrates to NaN. A refusal states the range.

/// Longest run (s): 24 h, the longest soak anyone schedules; at 10 kHz that is
/// 8.6e8 ticks, whose outputs the disk check then weighs.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Slowest tick rate (Hz): a control loop below 1 Hz is no control loop.
pub const MIN_RATE_HZ: f64 = 1.0;
/// Fastest tick rate (Hz), in `sim` as in `run`: 10 kHz is the fastest servo
/// loop of the systems Teleop is compared with (ros2_control, dVRK run 1-3 kHz).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// The longest spin before a deadline (µs): `[realtime] spin_us`, `--spin-us`.
pub const MAX_SPIN_US: u64 = 10_000;
/// The longest release lead (µs): `[realtime] release_lead_us`,
/// `--release-lead-us`. A receiver holds what arrives early until its due
/// tick, in a fixed number of slots: the lead is also at most
/// [`MAX_RELEASE_LEAD_PERIODS`] periods.
pub const MAX_RELEASE_LEAD_US: u64 = 20_000;
/// The longest release lead in periods (see [`MAX_RELEASE_LEAD_US`]).
pub const MAX_RELEASE_LEAD_PERIODS: u64 = 32;
/// The release lead when none is set, in periods: one and a half, so that the
/// channel's releases fall between the sides' ticks (it wakes alone, not with
/// both loops) and a channel up to 1.5 periods late still delivers on time
/// (BENCHMARKS.md "Exact real time"); at most [`MAX_RELEASE_LEAD_US`].
pub const DEFAULT_RELEASE_LEAD_PERIODS: f64 = 1.5;
/// Longest delay of a direction (s): 60 s, beyond any terrestrial or LEO link
/// (a geostationary hop is 0.25 s); the channel's queues hold that much.
pub const MAX_DELAY_S: f64 = 60.0;
/// Heaviest link (kg): a tonne, an industrial arm's whole payload class.
pub const MAX_MASS_KG: f64 = 1e3;
/// Longest link (m): a kilometre is no arm; any real link is below 10 m.
pub const MAX_LENGTH_M: f64 = 1e3;
/// Strongest gravity (m/s²): ten times the Earth's.
pub const MAX_GRAVITY_M_S2: f64 = 100.0;
/// Largest torque, torque amplitude or friction (N m): what the torque limit
/// allows at most (`MAX_TORQUE_LIMIT_NM`).
pub const MAX_TORQUE_NM: f64 = 1e4;
/// Largest viscous friction or damping (N m s/rad).
pub const MAX_DAMPING_NMS_PER_RAD: f64 = 1e4;
/// Stiffest wall or brake (N m/rad).
pub const MAX_STIFFNESS_NM_PER_RAD: f64 = 1e6;
/// Largest angle (rad): two turns either way.
pub const MAX_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Fastest initial joint speed (rad/s): about 950 rpm.
pub const MAX_SPEED_RAD_S: f64 = 100.0;
/// Largest disturbance gain `tau_d` scale (dimensionless, MODEL §1).
pub const MAX_DISTURBANCE_GAIN: f64 = 1e3;
/// Largest controller gain (surface `a1`, `a2`, `mu`, the PD gains, the
/// adaptive gains, the fuzzy weights).
pub const MAX_GAIN: f64 = 1e6;
/// Largest frequency of a scripted push (Hz).
pub const MAX_FREQUENCY_HZ: f64 = 1e3;
/// Most RK4 sub-steps a tick.
pub const MAX_SUBSTEPS: u32 = 1000;
/// Latest time of a scripted event (s): the longest run.
pub const MAX_TIME_S: f64 = MAX_DURATION_S;
