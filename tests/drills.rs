//! Fault drills on the real binaries in real time (issue 10): SIGKILL, SIGTERM
//! and SIGSTOP of each of the three processes, a 1 s blackout of each
//! direction, a NaN injected into each side. Each asserts what the safety model
//! promises (README "Safety"): the survivors enter their safe state within
//! `link_timeout_ms` plus two periods of the last good sample's due time; no
//! applied torque above `max_torque_nm`; no non-finite value in any recorded
//! (= published) sample; outside plain tracking the torque never changes faster
//! than the rate limit; after a blackout or a restart the run resumes
//! tracking; `summary.json` lists the events and the right outcome; the exit
//! code matches. The drills run one at a time (two cores).

mod support;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use support::{Background, csv_table, instance, read_summary, teleop};
use teleop_common::vocab::Process;
use teleop_record::summary::{EventKind, RunOutcome, SideSafety, Summary};

static REALTIME: Mutex<()> = Mutex::new(());

/// The drills' scenario: 5 s, 100 ms delays each way (defaults otherwise:
/// link_timeout_ms 50, resume_after_ms 100, 1000 N m/s, max_torque_nm 100).
const BASE: &str = "name = \"drill\"\nduration_s = 5.0\n[network]\ntm_s = 0.1\nts_s = 0.1\n";
const TIMEOUT_MS: f64 = 50.0;
const PERIOD_MS: f64 = 1.0;
const STEP_NM: f64 = 1.0;
/// The drills' events of interest start here (s; the drill acts at about 1.5 s).
const DRILL_EVENTS_FROM_S: f64 = 1.2;

struct Drill {
    code: Option<i32>,
    stderr: String,
    out: PathBuf,
    summary: Summary,
}

/// Runs the drill scenario (plus `extra` TOML) in real time; `act` gets the
/// run about 1.5 s after its start.
fn drill(tag: &str, extra: &str, act: impl FnOnce(&mut Background)) -> Drill {
    let tmp = tempfile::tempdir().expect("tmp").keep();
    let sc = tmp.join("drill.toml");
    std::fs::write(&sc, format!("{BASE}{extra}")).expect("write scenario");
    let out = tmp.join("run");
    let mut cmd = teleop();
    cmd.arg("run").arg(&sc).arg("--instance").arg(instance(tag)).arg("--out").arg(&out);
    let mut run = Background::start(cmd);
    run.wait_for_all(&["[slave]", "ready ticks="], Duration::from_secs(20));
    run.wait_for_all(&["[master]", "ready ticks="], Duration::from_secs(20));
    // START goes out once all three are ready, tick 0 100 ms later.
    std::thread::sleep(Duration::from_millis(1600));
    act(&mut run);
    let (status, stderr, _) = run.wait(Duration::from_secs(30));
    let mut summary = read_summary(&out.join("summary.json"));
    // On a loaded machine a side can stall on its own before the drill (its
    // own `link_lost`, cause "stalled", then `resumed`): real, reported, and
    // not what the drill is about. The drill acts 1.5 s in; its assertions
    // concern the events from 1.2 s on.
    for side in [&mut summary.safety.master, &mut summary.safety.slave] {
        side.events.retain(|e| e.t_s >= DRILL_EVENTS_FROM_S);
    }
    Drill { code: status.code(), stderr, out, summary }
}

fn signal(run: &mut Background, process: Process, sig: Signal) {
    let pid = run.pid_of(process.name());
    kill(Pid::from_raw(pid), sig).expect("signal");
}

