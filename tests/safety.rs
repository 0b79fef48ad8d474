//! The safety layer in virtual time (MODEL §7a): the watchdog, the safe states,
//! the bumpless resume and the guards, driven by `[[faults]]` drills through the
//! very simulation `teleop sim` runs (and `teleop run --clock virtual` matches
//! bit for bit, tests/runtime.rs). Every assertion is one the issue names: the
//! survivors enter their safe state within `link_timeout_ms` plus two periods
//! of the last good sample's due time, no applied torque exceeds
//! `max_torque_nm`, nothing non-finite is published or recorded, and outside
//! plain tracking the torque never changes faster than the rate limit.

use std::path::Path;

use teleop_common::safety::{EventKind, LossCause, Mode, Quantity, SideState};
use teleop_common::scenario::Scenario;
use teleop_common::tick::TickOutput;

const MS: u64 = 1_000_000;

/// Every tick of both sides of `toml` (the paper's scenario plus these keys).
fn run(toml: &str) -> (Scenario, Vec<(TickOutput<2>, TickOutput<2>)>) {
    let sc = Scenario::from_toml_str(toml, "<test>", Path::new(".")).expect("valid scenario");
    let mut sim = teleop_launch::simulate::simulation(&sc);
    let mut out = Vec::with_capacity(sc.ticks() as usize);
    sim.run(sc.ticks(), |m, s| out.push((*m, *s)));
    (sc, out)
}

fn events(outs: &[TickOutput<2>]) -> Vec<(u64, EventKind)> {
    outs.iter().flat_map(|o| o.record.events.iter().map(|e| (e.k, e.kind))).collect()
}

/// The guarantees every drill checks on one side.
fn assert_guarantees(sc: &Scenario, outs: &[TickOutput<2>], name: &str) {
    let limit = sc.safety.max_torque_nm;
    let step = sc.safety.max_torque_rate_nm_per_s / sc.timing.rate_hz;
    for w in outs.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for o in [a, b] {
            assert!(o.sample.is_finite(), "{name}: tick {}: non-finite sample {:?}", o.record.k, o.sample);
            let r = &o.record;
            for v in [&r.q, &r.qd, &r.qdd, &r.tau, &r.e, &r.ed] {
                assert!(v.iter().all(|x| x.is_finite()), "{name}: tick {}: non-finite record", r.k);
            }
            assert!(
                r.tau.iter().all(|t| t.abs() <= limit),
                "{name}: tick {}: tau {} over the limit",
                r.k,
                r.tau
            );
        }
        // Outside plain tracking (safe state, resuming) the torque is rate-limited.
        if b.record.mode != Mode::Tracking || (a.record.mode == Mode::Resuming) {
            for j in 0..2 {
                let d = (b.record.tau[j] - a.record.tau[j]).abs();
                assert!(
                    d <= step + 1e-9,
                    "{name}: tick {}: torque jumped {d} N m in {:?}",
                    b.record.k,
                    b.record.mode
                );
            }
        }
    }
}

#[test]
fn a_blackout_of_each_direction_is_caught_within_the_timeout_and_resumes_bumplessly() {
    for (target, receiver) in [("m2s", 1usize), ("s2m", 0usize)] {
        let (sc, out) = run(&format!(
            "duration_s = 6.0\n[[faults]]\nat_s = 2.0\nkind = \"blackout\"\nduration_s = 1.0\ntarget = \"{target}\"\n"
        ));
        let side: Vec<TickOutput<2>> = out.iter().map(|(m, s)| if receiver == 0 { *m } else { *s }).collect();
        let other: Vec<TickOutput<2>> =
            out.iter().map(|(m, s)| if receiver == 0 { *s } else { *m }).collect();
        let ev = events(&side);
        // The last good sample was sent at tick 1999 and was due 600 ms later.
        let last_good_due_ms = 1999 + 600;
        let timeout_ms = sc.safety.link_timeout_ms as u64;
        let (k_lost, latency) = ev
            .iter()
            .find_map(|(k, e)| match e {
                EventKind::LinkLost { cause: LossCause::Timeout, latency_ns } => Some((*k, *latency_ns)),
                _ => None,
            })
            .unwrap_or_else(|| panic!("{target}: no link loss in {ev:?}"));
        assert!(k_lost > last_good_due_ms, "{target}: lost at {k_lost}, before the stale period");
        assert!(k_lost <= last_good_due_ms + timeout_ms + 2, "{target}: lost at {k_lost}: too late");
        assert!(latency <= (timeout_ms + 2) * MS, "{target}: latency {latency} ns");
        // Fresh samples again from 3.6 s (sent at 3.0): tracking after resume_after_ms.
        let k_resumed = ev
            .iter()
            .find_map(|(k, e)| matches!(e, EventKind::Resumed { .. }).then_some(*k))
            .unwrap_or_else(|| panic!("{target}: never resumed: {ev:?}"));
        assert_eq!(k_resumed, 3600 + sc.safety.resume_after_ms as u64, "{target}");
        assert!(side[k_resumed as usize + 200].record.mode == Mode::Tracking, "{target}: not tracking again");
        // The samples say what the side did; the other side never lost its link.
        assert_eq!(side[k_lost as usize].sample.state, SideState::LinkLost);
        assert_eq!(side[k_resumed as usize].sample.state, SideState::Tracking);
        assert!(events(&other).is_empty(), "{target}: the peer had events {:?}", events(&other));
        assert_guarantees(&sc, &side, target);
        assert_guarantees(&sc, &other, target);
        // Safe states: the slave holds where it was (braked), the master lets go
        // of the operator's hand (its torque ramps to exactly zero).
        let lost: Vec<&TickOutput<2>> = side.iter().filter(|o| o.record.mode == Mode::LinkLost).collect();
        if receiver == 1 {
            let hold = lost[0].record.q;
            let drift = lost.iter().map(|o| (o.record.q - hold).abs().max()).fold(0.0, f64::max);
            assert!(drift < 0.05, "the braked slave drifted {drift} rad");
        } else {
            let released = lost.iter().position(|o| o.record.tau.iter().all(|t| *t == 0.0));
            let t0 = lost[0].record.tau.abs().max();
            let ramp_ticks = (t0 / (sc.safety.max_torque_rate_nm_per_s / 1000.0)).ceil() as usize + 1;
            assert!(released.is_some_and(|i| i <= ramp_ticks), "master torque not released: {released:?}");
        }
    }
}

