//! The telemetry writer does not inherit its loop's SCHED_FIFO priority or CPU
//! pinning (it would hold off the loop it serves). Where SCHED_FIFO is not
//! permitted the loop thread stays SCHED_OTHER and the test says so; the writer
//! must be SCHED_OTHER either way.
#![allow(unsafe_code)]

use teleop_common::telemetry::{LogHeader, RunEnd, SideEntry};
use teleop_runtime::rt::{RtRequest, apply};
use teleop_runtime::telemetry::TelemetrySink;

/// Scheduling policy (field 41 of /proc/self/task/TID/stat: 0 OTHER, 1 FIFO)
/// of every thread of this process named `name`.
fn policies_of(name: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").expect("tasks") {
        let dir = task.expect("task").path();
        if std::fs::read_to_string(dir.join("comm")).is_ok_and(|c| c.trim() == name) {
            let stat = std::fs::read_to_string(dir.join("stat")).expect("stat");
            let rest = stat.rsplit_once(')').expect("comm").1;
            // Fields after the command name start at field 3.
            let policy = rest.split_whitespace().nth(41 - 3).expect("policy").parse().expect("number");
            out.push(policy);
        }
    }
    out
}

#[test]
fn the_writer_of_a_fifo_loop_runs_sched_other() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("x.tlog");
    std::thread::Builder::new()
        .name("fifo-loop".into())
        .spawn(move || {
            let rt = apply(&RtRequest { fifo_priority: Some(1), cpu: Some(0), ..RtRequest::default() });
            // SAFETY: pid 0 = the calling thread; no pointers.
            let policy = unsafe { nix::libc::sched_getscheduler(0) };
            if rt.fifo_priority.is_some() {
                assert_eq!(policy, nix::libc::SCHED_FIFO, "the loop thread itself is FIFO");
            } else {
                eprintln!("SCHED_FIFO not permitted here: checking only that the writer is SCHED_OTHER");
            }
            let header = LogHeader {
                process: teleop_common::vocab::Process::Master,
                instance: "t".into(),
                rate_hz: 1000.0,
                clock: teleop_common::vocab::ClockMode::Realtime,
                controller: "nftsm".into(),
                scenario: "t".into(),
                realtime: rt.describe(),
                run_id: String::new(),
                release_lead_ns: 0,
            };
            let sink = TelemetrySink::<SideEntry>::spawn(&path, header, 64, None).expect("sink");
            // The writer demotes itself first thing; give it a moment to start.
            let t0 = std::time::Instant::now();
            let mut seen = Vec::new();
            while t0.elapsed() < std::time::Duration::from_secs(5) {
                seen = policies_of("telemetry");
                if !seen.is_empty() && seen.iter().all(|&p| p == 0) {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            assert!(!seen.is_empty(), "no telemetry thread found");
            assert!(seen.iter().all(|&p| p == 0), "writer policies {seen:?} (0 = SCHED_OTHER)");
            sink.finish(SideEntry::End { end: RunEnd::not_started(0), final_q: [0.0; 2] }).expect("finish");
        })
        .expect("spawn")
        .join()
        .expect("the loop thread");
}