/// The per-row guarantees of one side's CSV.
fn assert_rows(path: &Path) {
    let (rows, states) = csv_table(path);
    assert!(rows.len() > 1000, "{}: {} rows", path.display(), rows.len());
    for (i, r) in rows.iter().enumerate() {
        assert!(r.iter().all(|x| x.is_finite()), "{}: row {i} not finite: {r:?}", path.display());
        // tau1, tau2 are columns 7 and 8 (t_s, q1, q2, qd1, qd2, qdd1, qdd2, tau1, tau2).
        assert!(r[7].abs() <= 100.0 && r[8].abs() <= 100.0, "{}: row {i} over the limit", path.display());
    }
    for i in 1..rows.len() {
        let consecutive = ((rows[i][0] - rows[i - 1][0]) * 1e3 - PERIOD_MS).abs() < 1e-6;
        let limited = states[i] != "tracking" || states[i - 1] == "resuming";
        if consecutive && limited {
            for c in [7, 8] {
                let d = (rows[i][c] - rows[i - 1][c]).abs();
                assert!(
                    d <= STEP_NM + 1e-9,
                    "{}: t {}: torque jumped {d} N m ({})",
                    path.display(),
                    rows[i][0],
                    states[i]
                );
            }
        }
    }
    assert_eq!(
        states.last().map(String::as_str),
        Some("tracking"),
        "{}: does not end tracking",
        path.display()
    );
}

fn kinds(s: &SideSafety) -> Vec<&str> {
    s.events.iter().map(|e| e.kind.name()).collect()
}

/// A survivor's link loss was declared within the timeout plus two periods of
/// the last good sample's due time (or at once, when the peer's last sample
/// said it was stopping), and the survivor resumed.
fn assert_detected(side: &SideSafety, name: &str) {
    assert_eq!(kinds(side).first(), Some(&"link_lost"), "{name}: {:?}", side.events);
    let told = side.events[0].detail.contains("faulted or stopped");
    match side.max_detection_latency_ms {
        Some(ms) => assert!(
            ms > TIMEOUT_MS && ms <= TIMEOUT_MS + 2.0 * PERIOD_MS,
            "{name}: detection latency {ms} ms"
        ),
        None => assert!(told, "{name}: no timeout detected: {:?}", side.events),
    }
    assert!(kinds(side).contains(&"resumed"), "{name}: never resumed: {:?}", side.events);
}

fn sides(s: &Summary) -> [(&str, &SideSafety); 2] {
    [("master", &s.safety.master), ("slave", &s.safety.slave)]
}

