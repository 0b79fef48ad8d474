//! The machine a soak ran on, for `soak.json`: kernel, CPU, cores, the load
//! average before and after, and the other processes that kept it busy during
//! the soak (their CPU time between a snapshot before and one after, from
//! `/proc`). A soak's figures mean little without them.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

/// A process that used at least this share of one core over the soak is listed (%).
pub const BUSY_PERCENT: f64 = 2.0;

/// The host of a soak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HostInfo {
    /// `uname -r`.
    pub kernel: String,
    /// `/proc/cpuinfo`'s first `model name`.
    pub cpu_model: String,
    /// CPUs this process may run on.
    pub cores: usize,
    /// `/proc/loadavg` (1, 5, 15 min) when the soak started.
    pub load_before: [f64; 3],
    /// The same when it ended.
    pub load_after: [f64; 3],
    /// Other processes that used at least [`BUSY_PERCENT`] of a core between
    /// the two, busiest first.
    pub busy_processes: Vec<BusyProcess>,
}

/// One other process busy during the soak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BusyProcess {
    /// Its pid.
    pub pid: u32,
    /// Its name (`/proc/PID/comm`).
    pub name: String,
    /// CPU time it used over the soak, as a share of one core (%).
    pub cpu_percent: f64,
}

/// What is taken before the soak starts.
#[derive(Debug, Clone)]
pub struct Before {
    load: [f64; 3],
    cpu_ticks: HashMap<u32, (String, u64)>,
    at: std::time::Instant,
}

/// Snapshots the host before the soak.
pub fn before() -> Before {
    Before { load: loadavg(), cpu_ticks: cpu_ticks(), at: std::time::Instant::now() }
}

/// The host info, from the snapshot before and one now; the processes in
/// `own` (the launcher itself) are not listed.
pub fn after(b: &Before, own: &[u32]) -> HostInfo {
    let wall_s = b.at.elapsed().as_secs_f64().max(1e-3);
    // /proc counts CPU time in USER_HZ, 100 a second on Linux whatever the kernel's HZ.
    let ticks_per_s = 100.0;
    let now = cpu_ticks();
    let mut busy: Vec<BusyProcess> = now
        .iter()
        .filter(|(pid, _)| !own.contains(pid))
        .filter_map(|(pid, (name, t))| {
            let (_, t0) = b.cpu_ticks.get(pid)?;
            let cpu_percent = 100.0 * t.saturating_sub(*t0) as f64 / ticks_per_s / wall_s;
            (cpu_percent >= BUSY_PERCENT).then(|| BusyProcess { pid: *pid, name: name.clone(), cpu_percent })
        })
        .collect();
    busy.sort_by(|a, b| b.cpu_percent.total_cmp(&a.cpu_percent));
    HostInfo {
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map_or_else(|_| String::new(), |r| r.trim().into()),
        cpu_model: std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|c| {
                c.lines().find_map(|l| {
                    l.strip_prefix("model name").map(|r| r.trim_start_matches([' ', '\t', ':']).to_string())
                })
            })
            .unwrap_or_default(),
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        load_before: b.load,
        load_after: loadavg(),
        busy_processes: busy,
    }
}

fn loadavg() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut it = text.split_whitespace().map(|v| v.parse().unwrap_or(f64::NAN));
    [it.next().unwrap_or(f64::NAN), it.next().unwrap_or(f64::NAN), it.next().unwrap_or(f64::NAN)]
}

/// Every process's name and user + system CPU time (clock ticks).
fn cpu_ticks() -> HashMap<u32, (String, u64)> {
    let mut out = HashMap::new();
    let Ok(dir) = std::fs::read_dir("/proc") else { return out };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else { continue };
        // `pid (comm) state ...`: comm may hold spaces and parentheses.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else { continue };
        let name = stat[open + 1..close].to_string();
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        // Fields after comm: state is 0, utime 11, stime 12.
        let t = |i: usize| fields.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        out.insert(pid, (name, t(11) + t(12)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_process_during_the_soak_is_listed_and_the_host_described() {
        let b = before();
        // This test process spins for 0.4 s of the ~0.4 s between the snapshots.
        let t0 = std::time::Instant::now();
        let mut x = 0u64;
        while t0.elapsed() < std::time::Duration::from_millis(400) {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        let me = std::process::id();
        let h = after(&b, &[]);
        assert!(h.cores >= 1 && !h.kernel.is_empty(), "{h:?}");
        assert!(h.load_before.iter().chain(&h.load_after).all(|l| l.is_finite()), "{h:?}");
        let listed = h.busy_processes.iter().find(|p| p.pid == me).expect("this busy process listed");
        assert!(listed.cpu_percent > 20.0, "{listed:?}");
        assert!(!after(&b, &[me]).busy_processes.iter().any(|p| p.pid == me), "own processes are left out");
    }
}
