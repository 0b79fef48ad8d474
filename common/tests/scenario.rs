//! Scenario files: the shipped paper file is MODEL §8 exactly, and every invalid
//! input is refused before anything runs, with its field path, value and rule.

use std::path::Path;

use teleop_common::control::ControllerKind;
use teleop_common::forces::{Environment, HumanTorque};
use teleop_common::scenario::{PAPER_TOML, Scenario, ScenarioError};

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, "test.toml", Path::new(env!("CARGO_MANIFEST_DIR")))
}

#[test]
fn paper_file_equals_the_defaults_and_model_section_8() {
    let file = parse(PAPER_TOML).expect("paper.toml is valid");
    let mut defaults = parse("").expect("empty scenario is valid");
    defaults.name = "paper".into();
    assert_eq!(file, defaults, "every key in paper.toml must equal its default");
    let pi = std::f64::consts::PI;
    assert_eq!(file.master.initial.q.as_slice(), &[0.2 * pi, 0.1 * pi]);
    assert_eq!(file.slave.initial.q.as_slice(), &[0.1 * pi, 0.12 * pi]);
    assert_eq!((file.network.tm_s, file.network.ts_s), (0.6, 0.6));
    assert_eq!((file.duration_s, file.timing.rate_hz, file.timing.substeps), (6.0, 1000.0, 10));
    assert_eq!(file.ticks(), 6000);
    assert_eq!(file.master.controller.kind, ControllerKind::Nftsm);
    assert_eq!(file.master.controller.adaptive.rho, 9.0 / 11.0);
    assert_eq!(file.master.controller.surface.g2, 5.0 / 7.0);
    assert_eq!(file.human, HumanTorque::paper());
    assert_eq!(file.environment, Environment::Free);
    assert_eq!(file.safety.max_torque_nm, 100.0);
}