#[test]
fn sigkill_and_sigterm_of_each_process_are_survived_by_a_restart() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    // SIGKILL of each of the three (each restarts its own way); SIGTERM of one
    // side and the channel (the master's SIGTERM is the slave's loop). What the
    // supervisor makes of a STOPPED child that exits, or of a killed one (its
    // restart, its fault, the policy's refusals), its unit tests prove with a
    // fake child set (launch/src/supervise/tests.rs).
    for (sig, processes) in
        [(Signal::SIGKILL, &Process::ALL[..]), (Signal::SIGTERM, &[Process::Slave, Process::Channel][..])]
    {
        for &p in processes {
            let d = drill(&format!("k{}{}", sig as i32, p.name()), "", |run| signal(run, p, sig));
            let what = format!("{sig} of the {p}");
            assert_eq!(d.code, Some(1), "{what}: a restarted fault is still a fault:\n{}", d.stderr);
            assert!(d.stderr.contains(&format!("the {p} process")), "{what}:\n{}", d.stderr);
            assert!(d.stderr.contains("restarted (1 of 3)"), "{what}:\n{}", d.stderr);
            let s = &d.summary;
            assert_eq!(s.outcome, RunOutcome::Faulted, "{what}");
            assert_eq!(s.faults.len(), 1, "{what}: {:?}", s.faults);
            assert_eq!(s.faults[0].process, Some(p), "{what}");
            assert!(s.faults[0].cause.contains("restarted"), "{what}: {:?}", s.faults);
            let t = s.faults[0].t_s.expect("fault time");
            assert!((1.0..3.5).contains(&t), "{what}: fault at {t} s");
            assert!(s.valid_until_s <= t && s.settle_time_s.is_none(), "{what}");
            // The run went on to its end: each side's last tick is the last.
            for csv in ["master.csv", "slave.csv"] {
                let (rows, _) = csv_table(&d.out.join(csv));
                assert_eq!(rows.last().map(|r| r[0]), Some(4.999), "{what}: {csv} ends early");
            }
            for (name, side) in sides(s) {
                if Some(name) == p.role().map(|r| r.name()) {
                    // The restarted side rejoined in its safe state and resumed.
                    assert_eq!(
                        &kinds(side)[..2],
                        ["restarted", "link_lost"],
                        "{what}: {name}: {:?}",
                        side.events
                    );
                    assert!(kinds(side).contains(&"resumed"), "{what}: {name}: {:?}", side.events);
                } else if let Some(role) = p.role() {
                    // The survivor of a dead side: its peer's samples stopped for
                    // as long as the process was down. A restart quicker than the
                    // timeout is no lost link (and must not be one).
                    let ch = s.channel.as_ref().expect("channel");
                    let down_ms =
                        ch[teleop_common::vocab::Direction::from_sender(role)].unpublished_while_down as f64;
                    if down_ms > TIMEOUT_MS + 2.0 * PERIOD_MS || sig == Signal::SIGTERM {
                        assert_detected(side, &format!("{what}: {name} (peer down {down_ms} ms)"));
                    } else if down_ms < TIMEOUT_MS - 2.0 * PERIOD_MS {
                        assert!(
                            side.events.is_empty(),
                            "{what}: {name}: peer down {down_ms} ms: {:?}",
                            side.events
                        );
                    }
                } else {
                    assert_detected(side, &format!("{what}: {name}"));
                }
            }
            for csv in ["master.csv", "slave.csv"] {
                assert_rows(&d.out.join(csv));
            }
            if sig == Signal::SIGKILL && p == Process::Master {
                // After the launcher is gone, `teleop report` reads the same
                // story from the logs: a killed master, restarted.
                let mut c = teleop();
                c.arg("report").arg(&d.out);
                let o = support::run_with_watchdog(c, Duration::from_secs(60));
                assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
                let r = read_summary(&d.out.join("summary.json"));
                assert_eq!(r.outcome, RunOutcome::Faulted);
                assert_eq!(r.faults.len(), 1, "{:?}", r.faults);
                assert!(
                    r.faults[0].cause.contains("killed") && r.faults[0].cause.contains("restarted (1 of 3)")
                );
                assert_eq!(r.safety.master.events, s.safety.master.events);
                assert_eq!(r.safety.slave.events, s.safety.slave.events);
            }
            if let Some(role) = p.role() {
                // It rejoined with its arm where its last recorded sample left it.
                let (rows, _) = csv_table(&d.out.join(format!("{}.csv", role.name())));
                let gap = (1..rows.len())
                    .find(|i| rows[*i][0] - rows[*i - 1][0] > 0.01)
                    .unwrap_or_else(|| panic!("{what}: no gap in {}.csv", role.name()));
                assert_eq!(rows[gap][1..3], rows[gap - 1][1..3], "{what}: q after the restart");
                assert!(d.out.join(format!("{}.r1.tlog", role.name())).exists());
            } else {
                let ch = s.channel.as_ref().expect("channel");
                assert!(d.out.join("channel.r1.tlog").exists());
                // What the dead channel held (100 ms of each direction) is gone, and counted.
                for (dir, c) in ch.iter() {
                    assert!(c.lost_to_channel_restart >= 50, "{what}: {dir}: {}", c.lost_to_channel_restart);
                }
            }
        }
    }
}

