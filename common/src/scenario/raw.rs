//! The scenario file as written: serde structs that accept exactly the documented
//! keys (`deny_unknown_fields`) and nothing about validity. [`super::validate`]
//! turns them into the typed [`super::Scenario`].
//!
//! Every key is optional; a missing one takes the paper's value (MODEL §8).

use serde::Deserialize;

/// A per-joint quantity: one number for every joint, or one number a joint.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value on every joint.
    All(f64),
    /// One value a joint.
    Each(Vec<f64>),
}

/// The top level.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: Option<String>,
    pub duration_s: Option<f64>,
    pub rate_hz: Option<f64>,
    pub substeps: Option<u32>,
    #[serde(default)]
    pub network: RawNetwork,
    #[serde(default)]
    pub master: RawMaster,
    #[serde(default)]
    pub slave: RawSlave,
    #[serde(default)]
    pub channel: RawChannel,
    #[serde(default)]
    pub realtime: RawRealtime,
    #[serde(default)]
    pub safety: RawSafety,
    #[serde(default)]
    pub faults: Vec<RawFault>,
}

/// `[safety]`: limits, guards, the watchdog and the fault policy.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    pub max_torque_nm: Option<f64>,
    pub link_timeout_ms: Option<f64>,
    pub resume_after_ms: Option<f64>,
    pub max_torque_rate_nm_per_s: Option<f64>,
    pub brake_kp_nm_per_rad: Option<f64>,
    pub brake_kd_nm_s_per_rad: Option<f64>,
    pub on_fault: Option<String>,
    pub max_restarts: Option<i64>,
}

/// `[[faults]]`: a drill.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFault {
    pub at_s: f64,
    pub kind: String,
    pub duration_s: Option<f64>,
    pub target: String,
}

/// `[realtime]`: the runtime's real-time setup (the same as the command-line flags).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRealtime {
    pub rt_priority: Option<i64>,
    /// One CPU for every process, or `[master, slave, channel]`.
    pub cpu: Option<Vec<i64>>,
    pub mlock: Option<bool>,
    pub spin_us: Option<i64>,
    pub stagger: Option<bool>,
    pub release_lead_us: Option<i64>,
    /// A PM QoS bound in µs, or "off".
    pub cpu_dma_latency: Option<RawDmaLatency>,
}

/// `cpu_dma_latency = 0` or `cpu_dma_latency = "off"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum RawDmaLatency {
    Us(i64),
    Word(String),
}

/// `[channel]`: the timeline of profile switches.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawChannel {
    #[serde(default)]
    pub schedule: Vec<RawSwitch>,
}

/// `[[channel.schedule]]`: from `at_s` on, these profiles.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSwitch {
    pub at_s: f64,
    pub m2s: Option<String>,
    pub s2m: Option<String>,
}

/// `[network]`: the constant delays of MODEL §2.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNetwork {
    pub tm_s: Option<f64>,
    pub ts_s: Option<f64>,
    /// Delay profile master → slave: a library name or a path (replaces `tm_s`).
    pub m2s: Option<String>,
    /// Delay profile slave → master (replaces `ts_s`).
    pub s2m: Option<String>,
}

/// `[master]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMaster {
    pub initial_q_rad: Option<PerJoint>,
    pub initial_qd_rad_s: Option<PerJoint>,
    #[serde(default)]
    pub arm: RawArm,
    #[serde(default)]
    pub controller: RawController,
    pub human: Option<RawHuman>,
    pub plant: Option<RawPlant>,
}

/// `[slave]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSlave {
    pub initial_q_rad: Option<PerJoint>,
    pub initial_qd_rad_s: Option<PerJoint>,
    #[serde(default)]
    pub arm: RawArm,
    #[serde(default)]
    pub controller: RawController,
    pub environment: Option<RawEnvironment>,
    pub plant: Option<RawPlant>,
}

/// `[<side>.arm]`: the planar 2-link arm (MODEL §1).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawArm {
    pub m1_kg: Option<f64>,
    pub m2_kg: Option<f64>,
    pub l1_m: Option<f64>,
    pub l2_m: Option<f64>,
    pub g0_m_s2: Option<f64>,
    pub viscous_nms_per_rad: Option<PerJoint>,
    pub coulomb_nm: Option<PerJoint>,
    pub disturbance_gain: Option<f64>,
}

/// `[<side>.controller]`: the kind and the gains of every kind (MODEL §3-§6).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub kind: Option<String>,
    #[serde(default)]
    pub surface: RawSurface,
    #[serde(default)]
    pub adaptive: RawAdaptive,
    #[serde(default)]
    pub pd: RawPd,
    #[serde(default)]
    pub pdd: RawPdd,
    #[serde(default)]
    pub dff: RawDff,
}

/// `[<side>.controller.surface]` (MODEL §3).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSurface {
    pub a1: Option<f64>,
    pub a2: Option<f64>,
    pub g1: Option<f64>,
    pub g2: Option<f64>,
    pub mu: Option<f64>,
}

/// `[<side>.controller.adaptive]` (MODEL §4-§5).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAdaptive {
    pub k1: Option<PerJoint>,
    pub k2: Option<PerJoint>,
    pub rho: Option<f64>,
    pub xi: Option<f64>,
    pub lambda: Option<PerJoint>,
    /// One array of 5 rule weights per joint (the columns of `theta(0)`).
    pub theta0: Option<Vec<Vec<f64>>>,
}

/// `[<side>.controller.pd]` (P+d, MODEL §6).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPd {
    pub l: Option<PerJoint>,
    pub n: Option<PerJoint>,
}

/// `[<side>.controller.pdd]` (PD+d, MODEL §6).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPdd {
    pub z: Option<PerJoint>,
    pub v: Option<PerJoint>,
    pub i: Option<PerJoint>,
}

/// `[<side>.controller.dff]` (DFF, MODEL §6): `b` on the master, `d`, `f` on the slave.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDff {
    pub b: Option<PerJoint>,
    pub d: Option<PerJoint>,
    pub f: Option<PerJoint>,
}

/// `[master.human]`: the operator's torque.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawHuman {
    // Braces, not a unit variant: serde lets a unit variant of an internally
    // tagged enum take any keys, and `deny_unknown_fields` must hold here too.
    None {},
    Paper {
        amplitude_nm: Option<f64>,
        duration_s: Option<f64>,
    },
    Constant {
        torque_nm: PerJoint,
    },
    Step {
        at_s: f64,
        before_nm: PerJoint,
        after_nm: PerJoint,
    },
    Sinusoid {
        amplitude_nm: PerJoint,
        frequency_hz: f64,
        phase_rad: Option<f64>,
        offset_nm: Option<PerJoint>,
    },
    Csv {
        path: String,
    },
}

/// `[slave.environment]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawEnvironment {
    // Braces: see `RawHuman::None`.
    Free {},
    Wall {
        /// 1-based joint index.
        joint: i64,
        position_rad: f64,
        stiffness_nm_per_rad: f64,
        damping_nms_per_rad: Option<f64>,
    },
}

/// `[<side>.plant]`: what the side's loop drives (issue 27).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawPlant {
    // Braces: see `RawHuman::None`.
    BuiltIn {},
    External { wait_ms: Option<f64>, launch: Option<String> },
}
