//! Raw scenario → typed [`Scenario`], collecting every invalid field.

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{SMatrix, SVector};

use super::limits as L;
use super::raw::{
    PerJoint, RawAdaptive, RawArm, RawController, RawEnvironment, RawFault, RawHuman, RawPlant, RawSafety,
    RawScenario,
};
use super::{
    ControllerSpec, FaultKind, FaultPlan, FaultSpec, FieldError, MAX_TORQUE_LIMIT_NM, N, Network, OnFault,
    PlantLaunch, PlantSpec, Realtime, Safety, Scenario, SideSpec, Switch,
};
use crate::control::fuzzy::paper_theta0;
use crate::control::{AdaptiveFuzzyGains, ControllerKind, PPlusD, PdPlusD, RULES, Role, SurfaceParams};
use crate::forces::{Environment, HumanTorque, PiecewiseLinear};
use crate::network::Profile;
use crate::plant::{ArmState, Joints, TwoLinkParams};
use crate::tick::Timing;
use crate::vocab::{Direction, Process};

/// What a number may be.
#[derive(Debug, Clone, Copy)]
enum Rule {
    Open(f64, f64),
    /// `lo < x <= hi`.
    UpTo(f64, f64),
    /// `lo <= x <= hi`.
    Within(f64, f64),
}

impl Rule {
    fn holds(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Rule::Open(lo, hi) => x > lo && x < hi,
                Rule::UpTo(lo, hi) => x > lo && x <= hi,
                Rule::Within(lo, hi) => x >= lo && x <= hi,
            }
    }

    fn describe(self) -> String {
        match self {
            Rule::UpTo(lo, hi) => format!("a finite number > {lo} and <= {hi}"),
            Rule::Within(lo, hi) => format!("a finite number from {lo} to {hi}"),
            Rule::Open(lo, hi) => format!("a finite number in the open interval ({lo}, {hi})"),
        }
    }
}

#[derive(Default)]
struct Validator {
    errors: Vec<FieldError>,
}

impl Validator {
    fn fail(&mut self, path: &str, value: impl ToString, allowed: impl Into<String>) {
        self.errors.push(FieldError { path: path.into(), value: value.to_string(), allowed: allowed.into() });
    }

    fn num(&mut self, path: &str, v: Option<f64>, default: f64, rule: Rule) -> f64 {
        let x = v.unwrap_or(default);
        if !rule.holds(x) {
            self.fail(path, super::short_number(x), rule.describe());
        }
        x
    }

    fn joints(&mut self, path: &str, v: Option<&PerJoint>, default: [f64; N], rule: Rule) -> Joints<N> {
        let values: Vec<f64> = match v {
            None => default.to_vec(),
            Some(PerJoint::All(x)) => vec![*x; N],
            Some(PerJoint::Each(xs)) => xs.clone(),
        };
        if values.len() != N {
            self.fail(
                path,
                format!("{values:?}"),
                format!("one number for every joint, or an array of {N} numbers"),
            );
            return Joints::<N>::from(default);
        }
        if let Some(bad) = values.iter().find(|x| !rule.holds(**x)) {
            let shown = if let Some(PerJoint::All(_)) = v { bad.to_string() } else { format!("{values:?}") };
            self.fail(path, shown, format!("every element {}", rule.describe()));
        }
        Joints::<N>::from_iterator(values)
    }
}