#[test]
fn sigstop_of_each_process_for_a_second_is_a_resumed_link_loss() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    for p in Process::ALL {
        // The freeze lasts as long as the test's own thread takes to send
        // SIGCONT (a second asked for; more on a loaded machine, where the
        // realtime loops can starve this thread): measured, not assumed.
        let mut window = None;
        let d = drill(&format!("stop{}", p.name()), "", |run| {
            let stop_sent = Instant::now();
            signal(run, p, Signal::SIGSTOP);
            let stopped = Instant::now();
            std::thread::sleep(Duration::from_secs(1));
            let cont_sent = Instant::now();
            signal(run, p, Signal::SIGCONT);
            let continued = Instant::now();
            window = Some((cont_sent - stopped, continued - stop_sent));
        });
        let (frozen_at_least, frozen_at_most) = window.expect("the drill acted");
        let what = format!("SIGSTOP of the {p}");
        assert_eq!(d.code, Some(0), "{what}:\n{}", d.stderr);
        assert!(d.stderr.contains("warning") && d.stderr.contains("all resumed"), "{what}:\n{}", d.stderr);
        let s = &d.summary;
        assert_eq!(s.outcome, RunOutcome::Completed, "{what}: {:?}", s.faults);
        for (name, side) in sides(s) {
            if Some(name) == p.role().map(|r| r.name()) {
                // The frozen side itself: its drive fell back to the safe state
                // after the timeout, then it resumed.
                assert!(
                    side.events.iter().any(|e| e.detail.contains("stalled")),
                    "{what}: {:?}",
                    side.events
                );
                assert!(kinds(side).contains(&"resumed"), "{what}: {:?}", side.events);
                // Every tick has a row, the ~1000 it held included (marked).
                let (rows, _) = csv_table(&d.out.join(format!("{name}.csv")));
                assert_eq!(rows.len(), 5000, "{what}: {name}.csv rows");
                assert!(
                    rows.windows(2).all(|w| ((w[1][0] - w[0][0]) * 1e3 - PERIOD_MS).abs() < 1e-6),
                    "{what}"
                );
                // The freeze is one run of held rows, a row a period: at least
                // the time it surely was frozen. At most that plus what a
                // loaded machine adds: the resumed process may wait for a CPU
                // after SIGCONT (still held), and later ticks it misses on a
                // busy machine are held too, each legitimately (a CI run saw
                // 1147 held rows after a freeze of 1.0001 s); 500 ms of slack
                // still catches rows marked held that were computed.
                let flags: Vec<bool> = rows.iter().map(|r| r[r.len() - 1] == 1.0).collect();
                let held = flags.iter().filter(|h| **h).count() as f64;
                let longest_run = flags.split(|h| !*h).map(<[bool]>::len).max().unwrap_or(0) as f64;
                let least = (frozen_at_least.as_secs_f64() * 1e3 / PERIOD_MS).floor() - 2.0;
                let most = (frozen_at_most.as_secs_f64() * 1e3 / PERIOD_MS).ceil() + 500.0;
                assert!(
                    longest_run >= least && held <= most,
                    "{what}: {held} held rows, the longest run {longest_run}, frozen {frozen_at_least:?}..{frozen_at_most:?}"
                );
            } else {
                assert_detected(side, &format!("{what}: {name}"));
                assert!(side.time_in_safe_state_s > 0.9, "{what}: {name}: {}", side.time_in_safe_state_s);
            }
        }
        for csv in ["master.csv", "slave.csv"] {
            assert_rows(&d.out.join(csv));
        }
    }
}

#[test]
fn a_blackout_of_each_direction_is_detected_in_time_and_resumed() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    for (dir, receiver) in [("m2s", "slave"), ("s2m", "master")] {
        let fault =
            format!("[[faults]]\nat_s = 1.5\nkind = \"blackout\"\nduration_s = 1.0\ntarget = \"{dir}\"\n");
        let d = drill(&format!("bo{dir}"), &fault, |_| {});
        assert_eq!(d.code, Some(0), "{dir}:\n{}", d.stderr);
        assert!(d.stderr.contains("warning"), "{dir}:\n{}", d.stderr);
        let s = &d.summary;
        assert_eq!(s.outcome, RunOutcome::Completed);
        for (name, side) in sides(s) {
            if name == receiver {
                assert_detected(side, &format!("{dir}: {name}"));
                assert_eq!(kinds(side), ["link_lost", "resumed"], "{dir}: {name}");
                let lost = side.events[0].t_s;
                // The last good sample was sent at tick 1499, due 100 ms later.
                let due = 1.599;
                assert!(
                    lost > due + TIMEOUT_MS / 1e3
                        && lost <= due + (TIMEOUT_MS + 2.0 * PERIOD_MS) / 1e3 + 1e-9,
                    "{dir}: lost at {lost}"
                );
            } else {
                assert!(side.events.is_empty(), "{dir}: {name}: {:?}", side.events);
            }
        }
        let c = &s.channel.as_ref().expect("channel")[if dir == "m2s" {
            teleop_common::vocab::Direction::MasterToSlave
        } else {
            teleop_common::vocab::Direction::SlaveToMaster
        }];
        // 1 s of samples at 1 kHz, less any tick the sender held (a loaded
        // machine: a held tick publishes nothing).
        assert!(
            c.dropped_by_drill <= 1001 && c.dropped_by_drill + c.held_by_sender >= 999,
            "{dir}: dropped {}, held {}",
            c.dropped_by_drill,
            c.held_by_sender
        );
        assert_eq!(c.lost_in_transport, 0, "{dir}: the blackout is not transport loss");
        for csv in ["master.csv", "slave.csv"] {
            assert_rows(&d.out.join(csv));
        }
    }
}

