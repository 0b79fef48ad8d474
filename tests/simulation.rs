//! The virtual-time simulator: MODEL §2/§7 delivery, the paper's result, determinism.

use teleop_common::control::{ControllerKind, Role};
use teleop_common::metrics::RunMetrics;
use teleop_common::plant::{ArmState, Joints, ModelPlant, Plant, PlantReading, TwoLinkArm};
use teleop_common::scenario::Scenario;
use teleop_common::tick::TickRecord;
use teleop_master::{ReleaseHand, ScriptedOperator};
use teleop_slave::{DampedBrake, ModelledEnvironment};

fn run(sc: &Scenario) -> (Vec<TickRecord<2>>, Vec<TickRecord<2>>, RunMetrics<2>) {
    let mut sim = teleop_launch::simulate::simulation(sc);
    let mut metrics = RunMetrics::<2>::new(sc.timing.dt_s());
    let (mut ms, mut ss) = (Vec::new(), Vec::new());
    sim.run(sc.ticks(), |m, s| {
        metrics.observe(&m.record, &s.record);
        ms.push(m.record);
        ss.push(s.record);
    });
    metrics.finish(sim.master().state().q.into(), sim.slave().state().q.into());
    (ms, ss, metrics)
}

#[test]
fn the_paper_scenario_with_nftsm_converges_with_bounded_torque() {
    let (m, s, metrics) = run(&Scenario::paper());
    for r in [m.last(), s.last()].into_iter().flatten() {
        assert!(r.e.iter().all(|e| e.abs() < 0.03), "final error {:?} at t = {}", r.e, r.t_s);
    }
    let tau = metrics.max_abs_tau();
    assert!(tau.iter().all(|t| t.is_finite() && *t < 100.0), "max |tau| = {tau:?}");
    assert!(metrics.settle_time_s().is_some_and(|t| t < 6.0));
}

#[test]
fn each_side_sees_the_sample_published_round_t_over_dt_ticks_earlier() {
    // T_m = 0.6 s, T_s = 0.25 s at 1 kHz: d = 600 and 250 ticks.
    let mut sc = Scenario::paper();
    sc.network.ts_s = 0.25;
    let (m, s, _) = run(&sc);
    let (dm, ds) = (600usize, 250usize);
    for k in 0..m.len() {
        // e_s = q_m(t - T_m) - q_s(t), with MODEL §2's initial history before tick d.
        let qm_seen = if k >= dm { m[k - dm].q } else { sc.master.initial.q };
        assert_eq!(s[k].e, qm_seen - s[k].q, "slave tick {k}");
        let qs_seen = if k >= ds { s[k - ds].q } else { sc.slave.initial.q };
        assert_eq!(m[k].e, qs_seen - m[k].q, "master tick {k}");
        let qsd_seen = if k >= ds { s[k - ds].qd } else { teleop_common::plant::Joints::<2>::zeros() };
        assert_eq!(m[k].ed, qsd_seen - m[k].qd, "master tick {k}");
    }
}

#[test]
fn a_zero_delay_is_one_tick() {
    let mut sc = Scenario::paper();
    sc.network.tm_s = 0.0;
    let (m, s, _) = run(&sc);
    assert_eq!(s[0].e, sc.master.initial.q - s[0].q);
    assert_eq!(s[5].e, m[4].q - s[5].q);
}

#[test]
fn same_inputs_give_bit_identical_runs() {
    for kind in ControllerKind::ALL {
        let sc = Scenario::paper().with_controller(kind);
        let (a, b) = (run(&sc), run(&sc));
        let bits = |rs: &[TickRecord<2>]| -> Vec<u64> {
            rs.iter()
                .flat_map(|r| r.q.iter().chain(r.tau.iter()).map(|x| x.to_bits()).collect::<Vec<_>>())
                .collect()
        };
        assert_eq!(bits(&a.0), bits(&b.0), "{kind} master");
        assert_eq!(bits(&a.1), bits(&b.1), "{kind} slave");
    }
}