pub(super) fn validate(raw: RawScenario, base_dir: &Path) -> Result<Scenario, Vec<FieldError>> {
    let mut v = Validator::default();
    let name = raw.name.unwrap_or_else(|| "scenario".into());
    if name.is_empty() || name.chars().any(|c| !(c.is_ascii_alphanumeric() || c == '-' || c == '_')) {
        v.fail("name", format!("{name:?}"), "a non-empty name of ASCII letters, digits, '-' and '_'");
    }
    let duration_s = v.num("duration_s", raw.duration_s, 6.0, Rule::UpTo(0.0, L::MAX_DURATION_S));
    let rate_hz = v.num("rate_hz", raw.rate_hz, 1000.0, Rule::Within(L::MIN_RATE_HZ, L::MAX_RATE_HZ));
    let substeps = raw.substeps.unwrap_or(10);
    if !(1..=L::MAX_SUBSTEPS).contains(&substeps) {
        v.fail("substeps", substeps, format!("an integer from 1 to {}", L::MAX_SUBSTEPS));
    }
    if rate_hz.is_finite() && rate_hz > 0.0 && duration_s.is_finite() && duration_s * rate_hz < 1.0 {
        v.fail("duration_s", duration_s, format!("at least one tick at rate_hz = {rate_hz}"));
    }
    // A direction's network is a constant delay or a profile, not both.
    for (delay, key, given, named) in [
        ("network.tm_s", "m2s", raw.network.tm_s, &raw.network.m2s),
        ("network.ts_s", "s2m", raw.network.ts_s, &raw.network.s2m),
    ] {
        if let (Some(d), Some(p)) = (given, named) {
            v.fail(delay, d, format!("{delay} or network.{key}, not both: network.{key} = {p:?} already sets that direction's delay"));
        }
    }
    let mut profile = |path: &str, name: &Option<String>| -> Option<Profile> {
        let name = name.as_ref()?;
        let candidate = base_dir.join(name);
        let target = if candidate.extension().is_some_and(|e| e == "toml") {
            candidate.display().to_string()
        } else {
            name.clone()
        };
        match Profile::load(&target) {
            Ok(p) => Some(p),
            Err(e) => {
                v.fail(path, format!("{name:?}"), format!("a valid profile name or file ({e})"));
                None
            }
        }
    };
    let m2s = profile("network.m2s", &raw.network.m2s);
    let s2m = profile("network.s2m", &raw.network.s2m);
    let mut schedule = Vec::new();
    for (i, sw) in raw.channel.schedule.iter().enumerate() {
        let at = format!("channel.schedule[{i}]");
        let m = profile(&format!("{at}.m2s"), &sw.m2s);
        let s = profile(&format!("{at}.s2m"), &sw.s2m);
        schedule.push(Switch { at_s: sw.at_s, m2s: m, s2m: s });
    }
    for (i, sw) in raw.channel.schedule.iter().enumerate() {
        let at = format!("channel.schedule[{i}]");
        let previous = if i == 0 { 0.0 } else { raw.channel.schedule[i - 1].at_s };
        if !(sw.at_s.is_finite() && sw.at_s >= previous && sw.at_s < duration_s) {
            v.fail(
                &format!("{at}.at_s"),
                super::short_number(sw.at_s),
                format!(
                    "a time from 0 s to before the run's end ({duration_s} s), not before the previous switch"
                ),
            );
        }
        if sw.m2s.is_none() && sw.s2m.is_none() {
            v.fail(&at, "{}", "a switch naming m2s, s2m or both");
        }
    }
    let safety = safety(&mut v, &raw.safety);
    if rate_hz.is_finite()
        && rate_hz > 0.0
        && safety.link_timeout_ms.is_finite()
        && safety.link_timeout_ms > 0.0
        && let Err(e) = super::check_link_timeout("safety.link_timeout_ms", safety.link_timeout_ms, rate_hz)
    {
        v.errors.push(e);
    }
    let faults = faults(&mut v, &raw.faults, duration_s);
    let rt = &raw.realtime;
    let mut realtime = Realtime { mlock: rt.mlock.unwrap_or(false), ..Realtime::default() };
    if let Some(p) = rt.rt_priority {
        if (1..=99).contains(&p) {
            realtime.rt_priority = Some(p as i32);
        } else {
            v.fail("realtime.rt_priority", p, "a SCHED_FIFO priority from 1 to 99");
        }
    }
    if let Some(cpus) = &rt.cpu {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get()) as i64;
        if cpus.is_empty() || cpus.len() > 3 || cpus.iter().any(|c| !(0..n).contains(c)) {
            v.fail(
                "realtime.cpu",
                format!("{cpus:?}"),
                format!("one CPU or three ([master, slave, channel]), each from 0 to {}", n - 1),
            );
        } else {
            realtime.cpu = cpus.iter().map(|c| *c as usize).collect();
        }
    }
    realtime.stagger = rt.stagger.unwrap_or(false);
    match &rt.cpu_dma_latency {
        None => {}
        Some(super::raw::RawDmaLatency::Us(us)) if (0..=1_000_000).contains(us) => {
            realtime.cpu_dma_latency_us = Some(*us as u32);
        }
        Some(super::raw::RawDmaLatency::Word(w)) if w == "off" => realtime.cpu_dma_latency_us = None,
        Some(other) => v.fail(
            "realtime.cpu_dma_latency",
            match other {
                super::raw::RawDmaLatency::Us(us) => us.to_string(),
                super::raw::RawDmaLatency::Word(w) => format!("{w:?}"),
            },
            "a PM QoS bound from 0 to 1000000 µs, or \"off\"",
        ),
    }
    if let Some(l) = rt.release_lead_us {
        match super::release_lead_error(l, rate_hz) {
            None => realtime.release_lead_us = Some(l as u64),
            Some(allowed) => v.fail("realtime.release_lead_us", l, &allowed),
        }
    }
    if let Some(s) = rt.spin_us {
        if (0..=super::limits::MAX_SPIN_US as i64).contains(&s) {
            realtime.spin_us = s as u64;
        } else {
            v.fail("realtime.spin_us", s, "a spin window from 0 to 10000 µs");
        }
    }
    let network = Network {
        tm_s: v.num("network.tm_s", raw.network.tm_s, 0.6, Rule::Within(0.0, L::MAX_DELAY_S)),
        ts_s: v.num("network.ts_s", raw.network.ts_s, 0.6, Rule::Within(0.0, L::MAX_DELAY_S)),
        m2s,
        s2m,
    };

    let m = &raw.master;
    let master = SideSpec {
        role: Role::Master,
        arm: arm(&mut v, "master.arm", &m.arm),
        initial: initial(
            &mut v,
            "master",
            m.initial_q_rad.as_ref(),
            m.initial_qd_rad_s.as_ref(),
            [0.2 * PI, 0.1 * PI],
        ),
        controller: controller(&mut v, "master.controller", &m.controller),
        plant: plant(&mut v, "master.plant", m.plant.as_ref()),
    };
    let human = human(&mut v, "master.human", m.human.as_ref(), base_dir);
    let s = &raw.slave;
    let slave = SideSpec {
        role: Role::Slave,
        arm: arm(&mut v, "slave.arm", &s.arm),
        initial: initial(
            &mut v,
            "slave",
            s.initial_q_rad.as_ref(),
            s.initial_qd_rad_s.as_ref(),
            [0.1 * PI, 0.12 * PI],
        ),
        controller: controller(&mut v, "slave.controller", &s.controller),
        plant: plant(&mut v, "slave.plant", s.plant.as_ref()),
    };
    let environment = environment(&mut v, "slave.environment", s.environment.as_ref());

    if v.errors.is_empty() {
        Ok(Scenario {
            name,
            duration_s,
            timing: Timing { rate_hz, substeps },
            network,
            schedule,
            realtime,
            master,
            slave,
            human,
            environment,
            safety,
            faults,
        })
    } else {
        Err(v.errors)
    }
}