#[test]
fn a_nan_in_each_side_faults_it_and_nothing_non_finite_leaves_it() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    for target in ["master", "slave"] {
        let fault = format!("[[faults]]\nat_s = 1.5\nkind = \"nan\"\ntarget = \"{target}\"\n");
        let d = drill(&format!("nan{target}"), &fault, |_| {});
        assert_eq!(d.code, Some(1), "{target}:\n{}", d.stderr);
        assert!(d.stderr.contains("non-finite"), "{target}:\n{}", d.stderr);
        let s = &d.summary;
        assert_eq!(s.outcome, RunOutcome::Faulted);
        assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
        assert_eq!(s.faults[0].t_s, Some(1.5));
        assert_eq!(s.valid_until_s, 1.5);
        for (name, side) in sides(s) {
            if name == target {
                assert_eq!(&kinds(side)[..2], ["non_finite", "faulted"], "{target}: {:?}", side.events);
                assert_eq!(side.timeline.last().map(|m| m.mode), Some(teleop_common::safety::Mode::Faulted));
            } else {
                // The peer sees faulted samples 100 ms later and stops following.
                assert!(
                    side.events.iter().any(|e| e.kind == EventKind::LinkLost && e.detail.contains("faulted")),
                    "{target}'s peer: {:?}",
                    side.events
                );
            }
        }
        // No non-finite value in any recorded sample; the faulted side's torque
        // is rate-limited to its safe state.
        for csv in ["master.csv", "slave.csv"] {
            let (rows, states) = csv_table(&d.out.join(csv));
            assert!(rows.iter().all(|r| r.iter().all(|x| x.is_finite())), "{csv}");
            for i in 1..rows.len() {
                if states[i] == "faulted" && (rows[i][0] - rows[i - 1][0] - 1e-3).abs() < 1e-9 {
                    for c in [7, 8] {
                        assert!(
                            (rows[i][c] - rows[i - 1][c]).abs() <= STEP_NM + 1e-9,
                            "{csv}: t {}",
                            rows[i][0]
                        );
                    }
                }
            }
        }
    }
}