/// `(scenario text, field path, a piece of the allowed range)`.
const INVALID: &[(&str, &str, &str)] = &[
    ("[safety]\nmax_torque_nm = 0.0", "safety.max_torque_nm", "> 0 and <= 10000"),
    ("[safety]\nmax_torque_nm = 1e5", "safety.max_torque_nm", "<= 10000"),
    ("[safety]\nlink_timeout_ms = 1.5", "safety.link_timeout_ms", "two tick periods (2 ms at 1000 Hz)"),
    ("[safety]\nlink_timeout_ms = -3", "safety.link_timeout_ms", "> 0"),
    ("[safety]\nresume_after_ms = -1", "safety.resume_after_ms", "from 0 to 86400000"),
    ("[safety]\nmax_torque_rate_nm_per_s = 0", "safety.max_torque_rate_nm_per_s", "> 0"),
    ("[safety]\nbrake_kp_nm_per_rad = -1", "safety.brake_kp_nm_per_rad", "from 0 to 1000000"),
    ("[safety]\nbrake_kd_nm_s_per_rad = inf", "safety.brake_kd_nm_s_per_rad", "finite"),
    ("[safety]\non_fault = \"retry\"", "safety.on_fault", "hold, stop"),
    ("[safety]\nmax_restarts = 500", "safety.max_restarts", "0 to 100"),
    ("[slave.plant]\nkind = \"external\"\nlaunch = \"mujoco\"", "slave.plant.launch", "\"mirror\""),
    (
        "[[faults]]\nat_s = 7\nkind = \"nan\"\ntarget = \"slave\"",
        "faults[0].at_s",
        "before the run's end (6 s)",
    ),
    (
        "[[faults]]\nat_s = 1\nkind = \"melt\"\ntarget = \"slave\"",
        "faults[0].kind",
        "blackout, freeze or nan",
    ),
    (
        "[[faults]]\nat_s = 1\nkind = \"blackout\"\nduration_s = 1\ntarget = \"slave\"",
        "faults[0].target",
        "m2s, s2m or both",
    ),
    (
        "[[faults]]\nat_s = 1\nkind = \"freeze\"\nduration_s = 1\ntarget = \"m2s\"",
        "faults[0].target",
        "master, slave or channel",
    ),
    ("[[faults]]\nat_s = 1\nkind = \"nan\"\ntarget = \"channel\"", "faults[0].target", "master or slave"),
    ("[[faults]]\nat_s = 1\nkind = \"freeze\"\ntarget = \"channel\"", "faults[0].duration_s", "> 0 s"),
    (
        "[[faults]]\nat_s = 1\nkind = \"nan\"\nduration_s = 2\ntarget = \"master\"",
        "faults[0].duration_s",
        "a nan is one tick",
    ),
    ("[master.controller.surface]\ng1 = 1.0", "master.controller.surface.g1", "(1, 100)"),
    ("[slave.controller.surface]\ng1 = 0.5", "slave.controller.surface.g1", "(1, 100)"),
    ("[master.controller.surface]\ng2 = 1.0", "master.controller.surface.g2", "(0, 1)"),
    ("[master.controller.surface]\ng2 = 0.0", "master.controller.surface.g2", "(0, 1)"),
    ("[slave.controller.adaptive]\nrho = 1.5", "slave.controller.adaptive.rho", "(0, 1)"),
    ("[master.controller.adaptive]\nrho = 0", "master.controller.adaptive.rho", "(0, 1)"),
    ("[network]\ntm_s = -0.1", "network.tm_s", "from 0 to 60"),
    ("[network]\nts_s = -1", "network.ts_s", "from 0 to 60"),
    ("rate_hz = 0", "rate_hz", "from 1 to 10000"),
    ("rate_hz = -1000", "rate_hz", "from 1 to 10000"),
    ("rate_hz = nan", "rate_hz", "finite"),
    ("duration_s = inf", "duration_s", "finite"),
    ("[master.arm]\nm1_kg = nan", "master.arm.m1_kg", "finite"),
    ("[slave]\ninitial_q_rad = [0.1, inf]", "slave.initial_q_rad", "finite"),
    ("[master.controller.adaptive]\nk1 = [1.0, -0.8]", "master.controller.adaptive.k1", "> 0 and <= 1000000"),
    ("[master.controller.adaptive]\nk2 = [1.0, 2.0, 3.0]", "master.controller.adaptive.k2", "2 numbers"),
    ("[master.controller.adaptive]\nxi = -0.5", "master.controller.adaptive.xi", "from 0 to 1000000"),
    ("[master.controller.adaptive]\ntheta0 = [[1.0]]", "master.controller.adaptive.theta0", "5 rule weights"),
    ("[master.controller.surface]\nmu = 0", "master.controller.surface.mu", "> 0 and <= 1000000"),
    ("[master.controller]\nkind = \"lqr\"", "master.controller.kind", "nftsm"),
    ("[master.human]\nkind = \"csv\"\npath = \"does/not/exist.csv\"", "master.human.path", "readable CSV"),
    ("[master.human]\nkind = \"csv\"\npath = \"tests/data/malformed.csv\"", "master.human.path", "row 2"),
    (
        "[slave.environment]\nkind = \"wall\"\njoint = 3\nposition_rad = 0.5\nstiffness_nm_per_rad = 100",
        "slave.environment.joint",
        "1 to 2",
    ),
    ("substeps = 0", "substeps", "from 1 to 1000"),
    ("duration_s = 1e308", "duration_s", "<= 86400"),
    ("duration_s = 1e9", "duration_s", "<= 86400"),
    ("rate_hz = 1e9", "rate_hz", "from 1 to 10000"),
    ("[network]\ntm_s = 1e6", "network.tm_s", "from 0 to 60"),
    ("[network]\ntm_s = 1e308", "network.tm_s", "from 0 to 60"),
    ("[master.arm]\nm1_kg = 1e308", "master.arm.m1_kg", "<= 1000"),
    ("[slave.arm]\nl2_m = 5e3", "slave.arm.l2_m", "<= 1000"),
    ("[slave.arm]\ng0_m_s2 = 981", "slave.arm.g0_m_s2", "from 0 to 100"),
    ("[master]\ninitial_q_rad = [1e308, 0.0]", "master.initial_q_rad", "from -12.56"),
    ("[master]\ninitial_qd_rad_s = 1e4", "master.initial_qd_rad_s", "from -100 to 100"),
    (
        "[master.human]\nkind = \"paper\"\namplitude_nm = 1e308",
        "master.human.amplitude_nm",
        "from -10000 to 10000",
    ),
    (
        "[master.human]\nkind = \"constant\"\ntorque_nm = 2e4",
        "master.human.torque_nm",
        "from -10000 to 10000",
    ),
    ("[master.arm]\ncoulomb_nm = 1e5", "master.arm.coulomb_nm", "from 0 to 10000"),
    ("[master.arm]\ndisturbance_gain = 1e9", "master.arm.disturbance_gain", "from -1000 to 1000"),
    ("[master.controller.pd]\nl = 1e9", "master.controller.pd.l", "from 0 to 1000000"),
    ("substeps = 100000", "substeps", "from 1 to 1000"),
    ("[realtime]\nrt_priority = 0", "realtime.rt_priority", "from 1 to 99"),
    ("[realtime]\nspin_us = 20000", "realtime.spin_us", "from 0 to 10000"),
    ("[realtime]\ncpu = [100000]", "realtime.cpu", "one CPU or three"),
    ("[realtime]\ncpu_dma_latency = \"never\"", "realtime.cpu_dma_latency", "or \"off\""),
    ("[realtime]\ncpu_dma_latency = -1", "realtime.cpu_dma_latency", "from 0 to 1000000 µs"),
];