#[test]
fn a_backlog_released_by_a_thawed_channel_is_not_acted_on_as_fresh() {
    let (sc, out) = run(
        "duration_s = 6.0\n[[faults]]\nat_s = 2.0\nkind = \"freeze\"\nduration_s = 0.5\ntarget = \"channel\"\n",
    );
    for (name, side) in [
        ("master", out.iter().map(|(m, _)| *m).collect::<Vec<_>>()),
        ("slave", out.iter().map(|(_, s)| *s).collect()),
    ] {
        let ev = events(&side);
        let lost = ev.iter().find_map(|(k, e)| matches!(e, EventKind::LinkLost { .. }).then_some(*k));
        let resumed = ev.iter().find_map(|(k, e)| matches!(e, EventKind::Resumed { .. }).then_some(*k));
        // Nothing released from 2.0 s: the freshest was due at tick 1999, so the
        // link is lost at the first tick more than 50 ms past it; at 2.5 s the
        // backlog comes in a burst and only fresh samples for 100 ms bring it back.
        assert_eq!(lost, Some(1999 + 51), "{name}: {ev:?}");
        assert_eq!(resumed, Some(2500 + sc.safety.resume_after_ms as u64), "{name}: {ev:?}");
        // While lost, the controller's error is not what drives the torque.
        assert_guarantees(&sc, &side, name);
    }
}

#[test]
fn a_non_finite_state_faults_the_side_for_good_and_is_never_published() {
    for (target, faulted_is_master) in [("slave", false), ("master", true)] {
        let (sc, out) = run(&format!(
            "duration_s = 5.0\n[[faults]]\nat_s = 2.5\nkind = \"nan\"\ntarget = \"{target}\"\n"
        ));
        let (side, peer): (Vec<_>, Vec<_>) =
            out.iter().map(|(m, s)| if faulted_is_master { (*m, *s) } else { (*s, *m) }).unzip();
        let ev = events(&side);
        assert!(ev.contains(&(2500, EventKind::NonFinite { quantity: Quantity::State })), "{target}: {ev:?}");
        assert!(ev.contains(&(2500, EventKind::Faulted)), "{target}: {ev:?}");
        assert!(
            side[2500..]
                .iter()
                .all(|o| o.record.mode == Mode::Faulted && o.sample.state == SideState::Faulted)
        );
        assert_guarantees(&sc, &side, target);
        // The peer sees the faulted samples after the delay and stops following.
        let pev = events(&peer);
        assert!(
            pev.iter().any(|(k, e)| *k == 3100
                && matches!(e, EventKind::LinkLost { cause: LossCause::PeerNotFollowable, .. })),
            "{target}'s peer: {pev:?}"
        );
        assert_guarantees(&sc, &peer, "peer");
    }
}

#[test]
fn a_frozen_side_is_a_lost_link_for_its_peer_only() {
    let (sc, out) = run(
        "duration_s = 5.0\n[[faults]]\nat_s = 2.0\nkind = \"freeze\"\nduration_s = 0.3\ntarget = \"master\"\n",
    );
    let slave: Vec<_> = out.iter().map(|(_, s)| *s).collect();
    let master: Vec<_> = out.iter().map(|(m, _)| *m).collect();
    let ev = events(&slave);
    // The master's last sample before the freeze (tick 1999) was due at 2599;
    // its first after it (tick 2300) at 2900.
    assert!(ev.iter().any(|(k, e)| *k == 2599 + 51 && matches!(e, EventKind::LinkLost { .. })), "{ev:?}");
    assert!(ev.iter().any(|(k, e)| *k == 2900 + 100 && matches!(e, EventKind::Resumed { .. })), "{ev:?}");
    assert!(events(&master).is_empty());
    assert_guarantees(&sc, &slave, "slave");
}

#[test]
fn the_paper_scenario_never_leaves_tracking() {
    let (_, out) = run("");
    for (m, s) in &out {
        assert_eq!((m.record.mode, s.record.mode), (Mode::Tracking, Mode::Tracking), "tick {}", m.record.k);
        assert!(m.record.events.is_empty() && s.record.events.is_empty());
    }
}

#[test]
fn a_torque_limit_event_marks_where_clamping_starts() {
    let (_, out) = run("[safety]\nmax_torque_nm = 5.0\n");
    let ev = events(&out.iter().map(|(m, _)| *m).collect::<Vec<_>>());
    let first = ev.iter().find(|(_, e)| matches!(e, EventKind::TorqueLimited { .. }));
    match first {
        Some((k, EventKind::TorqueLimited { demanded_nm, .. })) => {
            assert!(demanded_nm.abs() > 5.0, "{demanded_nm}");
            assert_eq!(out[*k as usize].0.record.tau.abs().max(), 5.0);
        }
        other => panic!("no torque_limited event: {other:?}"),
    }
}