/// A side whose first tick comes late (a slow start-up: here the slave stopped
/// between START and tick 0) still has a row for every tick: the first tick
/// runs late, the periods it overran are held from the next tick on, each with
/// its row (a late first tick used to leave them out of the CSV).
#[test]
fn a_late_first_tick_keeps_every_row() {
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("late.toml");
    std::fs::write(&sc, BASE).expect("write scenario");
    let out = tmp.path().join("run");
    let mut cmd = teleop();
    cmd.arg("run").arg(&sc).arg("--instance").arg(instance("late")).arg("--out").arg(&out);
    let mut run = Background::start(cmd);
    let pid = run.pid_of("slave");
    // START goes out with tick 0 due 100 ms later: stop the slave before it.
    run.wait_for_line("[launch] start: tick 0", Duration::from_secs(20));
    let stopped = Instant::now();
    kill(Pid::from_raw(pid), Signal::SIGSTOP).expect("SIGSTOP");
    std::thread::sleep(Duration::from_millis(500));
    kill(Pid::from_raw(pid), Signal::SIGCONT).expect("SIGCONT");
    // How long the slave was stopped, as this test saw it (a loaded machine
    // makes the sleep longer).
    let stop_ms = stopped.elapsed().as_secs_f64() * 1e3;
    let (status, stderr, _) = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(0), "{stderr}");
    for side in ["master", "slave"] {
        let (rows, _) = csv_table(&out.join(format!("{side}.csv")));
        assert_eq!(rows.len(), 5000, "{side}.csv: a row for every tick");
        assert_rows(&out.join(format!("{side}.csv")));
    }
    let (rows, _) = csv_table(&out.join("slave.csv"));
    let held: Vec<usize> = (0..rows.len()).filter(|&i| rows[i][rows[i].len() - 1] == 1.0).collect();
    assert_eq!(held.first(), Some(&1), "the slave's first tick ran late, the next ones were held");
    // Tick 0 was due at most 100 ms after the stop (START's margin) and the
    // slave resumed after the stop ended (plus its wake-up on a loaded CPU, at
    // most 50 ms here): the held periods are the stop, less up to 100 ms, less
    // two periods (the late tick 0 itself is run, not held, and the whole
    // periods missed are floored), less the time this test's SIGCONT took to
    // return after the slave was running again (`stop_ms` ends after it; up to
    // a few ms on a loaded machine: one run saw 399 held for 501.x ms).
    let n = held.len() as f64;
    assert!(n >= stop_ms - 105.0 && n <= stop_ms + 50.0, "{n} held rows for a stop of {stop_ms:.0} ms");
    let j = read_summary(&out.join("summary.json"));
    let logged = j.timing.as_ref().expect("timing").slave.ticks_held.expect("ticks held");
    assert_eq!(logged as usize, held.len(), "the log's held count and the CSV's held rows");
}

#[test]
fn a_channel_frozen_past_the_end_ends_with_the_run_and_nothing_is_called_resumed() {
    // Issue 22: a realtime freeze of the channel longer than the run made the
    // run last until the freeze ended and claimed every sample delivered.
    let _serial = REALTIME.lock().unwrap_or_else(|e| e.into_inner());
    let started = Instant::now();
    let fault = "[[faults]]\nat_s = 3.0\nkind = \"freeze\"\nduration_s = 30.0\ntarget = \"channel\"\n";
    let d = drill("frz-end", fault, |_| {});
    let took = started.elapsed();
    // The 5 s run, not the 30 s freeze (start-up and the drill's own waits
    // included; a loaded machine takes longer, never 30 s).
    assert!(took < Duration::from_secs(20), "the run lasted {took:?}:\n{}", d.stderr);
    assert_eq!(d.code, Some(4), "both sides end in link_lost:\n{}", d.stderr);
    assert!(d.stderr.contains("never resumed") && !d.stderr.contains("all resumed"), "{}", d.stderr);
    let s = &d.summary;
    assert_eq!(s.outcome, RunOutcome::Completed, "{:?}", s.faults);
    for (name, side) in sides(s) {
        assert_eq!(side.ended_in, teleop_common::safety::Mode::LinkLost, "{name}");
    }
    // Every sample accounted for: what the frozen channel held is undelivered.
    for (dir, c) in s.channel.as_ref().expect("channel").iter() {
        // Two seconds frozen at 1 kHz: what was sent then is held, less the
        // ticks a loaded sender held (they publish nothing).
        assert!(
            c.undelivered_at_end + c.held_by_sender >= 1900,
            "{dir}: {} undelivered, {} held by the sender",
            c.undelivered_at_end,
            c.held_by_sender
        );
        assert_eq!(c.samples_in, c.samples_out + c.undelivered_at_end, "{dir}: {c:?}");
        assert_eq!(c.dropped_queue_full, 0, "{dir}");
    }
}