#[test]
fn the_realtime_table_is_read_whole() {
    let sc = parse(
        "[realtime]\nrt_priority = 80\ncpu = [0]\nmlock = true\nspin_us = 30\nstagger = true\ncpu_dma_latency = 20",
    )
    .expect("valid");
    assert_eq!(sc.realtime.cpu_dma_latency_us, Some(20));
    let off = parse("[realtime]\ncpu_dma_latency = \"off\"").expect("valid");
    assert_eq!(off.realtime.cpu_dma_latency_us, None);
    let rt = &sc.realtime;
    assert_eq!(
        (rt.rt_priority, rt.cpu.as_slice(), rt.mlock, rt.spin_us, rt.stagger),
        (Some(80), &[0][..], true, 30, true)
    );
    let default = parse("").expect("valid").realtime;
    assert!(!default.stagger, "in phase by default");
    assert_eq!(default.cpu_dma_latency_us, Some(0), "idle CPUs poll by default, as under cyclictest");
}

#[test]
fn every_invalid_value_is_refused_with_its_field_named() {
    for (text, path, allowed) in INVALID {
        let err = parse(text).expect_err(text);
        let msg = err.to_string();
        assert!(matches!(err, ScenarioError::Invalid { .. }), "{text}: {msg}");
        assert!(msg.contains(&format!("{path} = ")), "{text}: message does not name {path}: {msg}");
        assert!(msg.contains(allowed), "{text}: message does not say what is allowed ({allowed}): {msg}");
    }
}

