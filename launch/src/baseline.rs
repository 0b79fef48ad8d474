//! `teleop soak --baseline`: cyclictest (Debian rt-tests) with the same period,
//! policy, priority, affinity and memory locking for the same duration, run after
//! the soak on the same machine, and Teleop's wake-latency percentiles as ratios
//! to it.
//!
//! cyclictest runs one thread per Teleop loop (`-t3`), all waking at the same
//! instants (`-d0`): the like-for-like of master, slave and channel sharing the
//! machine's cores, which is the limit the three loops are held to.
//!
//! It also runs verbose (`-v`: one line per wake-up) so that its late wake-ups
//! can be grouped into episodes exactly as Teleop's held ticks are
//! ([`teleop_record::timeliness::stall_episodes`]), and its threads' *late together*
//! episodes compared with Teleop's stalls shared by both sides. The lines are
//! read as they come, never held whole (a 10 min soak at 4 kHz is 7 M of them).

use std::io::Read;
use std::process::{Command, Stdio};

use teleop_record::soak::cyclictest::{
    CyclictestResult, THREADS, late_episodes, parse_histogram, read_output,
};

use crate::cli::RtArgs;

/// `--spin-us` and `--stagger` have no cyclictest counterpart: it always sleeps
/// to the deadline, all threads in phase. It inherits the launcher's timer slack,
/// which [`run`] sets to 1 ns as every Teleop loop does (cyclictest leaves it at
/// SCHED_OTHER's 50 µs otherwise).
pub fn arguments(duration_s: f64, period_us: u64, rt: &RtArgs) -> Vec<String> {
    let loops = ((duration_s * 1e6) / period_us as f64).round().max(1.0) as u64;
    let mut args = vec![
        format!("-t{THREADS}"),
        "-d0".to_string(),
        "-A0".to_string(),
        format!("-i{period_us}"),
        format!("-l{loops}"),
        "-q".into(),
        "-h20000".into(),
        "-v".into(),
    ];
    match rt.rt_priority {
        Some(p) => args.extend(["--policy=fifo".to_string(), format!("-p{p}")]),
        None => args.push("--policy=other".into()),
    }
    if !rt.cpu.is_empty() {
        let mut cpus: Vec<usize> = rt.cpu.clone();
        cpus.sort_unstable();
        cpus.dedup();
        args.push(format!("-a{}", cpus.iter().map(ToString::to_string).collect::<Vec<_>>().join(",")));
    }
    if rt.mlock {
        args.push("-m".into());
    }
    // cyclictest holds /dev/cpu_dma_latency at 0 µs unless told another bound,
    // as Teleop does by default; it cannot be told to leave it alone.
    if let Some(teleop_runtime::rt::DmaLatency::Us(us)) = rt.cpu_dma_latency
        && us != 0
    {
        args.push(format!("--latency={us}"));
    }
    args
}

/// Runs cyclictest with [`arguments`]. `Err` says why it could not run, with how
/// to install it when it is missing.
pub fn run(duration_s: f64, period_us: u64, rt: &RtArgs) -> Result<CyclictestResult, String> {
    let args = arguments(duration_s, period_us, rt);
    // Inherited across fork and exec: cyclictest's threads get the same 1 ns
    // slack as Teleop's loops.
    let _ = teleop_runtime::clock::minimise_timer_slack();
    let command = format!("cyclictest {}", args.join(" "));
    let mut child =
        Command::new("cyclictest").args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                "cyclictest not found: install it with `apt-get install rt-tests` (Debian/Ubuntu); continuing without the baseline".to_string()
            } else {
                format!("cyclictest could not start ({e}); continuing without the baseline")
            }
        })?;
    let stderr = child.stderr.take().map(|mut e| {
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = e.read_to_string(&mut text);
            text
        })
    });
    let read = child.stdout.take().map(|o| read_output(o, period_us));
    let _ = child.wait();
    let stderr = stderr.and_then(|h| h.join().ok()).unwrap_or_default();
    let (text, late) = match read {
        Some(Ok(r)) => r,
        Some(Err(e)) => {
            return Err(format!(
                "{command}: reading its output failed ({e}); continuing without the baseline"
            ));
        }
        None => (String::new(), None),
    };
    let mut r = parse_histogram(&text, &command).ok_or_else(|| {
        format!("{command} produced no histogram ({}); continuing without the baseline", stderr.trim())
    })?;
    r.count_late(period_us);
    let gap_cycles = (teleop_record::timeliness::EPISODE_GAP_S * 1e6 / period_us as f64).ceil() as u64;
    r.late_episodes = late.map(|late| late_episodes(late, gap_cycles));
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_threads_on_the_runs_cpus_with_its_policy_and_locking() {
        let rt = RtArgs {
            rt_priority: Some(80),
            cpu: vec![1, 0, 1],
            mlock: true,
            spin_us: Some(30),
            stagger: true,
            release_lead_us: Some(500),
            cpu_dma_latency: Some(teleop_runtime::rt::DmaLatency::Us(5)),
        };
        let a = arguments(600.0, 250, &rt).join(" ");
        assert_eq!(a, "-t3 -d0 -A0 -i250 -l2400000 -q -h20000 -v --policy=fifo -p80 -a0,1 -m --latency=5");
        let a = arguments(2.0, 1000, &RtArgs::default()).join(" ");
        assert_eq!(a, "-t3 -d0 -A0 -i1000 -l2000 -q -h20000 -v --policy=other");
    }
}