fn safety(v: &mut Validator, raw: &RawSafety) -> Safety {
    let d = Safety::default();
    let on_fault = match raw.on_fault.as_deref() {
        None => d.on_fault,
        Some(w) => w.parse::<OnFault>().unwrap_or_else(|allowed| {
            v.fail("safety.on_fault", format!("{w:?}"), allowed);
            d.on_fault
        }),
    };
    let max_restarts = match raw.max_restarts {
        None => d.max_restarts,
        Some(n) if (0..=100).contains(&n) => n as u32,
        Some(n) => {
            v.fail("safety.max_restarts", n, "a whole number from 0 to 100");
            d.max_restarts
        }
    };
    Safety {
        max_torque_nm: v.num(
            "safety.max_torque_nm",
            raw.max_torque_nm,
            d.max_torque_nm,
            Rule::UpTo(0.0, MAX_TORQUE_LIMIT_NM),
        ),
        // Its lower bound depends on the rate: checked once the rate is known.
        link_timeout_ms: v.num(
            "safety.link_timeout_ms",
            raw.link_timeout_ms,
            d.link_timeout_ms,
            Rule::UpTo(0.0, super::MAX_LINK_TIMEOUT_MS),
        ),
        resume_after_ms: v.num(
            "safety.resume_after_ms",
            raw.resume_after_ms,
            d.resume_after_ms,
            Rule::Within(0.0, L::MAX_DURATION_S * 1e3),
        ),
        max_torque_rate_nm_per_s: v.num(
            "safety.max_torque_rate_nm_per_s",
            raw.max_torque_rate_nm_per_s,
            d.max_torque_rate_nm_per_s,
            Rule::UpTo(0.0, 1e9),
        ),
        brake_kp_nm_per_rad: v.num(
            "safety.brake_kp_nm_per_rad",
            raw.brake_kp_nm_per_rad,
            d.brake_kp_nm_per_rad,
            Rule::Within(0.0, L::MAX_STIFFNESS_NM_PER_RAD),
        ),
        brake_kd_nm_s_per_rad: v.num(
            "safety.brake_kd_nm_s_per_rad",
            raw.brake_kd_nm_s_per_rad,
            d.brake_kd_nm_s_per_rad,
            Rule::Within(0.0, L::MAX_DAMPING_NMS_PER_RAD),
        ),
        on_fault,
        max_restarts,
    }
}

