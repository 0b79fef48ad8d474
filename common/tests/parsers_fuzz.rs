//! The text decoders never panic (issue 11): the scenario and profile parsers,
//! the trace and human-torque CSV readers and the ping converter, fed arbitrary
//! text, and structured inputs of every key with hostile numbers. A scenario
//! that is accepted is one whose simulation runs: its first ticks stay finite.
//! (The binary log reader has its own property test in `telemetry::frames`.)

use std::path::Path;

use proptest::prelude::*;
use teleop_common::forces::PiecewiseLinear;
use teleop_common::network::{Profile, trace_from_ping};
use teleop_common::scenario::Scenario;

/// Numbers a hostile tester types.
fn hostile() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("5e-324".to_string()),
        Just("\"text\"".to_string()),
        Just("[]".to_string()),
        Just("[1.0, 2.0, 3.0]".to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        (-1e4f64..1e4).prop_map(|x| format!("{x:?}")),
    ]
}

/// Keys of the scenario format, each under its table.
const SCENARIO_KEYS: &[(&str, &str)] = &[
    ("", "duration_s"),
    ("", "rate_hz"),
    ("", "substeps"),
    ("network", "tm_s"),
    ("network", "ts_s"),
    ("master", "initial_q_rad"),
    ("slave", "initial_qd_rad_s"),
    ("master.arm", "m1_kg"),
    ("master.arm", "l2_m"),
    ("slave.arm", "g0_m_s2"),
    ("slave.arm", "viscous_nms_per_rad"),
    ("slave.arm", "coulomb_nm"),
    ("master.arm", "disturbance_gain"),
    ("master.controller.surface", "a1"),
    ("master.controller.surface", "g1"),
    ("slave.controller.surface", "g2"),
    ("slave.controller.surface", "mu"),
    ("master.controller.adaptive", "k1"),
    ("master.controller.adaptive", "rho"),
    ("slave.controller.adaptive", "lambda"),
    ("master.controller.pd", "l"),
    ("slave.controller.dff", "f"),
    ("safety", "max_torque_nm"),
    ("safety", "link_timeout_ms"),
    ("safety", "max_torque_rate_nm_per_s"),
    ("safety", "brake_kp_nm_per_rad"),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_text_is_a_scenario_or_an_error(text in ".{0,400}") {
        let _ = Scenario::from_toml_str(&text, "<fuzz>", Path::new("."));
    }

    #[test]
    fn any_text_is_a_profile_or_an_error(text in ".{0,400}") {
        let _ = Profile::from_toml_str(&text, "<fuzz>", Path::new("."));
    }

    #[test]
    fn any_bytes_are_a_torque_table_or_an_error(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let _ = PiecewiseLinear::<2>::from_csv(bytes.as_slice());
    }

    #[test]
    fn any_text_is_a_ping_log_or_an_error(text in "(.{0,80}\n){0,12}", interval in prop_oneof![Just(1.0), Just(0.0), Just(-1.0), Just(f64::NAN), Just(1e308)]) {
        let _ = trace_from_ping(&text, interval);
    }

    #[test]
    fn any_trace_file_is_a_profile_or_an_error(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("t.csv"), &bytes).unwrap();
        let _ = Profile::from_toml_str("[trace]\npath = \"t.csv\"\n", "<fuzz>", dir.path());
    }

    /// Every key with a hostile value: refused, or a scenario that runs.
    #[test]
    fn a_scenario_that_is_accepted_runs(picks in prop::collection::vec((0..SCENARIO_KEYS.len(), hostile()), 1..6)) {
        let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
        for (i, v) in &picks {
            let (table, key) = SCENARIO_KEYS[*i];
            let lines = tables.entry(table).or_default();
            if !lines.iter().any(|l| l.starts_with(&format!("{key} "))) {
                lines.push(format!("{key} = {v}"));
            }
        }
        let mut text = String::from("duration_s = 0.05\n");
        for (table, lines) in &tables {
            if !table.is_empty() {
                text.push_str(&format!("[{table}]\n"));
            }
            for l in lines {
                if !(table.is_empty() && l.starts_with("duration_s")) {
                    text.push_str(l);
                    text.push('\n');
                }
            }
        }
        if let Ok(sc) = Scenario::from_toml_str(&text, "<fuzz>", Path::new(".")) {
            // Accepted: the sides run their first ticks (the safety layer
            // keeps every published number finite whatever the dynamics do).
            let master = sc.side_with(teleop_common::control::Role::Master, teleop_common::forces::NoLoad, Brake);
            let slave = sc.side_with(teleop_common::control::Role::Slave, teleop_common::forces::NoLoad, Brake);
            let mut sim = sc.simulation_of(master, slave);
            for _ in 0..sc.ticks().min(50) {
                let (m, s) = sim.step();
                prop_assert!(m.sample.is_finite() && s.sample.is_finite(), "{text}");
            }
        }
    }
}

/// A zero-torque safe state for the fuzzed sides.
struct Brake;

impl teleop_common::safety::SafeState<2> for Brake {
    fn safe_torque(
        &self,
        _: &teleop_common::plant::Joints<2>,
        _: &teleop_common::plant::Joints<2>,
        _: &teleop_common::plant::Joints<2>,
        _: &teleop_common::plant::Joints<2>,
    ) -> teleop_common::plant::Joints<2> {
        teleop_common::plant::Joints::<2>::zeros()
    }
}