#[test]
fn the_controllers_differ_and_baselines_have_no_surface() {
    let (nftsm, _, _) = run(&Scenario::paper());
    let (pd, _, _) = run(&Scenario::paper().with_controller(ControllerKind::PPlusD));
    assert_ne!(nftsm[100].tau, pd[100].tau);
    assert!(pd[100].s.iter().all(|s| s.is_nan()) && pd[100].w_hat.is_nan());
    assert!(nftsm[100].s.iter().all(|s| s.is_finite()) && nftsm[100].w_hat > 0.0);
}

#[test]
fn settle_time_is_none_when_the_run_ends_unsettled() {
    let mut sc = Scenario::paper();
    sc.duration_s = 0.5; // still converging at 0.5 s
    let (_, _, metrics) = run(&sc);
    assert_eq!(metrics.settle_time_s(), None);
}

/// A plant that forwards to another and logs what the loop asks of it.
struct Logged<P> {
    inner: P,
    reads: Vec<u64>,
    applied: Vec<(u64, Joints<2>)>,
}

impl<P: Plant<2>> Plant<2> for Logged<P> {
    fn read(&mut self, k: u64) -> PlantReading<2> {
        self.reads.push(k);
        self.inner.read(k)
    }
    fn apply(&mut self, k: u64, tau: &Joints<2>) {
        self.applied.push((k, *tau));
        self.inner.apply(k, tau);
    }
    fn latest(&self) -> PlantReading<2> {
        self.inner.latest()
    }
    fn place(&mut self, k: u64, state: ArmState<2>, qdd: Joints<2>) -> PlantReading<2> {
        self.inner.place(k, state, qdd)
    }
}

fn logged<L: teleop_common::forces::ExternalTorque<2>>(
    sc: &Scenario,
    role: Role,
    load: L,
) -> Logged<ModelPlant<TwoLinkArm, L, 2>> {
    let me = sc.side_spec(role);
    let inner = ModelPlant::new(TwoLinkArm::new(me.arm), load, sc.timing, me.initial);
    Logged { inner, reads: Vec::new(), applied: Vec::new() }
}

#[test]
fn a_side_reads_its_plant_and_applies_the_limited_torque_once_a_tick_and_nothing_else_changes() {
    // The seam (MODEL §7 steps 1 and 5): a plant seen through a wrapper gives
    // the built-in run bit for bit, through a NaN that faults the master (its
    // state replaced through `place`) and the torque limit.
    let toml = "duration_s = 3.0\n[safety]\nmax_torque_nm = 10.0\n\
        [[faults]]\nat_s = 2.0\nkind = \"nan\"\ntarget = \"master\"\n";
    let sc = Scenario::from_toml_str(toml, "<test>", std::path::Path::new(".")).expect("scenario");
    let (m_ref, s_ref, _) = run(&sc);
    let master = sc.side_with_plant(
        Role::Master,
        logged(&sc, Role::Master, ScriptedOperator::new(sc.human.clone())),
        ReleaseHand,
    );
    let slave = sc.side_with_plant(
        Role::Slave,
        logged(&sc, Role::Slave, ModelledEnvironment::new(sc.environment)),
        DampedBrake::from(&sc.safety),
    );
    let mut sim = sc.simulation_of(master, slave);
    let (mut ms, mut ss) = (Vec::new(), Vec::new());
    sim.run(sc.ticks(), |m, s| {
        ms.push(m.record);
        ss.push(s.record);
    });
    assert_eq!(ms, m_ref, "master through the seam");
    assert_eq!(ss, s_ref, "slave through the seam");
    assert!(
        ms.iter().any(|r| r.mode == teleop_common::safety::Mode::Faulted),
        "the drill faulted the master"
    );
    assert!(ms.iter().any(|r| r.tau.iter().any(|t| t.abs() == 10.0)), "the limit acted");
    for (plant, records) in [(&sim.master().plant().reads, &ms), (&sim.slave().plant().reads, &ss)] {
        assert_eq!(*plant, (0..sc.ticks()).collect::<Vec<_>>(), "one read a tick, in order");
        assert_eq!(records.len() as u64, sc.ticks());
    }
    for (plant, records) in [(&sim.master().plant().applied, &ms), (&sim.slave().plant().applied, &ss)] {
        let applied: Vec<(u64, Joints<2>)> = records.iter().map(|r| (r.k, r.tau)).collect();
        assert_eq!(*plant, applied, "the recorded (limited) torque is what the plant got, once a tick");
    }
}