fn faults(v: &mut Validator, raw: &[RawFault], duration_s: f64) -> FaultPlan {
    let mut faults = Vec::new();
    for (i, f) in raw.iter().enumerate() {
        let at = format!("faults[{i}]");
        if !(f.at_s.is_finite() && f.at_s >= 0.0 && f.at_s < duration_s) {
            v.fail(
                &format!("{at}.at_s"),
                f.at_s,
                format!("a time from 0 s to before the run's end ({duration_s} s)"),
            );
        }
        let window = |v: &mut Validator| match f.duration_s {
            Some(d) if d.is_finite() && d > 0.0 && d <= L::MAX_DURATION_S => d,
            other => {
                v.fail(
                    &format!("{at}.duration_s"),
                    other.map_or("(missing)".into(), super::short_number),
                    format!("a duration > 0 s and <= {} s", L::MAX_DURATION_S),
                );
                0.0
            }
        };
        let bad_target = |v: &mut Validator, allowed: &str| {
            v.fail(
                &format!("{at}.target"),
                format!("{:?}", f.target),
                format!("for kind {:?}: {allowed}", f.kind),
            );
        };
        let kind = match f.kind.as_str() {
            "blackout" => match f.target.as_str() {
                "m2s" => Some(FaultKind::Blackout(Some(Direction::MasterToSlave))),
                "s2m" => Some(FaultKind::Blackout(Some(Direction::SlaveToMaster))),
                "both" => Some(FaultKind::Blackout(None)),
                _ => {
                    bad_target(v, "m2s, s2m or both");
                    None
                }
            },
            "freeze" => match f.target.parse::<Process>() {
                Ok(p) => Some(FaultKind::Freeze(p)),
                Err(_) => {
                    bad_target(v, "master, slave or channel");
                    None
                }
            },
            "nan" => match f.target.as_str() {
                "master" => Some(FaultKind::NonFinite(Role::Master)),
                "slave" => Some(FaultKind::NonFinite(Role::Slave)),
                _ => {
                    bad_target(v, "master or slave");
                    None
                }
            },
            other => {
                v.fail(&format!("{at}.kind"), format!("{other:?}"), "blackout, freeze or nan");
                None
            }
        };
        let duration_s = match kind {
            Some(FaultKind::NonFinite(_)) => {
                if f.duration_s.is_some_and(|d| d != 0.0) {
                    v.fail(
                        &format!("{at}.duration_s"),
                        f.duration_s.unwrap_or(0.0),
                        "nothing (a nan is one tick)",
                    );
                }
                0.0
            }
            Some(_) => window(v),
            None => 0.0,
        };
        if let Some(kind) = kind {
            faults.push(FaultSpec { at_s: f.at_s, duration_s, kind });
        }
    }
    FaultPlan { faults }
}

