//! The virtual-time simulator: MODEL §2/§7 delivery, the paper's result, determinism.

use teleop_common::control::ControllerKind;
use teleop_common::metrics::RunMetrics;
use teleop_common::scenario::Scenario;
use teleop_common::tick::TickRecord;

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