#[test]
fn the_safety_table_and_drills_are_read_whole() {
    let sc = parse(
        "[safety]\nlink_timeout_ms = 30\nresume_after_ms = 250\nmax_torque_rate_nm_per_s = 400\n\
         brake_kp_nm_per_rad = 50\nbrake_kd_nm_s_per_rad = 5\non_fault = \"stop\"\nmax_restarts = 1\n\
         [[faults]]\nat_s = 1.5\nkind = \"blackout\"\nduration_s = 0.25\ntarget = \"both\"\n\
         [[faults]]\nat_s = 2\nkind = \"nan\"\ntarget = \"master\"\n",
    )
    .expect("valid");
    let s = sc.safety;
    assert_eq!(
        (
            s.link_timeout_ms,
            s.resume_after_ms,
            s.max_torque_rate_nm_per_s,
            s.brake_kp_nm_per_rad,
            s.brake_kd_nm_s_per_rad
        ),
        (30.0, 250.0, 400.0, 50.0, 5.0)
    );
    assert_eq!((s.on_fault, s.max_restarts), (teleop_common::scenario::OnFault::Stop, 1));
    let f = &sc.faults;
    assert!(f.blackout(teleop_common::vocab::Direction::MasterToSlave, 1.5));
    assert!(f.blackout(teleop_common::vocab::Direction::SlaveToMaster, 1.7499));
    assert!(!f.blackout(teleop_common::vocab::Direction::SlaveToMaster, 1.75));
    assert!(f.non_finite(teleop_common::control::Role::Master, 2000, 1000.0));
    assert!(!f.non_finite(teleop_common::control::Role::Slave, 2000, 1000.0));
    let d = Scenario::paper().safety;
    assert_eq!((d.link_timeout_ms, d.resume_after_ms, d.max_restarts), (50.0, 100.0, 3));
}

#[test]
fn all_invalid_fields_are_reported_together() {
    let err = parse("rate_hz = 0\n[network]\ntm_s = -1").expect_err("two errors");
    let ScenarioError::Invalid { errors, .. } = err else { panic!("not a validation error") };
    let paths: Vec<_> = errors.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["rate_hz", "network.tm_s"]);
}

#[test]
fn unknown_keys_and_wrong_types_are_refused_with_their_path() {
    for (text, path, what) in [
        ("[master.controller.surface]\ng3 = 1.0", "master.controller.surface.g3", "line 2: unknown key `g3`"),
        ("bogus = 1", "bogus", "line 1: unknown key `bogus`"),
        ("[safety]\nmax_torque = 5.0", "safety.max_torque", "did you mean `max_torque_nm`?"),
        ("[slave]\nhuman = { kind = \"paper\" }", "slave.human", "unknown key `human`"),
        ("[master.controller.surface]\ng1 = \"four\"", "master.controller.surface.g1", "string"),
        ("[master.human]\nkind = \"paper\"\namplitude = 3", "master.human", "amplitude"),
        ("[master.human]\nkind = \"push\"", "master.human", "push"),
        ("substeps = -3", "substeps", "-3"),
    ] {
        let err = parse(text).expect_err(text);
        let msg = err.to_string();
        assert!(matches!(err, ScenarioError::Syntax { .. }), "{text}: {msg}");
        assert!(msg.contains(&format!("at {path}")), "{text}: no path {path} in: {msg}");
        assert!(msg.contains(what), "{text}: no {what} in: {msg}");
    }
}

#[test]
fn malformed_toml_is_refused() {
    let err = parse("rate_hz = = 3").expect_err("not TOML");
    assert!(matches!(err, ScenarioError::Syntax { .. }), "{err}");
}

#[test]
fn csv_human_torque_and_wall_are_loaded() {
    let sc = parse(
        "[master.human]\nkind = \"csv\"\npath = \"tests/data/push.csv\"\n\
         [slave.environment]\nkind = \"wall\"\njoint = 2\nposition_rad = 0.5\nstiffness_nm_per_rad = 200\n",
    )
    .expect("valid");
    let HumanTorque::Table(t) = &sc.human else { panic!("not a table") };
    assert_eq!(t.eval(0.5).as_slice(), &[1.0, 0.5]);
    assert!(matches!(sc.environment, Environment::Wall { joint: 1, .. }));
}

#[test]
fn a_missing_file_names_the_file() {
    let err = Scenario::from_file(Path::new("/nonexistent/scenario.toml")).expect_err("missing");
    assert!(err.to_string().contains("/nonexistent/scenario.toml"), "{err}");
}