fn initial(
    v: &mut Validator,
    side: &str,
    q: Option<&PerJoint>,
    qd: Option<&PerJoint>,
    q0: [f64; N],
) -> ArmState<N> {
    ArmState {
        q: v.joints(
            &format!("{side}.initial_q_rad"),
            q,
            q0,
            Rule::Within(-L::MAX_ANGLE_RAD, L::MAX_ANGLE_RAD),
        ),
        qd: v.joints(
            &format!("{side}.initial_qd_rad_s"),
            qd,
            [0.0; N],
            Rule::Within(-L::MAX_SPEED_RAD_S, L::MAX_SPEED_RAD_S),
        ),
    }
}

fn arm(v: &mut Validator, at: &str, a: &RawArm) -> TwoLinkParams {
    let d = TwoLinkParams::default();
    let p = |f: &str| format!("{at}.{f}");
    let viscous = v.joints(
        &p("viscous_nms_per_rad"),
        a.viscous_nms_per_rad.as_ref(),
        d.viscous_nms_per_rad,
        Rule::Within(0.0, L::MAX_DAMPING_NMS_PER_RAD),
    );
    let coulomb =
        v.joints(&p("coulomb_nm"), a.coulomb_nm.as_ref(), d.coulomb_nm, Rule::Within(0.0, L::MAX_TORQUE_NM));
    TwoLinkParams {
        m1_kg: v.num(&p("m1_kg"), a.m1_kg, d.m1_kg, Rule::UpTo(0.0, L::MAX_MASS_KG)),
        m2_kg: v.num(&p("m2_kg"), a.m2_kg, d.m2_kg, Rule::UpTo(0.0, L::MAX_MASS_KG)),
        l1_m: v.num(&p("l1_m"), a.l1_m, d.l1_m, Rule::UpTo(0.0, L::MAX_LENGTH_M)),
        l2_m: v.num(&p("l2_m"), a.l2_m, d.l2_m, Rule::UpTo(0.0, L::MAX_LENGTH_M)),
        g0_m_s2: v.num(&p("g0_m_s2"), a.g0_m_s2, d.g0_m_s2, Rule::Within(0.0, L::MAX_GRAVITY_M_S2)),
        viscous_nms_per_rad: [viscous[0], viscous[1]],
        coulomb_nm: [coulomb[0], coulomb[1]],
        disturbance_gain: v.num(
            &p("disturbance_gain"),
            a.disturbance_gain,
            d.disturbance_gain,
            Rule::Within(-L::MAX_DISTURBANCE_GAIN, L::MAX_DISTURBANCE_GAIN),
        ),
    }
}

fn controller(v: &mut Validator, at: &str, c: &RawController) -> ControllerSpec {
    let p = |f: &str| format!("{at}.{f}");
    let kind = match c.kind.as_deref() {
        None => ControllerKind::Nftsm,
        Some(k) => k.parse().unwrap_or_else(|_| {
            v.fail(&p("kind"), format!("{k:?}"), "one of nftsm, ntsm, ftsm, pd, pdd, dff");
            ControllerKind::Nftsm
        }),
    };
    let sd = SurfaceParams::default();
    let s = &c.surface;
    let surface = SurfaceParams {
        a1: v.num(&p("surface.a1"), s.a1, sd.a1, Rule::UpTo(0.0, L::MAX_GAIN)),
        a2: v.num(&p("surface.a2"), s.a2, sd.a2, Rule::UpTo(0.0, L::MAX_GAIN)),
        g1: v.num(&p("surface.g1"), s.g1, sd.g1, Rule::Open(1.0, 100.0)),
        g2: v.num(&p("surface.g2"), s.g2, sd.g2, Rule::Open(0.0, 1.0)),
        mu: v.num(&p("surface.mu"), s.mu, sd.mu, Rule::UpTo(0.0, L::MAX_GAIN)),
    };
    let thirty = [30.0; N];
    ControllerSpec {
        kind,
        surface,
        adaptive: adaptive(v, &p("adaptive"), &c.adaptive),
        pd: PPlusD {
            l: v.joints(&p("pd.l"), c.pd.l.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
            n: v.joints(&p("pd.n"), c.pd.n.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
        },
        pdd: PdPlusD {
            z: v.joints(&p("pdd.z"), c.pdd.z.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
            v: v.joints(&p("pdd.v"), c.pdd.v.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
            i: v.joints(&p("pdd.i"), c.pdd.i.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
        },
        dff: [
            v.joints(&p("dff.b"), c.dff.b.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
            v.joints(&p("dff.d"), c.dff.d.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
            v.joints(&p("dff.f"), c.dff.f.as_ref(), thirty, Rule::Within(0.0, L::MAX_GAIN)),
        ],
    }
}

fn adaptive(v: &mut Validator, at: &str, a: &RawAdaptive) -> AdaptiveFuzzyGains<N> {
    let p = |f: &str| format!("{at}.{f}");
    let theta0 = match &a.theta0 {
        None => paper_theta0(),
        Some(cols) => {
            let shape_ok = cols.len() == N && cols.iter().all(|c| c.len() == RULES);
            if !shape_ok {
                v.fail(
                    &p("theta0"),
                    format!("{cols:?}"),
                    format!("{N} arrays (one per joint) of {RULES} rule weights"),
                );
                paper_theta0()
            } else if let Some(bad) =
                cols.iter().flatten().find(|x| !(x.is_finite() && x.abs() <= L::MAX_GAIN))
            {
                v.fail(
                    &p("theta0"),
                    super::short_number(*bad),
                    format!("every weight a finite number from -{0} to {0}", L::MAX_GAIN),
                );
                paper_theta0()
            } else {
                let columns: Vec<SVector<f64, RULES>> =
                    cols.iter().map(|c| SVector::<f64, RULES>::from_iterator(c.iter().copied())).collect();
                SMatrix::<f64, RULES, N>::from_columns(&columns)
            }
        }
    };
    AdaptiveFuzzyGains {
        k1: v.joints(&p("k1"), a.k1.as_ref(), [1.0, 0.8], Rule::UpTo(0.0, L::MAX_GAIN)),
        k2: v.joints(&p("k2"), a.k2.as_ref(), [0.4, 0.6], Rule::UpTo(0.0, L::MAX_GAIN)),
        rho: v.num(&p("rho"), a.rho, 9.0 / 11.0, Rule::Open(0.0, 1.0)),
        xi: v.num(&p("xi"), a.xi, 0.5, Rule::Within(0.0, L::MAX_GAIN)),
        lambda: v.joints(&p("lambda"), a.lambda.as_ref(), [1.0; N], Rule::UpTo(0.0, L::MAX_GAIN)),
        theta0,
    }
}

fn human(v: &mut Validator, at: &str, h: Option<&RawHuman>, base_dir: &Path) -> HumanTorque<N> {
    let p = |f: &str| format!("{at}.{f}");
    let Some(h) = h else { return HumanTorque::paper() };
    match h {
        RawHuman::None {} => HumanTorque::None,
        RawHuman::Paper { amplitude_nm, duration_s } => HumanTorque::Paper {
            amplitude_nm: v.num(
                &p("amplitude_nm"),
                *amplitude_nm,
                10.0,
                Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
            ),
            duration_s: v.num(&p("duration_s"), *duration_s, 6.0, Rule::UpTo(0.0, L::MAX_TIME_S)),
        },
        RawHuman::Constant { torque_nm } => HumanTorque::Constant(v.joints(
            &p("torque_nm"),
            Some(torque_nm),
            [0.0; N],
            Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
        )),
        RawHuman::Step { at_s, before_nm, after_nm } => HumanTorque::Step {
            at_s: v.num(&p("at_s"), Some(*at_s), 0.0, Rule::Within(0.0, L::MAX_TIME_S)),
            before_nm: v.joints(
                &p("before_nm"),
                Some(before_nm),
                [0.0; N],
                Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
            ),
            after_nm: v.joints(
                &p("after_nm"),
                Some(after_nm),
                [0.0; N],
                Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
            ),
        },
        RawHuman::Sinusoid { amplitude_nm, frequency_hz, phase_rad, offset_nm } => HumanTorque::Sinusoid {
            amplitude_nm: v.joints(
                &p("amplitude_nm"),
                Some(amplitude_nm),
                [0.0; N],
                Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
            ),
            frequency_hz: v.num(
                &p("frequency_hz"),
                Some(*frequency_hz),
                0.0,
                Rule::Within(0.0, L::MAX_FREQUENCY_HZ),
            ),
            phase_rad: v.num(
                &p("phase_rad"),
                *phase_rad,
                0.0,
                Rule::Within(-L::MAX_ANGLE_RAD, L::MAX_ANGLE_RAD),
            ),
            offset_nm: v.joints(
                &p("offset_nm"),
                offset_nm.as_ref(),
                [0.0; N],
                Rule::Within(-L::MAX_TORQUE_NM, L::MAX_TORQUE_NM),
            ),
        },
        RawHuman::Csv { path } => {
            let full = base_dir.join(path);
            match std::fs::File::open(&full) {
                Err(e) => {
                    v.fail(
                        &p("path"),
                        format!("{path:?}"),
                        format!("a readable CSV file ({}: {e})", full.display()),
                    );
                    HumanTorque::None
                }
                Ok(f) => match PiecewiseLinear::<N>::from_csv(f) {
                    Ok(t) => {
                        // The same range as every other push's torques.
                        if let Some((row, x)) = t.first_beyond(L::MAX_TORQUE_NM) {
                            v.fail(
                                &p("path"),
                                format!("{path:?}"),
                                format!(
                                    "torques from -{0} to {0} N m; row {row} has {1}",
                                    crate::scenario::short_number(L::MAX_TORQUE_NM),
                                    crate::scenario::short_number(x)
                                ),
                            );
                        }
                        HumanTorque::Table(t)
                    }
                    Err(e) => {
                        v.fail(
                            &p("path"),
                            format!("{path:?}"),
                            format!("a CSV with a header and rows t_s,tau (or t_s,tau1,tau2), times increasing; {e}"),
                        );
                        HumanTorque::None
                    }
                },
            }
        }
    }
}

fn plant(v: &mut Validator, at: &str, p: Option<&RawPlant>) -> PlantSpec {
    match p {
        None | Some(RawPlant::BuiltIn {}) => PlantSpec::BuiltIn,
        Some(RawPlant::External { wait_ms, launch }) => PlantSpec::External {
            wait_ms: v.num(&format!("{at}.wait_ms"), *wait_ms, 10_000.0, Rule::Within(1.0, 3_600_000.0)),
            launch: match launch.as_deref() {
                None => None,
                Some("mirror") => Some(PlantLaunch::Mirror),
                Some(other) => {
                    v.fail(
                        &format!("{at}.launch"),
                        format!("{other:?}"),
                        "\"mirror\" (Teleop starts the Rust mirror, `teleop plant`), or leave it out (you start the plant)",
                    );
                    None
                }
            },
        },
    }
}

fn environment(v: &mut Validator, at: &str, e: Option<&RawEnvironment>) -> Environment {
    let p = |f: &str| format!("{at}.{f}");
    match e {
        None | Some(RawEnvironment::Free {}) => Environment::Free,
        Some(RawEnvironment::Wall { joint, position_rad, stiffness_nm_per_rad, damping_nms_per_rad }) => {
            if !(1..=N as i64).contains(joint) {
                v.fail(&p("joint"), joint, format!("a joint number from 1 to {N}"));
            }
            Environment::Wall {
                joint: (*joint).clamp(1, N as i64) as usize - 1,
                position_rad: v.num(
                    &p("position_rad"),
                    Some(*position_rad),
                    0.0,
                    Rule::Within(-L::MAX_ANGLE_RAD, L::MAX_ANGLE_RAD),
                ),
                stiffness_nm_per_rad: v.num(
                    &p("stiffness_nm_per_rad"),
                    Some(*stiffness_nm_per_rad),
                    0.0,
                    Rule::Within(0.0, L::MAX_STIFFNESS_NM_PER_RAD),
                ),
                damping_nms_per_rad: v.num(
                    &p("damping_nms_per_rad"),
                    *damping_nms_per_rad,
                    0.0,
                    Rule::Within(0.0, L::MAX_DAMPING_NMS_PER_RAD),
                ),
            }
        }
    }
}
