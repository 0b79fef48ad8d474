//! What a tap makes of a live run: per side the latest state, the errors
//! against the remote sample the side has, recent history, how late it
//! publishes and how many ticks it held; per direction the achieved delays,
//! the samples lost and the profile in force. `teleop watch` draws it and
//! `teleop run` prints its one-line status from it.
//!
//! Everything comes off the wire (docs/WIRE.md): the error `e = q_remote -
//! q_own` (the sign of `master.csv`'s `e`) uses the freshest remote sample the
//! channel released to the side, so it is the side's error up to the few
//! milliseconds between a release and the side's next tick. "Publish latency"
//! is `publish_ns - tick_mono_ns`: the tick's wake-up latency plus its
//! compute time (the wake latency alone is in the side's log).

use std::collections::VecDeque;

use teleop_common::vocab::Direction;
use teleop_runtime::tap::{Seen, Stream};
use teleop_runtime::wire::{Control, Status, WireSample};

/// Samples of history kept per side and direction (the widest window drawn).
pub const HISTORY: usize = 20_000;

/// One published sample in a side's history: `(t_s, q, e, tau)`.
pub type HistoryPoint = (f64, [f64; 2], [f64; 2], [f64; 2]);

/// One side as the tap sees it.
#[derive(Debug, Clone, Default)]
pub struct SideView {
    /// The side's last published sample.
    pub latest: Option<WireSample>,
    /// The freshest remote sample released to it.
    pub remote: Option<WireSample>,
    /// `(t_s, q, e, tau)` of its published samples, oldest first.
    pub history: VecDeque<HistoryPoint>,
    /// `publish_ns - tick_mono_ns` of its recent samples (µs).
    pub publish_latency_us: VecDeque<f64>,
    /// Ticks it did not publish (gaps in its sequence: held ticks, a frozen
    /// or restarted process).
    pub unpublished: u64,
    /// Samples seen.
    pub samples: u64,
}

impl SideView {
    /// `e = q_remote - q_own` at the latest sample, per joint (rad).
    pub fn error(&self) -> Option<[f64; 2]> {
        let (own, remote) = (self.latest?, self.remote?);
        Some([remote.q[0] - own.q[0], remote.q[1] - own.q[1]])
    }

    /// The largest |e| over the joints now (rad).
    pub fn max_abs_error(&self) -> Option<f64> {
        self.error().map(|e| e[0].abs().max(e[1].abs()))
    }

    /// The side's state name (`tracking`, `link_lost`, `faulted`, `stopped`).
    pub fn state(&self) -> &'static str {
        self.latest.map_or("waiting", |s| teleop_common::safety::SideState::from_code(s.state).name())
    }

    /// The 99th percentile of the recent publish latencies (µs).
    pub fn publish_latency_p99_us(&self) -> Option<f64> {
        quantile(&self.publish_latency_us, 0.99)
    }
}

/// One direction through the channel as the tap sees it.
#[derive(Debug, Clone, Default)]
pub struct DirectionView {
    /// `(t_s sent, delay_ms)` of recent releases, oldest first.
    pub delays: VecDeque<(f64, f64)>,
    /// Samples released.
    pub released: u64,
    /// Sequence numbers never released (lost by the profile, dropped by a
    /// drill, or not published), counted from the gaps.
    pub missing: u64,
    /// The last sequence number released.
    pub last_seq: Option<u64>,
}

impl DirectionView {
    /// The latest achieved delay (ms).
    pub fn delay_ms(&self) -> Option<f64> {
        self.delays.back().map(|d| d.1)
    }

    /// The 99th percentile of the recent delays (ms).
    pub fn delay_p99_ms(&self) -> Option<f64> {
        let v: VecDeque<f64> = self.delays.iter().map(|d| d.1).collect();
        quantile(&v, 0.99)
    }
}

fn quantile(v: &VecDeque<f64>, q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f64> = v.iter().copied().collect();
    s.sort_by(f64::total_cmp);
    let i = ((s.len() as f64 * q).ceil() as usize).clamp(1, s.len()) - 1;
    Some(s[i])
}

fn push_bounded<T>(q: &mut VecDeque<T>, x: T) {
    if q.len() == HISTORY {
        q.pop_front();
    }
    q.push_back(x);
}

/// The run as a tap sees it.
#[derive(Debug, Clone, Default)]
pub struct LiveState {
    /// Tick 0's time (ns), from the START command.
    pub epoch_ns: Option<u64>,
    /// The tick period (ns), from consecutive samples.
    pub period_ns: Option<u64>,
    /// The master.
    pub master: SideView,
    /// The slave.
    pub slave: SideView,
    /// Master → slave.
    pub m2s: DirectionView,
    /// Slave → master.
    pub s2m: DirectionView,
    /// Processes that said DONE (`true`) or STOPPED (`false`), by status code.
    pub ended: [Option<bool>; 3],
    /// The profile in force per direction and its first tick, as the channel
    /// announced it, by [`Direction`] index.
    pub profiles: [Option<String>; 2],
}

impl LiveState {
    /// Run time of a sample (s since tick 0).
    pub fn t_s(&self, s: &WireSample) -> f64 {
        match (self.epoch_ns, self.period_ns) {
            (Some(e), _) => (s.tick_mono_ns as f64 - e as f64) / 1e9,
            (None, Some(p)) => s.seq as f64 * p as f64 / 1e9,
            (None, None) => 0.0,
        }
    }

    /// The latest run time seen (s).
    pub fn now_s(&self) -> Option<f64> {
        [self.master.latest, self.slave.latest].iter().flatten().map(|s| self.t_s(s)).reduce(f64::max)
    }

    /// True once a sample came.
    pub fn started(&self) -> bool {
        self.master.samples + self.slave.samples > 0
    }

    /// True once both sides ended.
    pub fn ended(&self) -> bool {
        self.ended[0].is_some() && self.ended[1].is_some()
    }

    /// The direction's view.
    pub fn direction(&self, d: Direction) -> &DirectionView {
        match d {
            Direction::MasterToSlave => &self.m2s,
            Direction::SlaveToMaster => &self.s2m,
        }
    }

    /// Takes one thing the tap saw.
    pub fn observe(&mut self, seen: Seen) {
        match seen {
            Seen::Control(c) if c.command == Control::START => {
                // A new run: forget the last one, but not a profiles
                // announcement that arrived just before this START (the two
                // services are not ordered; a new run's channel announces
                // its profiles anew in any case).
                let profiles = std::mem::take(&mut self.profiles);
                *self = LiveState { epoch_ns: Some(c.epoch_ns), profiles, ..Default::default() };
            }
            Seen::Control(_) => {}
            Seen::Status(s) => {
                if (1..=3).contains(&s.process) && (s.state == Status::DONE || s.state == Status::STOPPED) {
                    self.ended[s.process as usize - 1] = Some(s.state == Status::DONE);
                }
            }
            Seen::Sample(stream, s) => self.sample(stream, s),
            Seen::Profiles(p) => {
                for d in Direction::ALL {
                    let (from_seq, name) = p.get(d);
                    self.profiles[d as usize] = Some(format!("{name} (from tick {from_seq})"));
                }
            }
        }
    }

    fn sample(&mut self, stream: Stream, s: WireSample) {
        match stream {
            Stream::MasterOut | Stream::SlaveOut => {
                if let Some(prev) = self.side(stream).latest
                    && s.seq > prev.seq
                {
                    if self.period_ns.is_none() && s.seq == prev.seq + 1 {
                        self.period_ns = Some(s.tick_mono_ns.saturating_sub(prev.tick_mono_ns).max(1));
                    }
                    self.side_mut(stream).unpublished += s.seq - prev.seq - 1;
                }
                let t = self.t_s(&s);
                let side = self.side_mut(stream);
                side.latest = Some(s);
                side.samples += 1;
                push_bounded(
                    &mut side.publish_latency_us,
                    s.publish_ns.saturating_sub(s.tick_mono_ns) as f64 / 1e3,
                );
                let e = side.error().unwrap_or([f64::NAN; 2]);
                push_bounded(&mut side.history, (t, s.q, e, s.tau));
            }
            Stream::ToSlave | Stream::ToMaster => {
                let t = self.t_s(&s);
                let (dir, side) = if stream == Stream::ToSlave {
                    (&mut self.m2s, &mut self.slave)
                } else {
                    (&mut self.s2m, &mut self.master)
                };
                if side.remote.is_none_or(|r| s.seq > r.seq) {
                    side.remote = Some(s);
                }
                if let Some(last) = dir.last_seq
                    && s.seq > last + 1
                {
                    dir.missing += s.seq - last - 1;
                }
                dir.last_seq = Some(dir.last_seq.map_or(s.seq, |l| l.max(s.seq)));
                dir.released += 1;
                // Usable from its due tick (the channel hands it over early), or
                // from its release if that came later.
                let usable_ns = s.release_ns.max(s.due_ns);
                push_bounded(&mut dir.delays, (t, usable_ns.saturating_sub(s.tick_mono_ns) as f64 / 1e6));
            }
        }
    }

    fn side(&self, stream: Stream) -> &SideView {
        if stream == Stream::MasterOut { &self.master } else { &self.slave }
    }

    fn side_mut(&mut self, stream: Stream) -> &mut SideView {
        if stream == Stream::MasterOut { &mut self.master } else { &mut self.slave }
    }

    /// The one-line status `teleop run` prints on a terminal.
    pub fn status_line(&self) -> String {
        let Some(t) = self.now_s() else { return "waiting for the first samples".into() };
        let err = |s: &SideView| s.max_abs_error().map_or("-".into(), |e| format!("{e:.4}"));
        let delay = |d: &DirectionView| d.delay_ms().map_or("-".into(), |x| format!("{x:.1} ms"));
        format!(
            "t {t:7.3} s | master {} max|e| {} rad | slave {} max|e| {} rad | m2s {} s2m {} | missing {}/{}",
            self.master.state(),
            err(&self.master),
            self.slave.state(),
            err(&self.slave),
            delay(&self.m2s),
            delay(&self.s2m),
            self.m2s.missing,
            self.s2m.missing,
        )
    }
}

/// `teleop run`'s live status: a tap polled by the supervisor, a line
/// redrawn on stderr five times a second.
#[derive(Debug)]
pub struct LiveStatus {
    instance: String,
    tap: Option<teleop_runtime::tap::Tap>,
    state: LiveState,
    last: Option<std::time::Instant>,
    failed: bool,
}

impl LiveStatus {
    /// A status for `instance` (the tap attaches once the run's services exist).
    pub fn new(instance: &str) -> Self {
        Self { instance: instance.into(), tap: None, state: LiveState::default(), last: None, failed: false }
    }

    /// Reads what came and redraws the line if it is time.
    pub fn poll(&mut self) {
        if self.failed {
            return;
        }
        if self.tap.is_none() {
            match teleop_runtime::tap::Tap::new(&self.instance, "tap.launch-status") {
                Ok(t) => self.tap = Some(t),
                Err(_) => {
                    self.failed = true;
                    return;
                }
            }
        }
        let Some(tap) = self.tap.as_mut() else { return };
        let state = &mut self.state;
        if tap.attach().is_err() || tap.poll(|seen| state.observe(seen)).is_err() {
            // The status is a convenience: a failure ends it, never the run.
            self.failed = true;
            crate::console::status_clear();
            return;
        }
        if self.last.is_none_or(|l| l.elapsed() >= std::time::Duration::from_millis(200))
            && self.state.started()
        {
            self.last = Some(std::time::Instant::now());
            crate::console::status(&self.state.status_line());
        }
    }

    /// Removes the line.
    pub fn finish(&mut self) {
        crate::console::status_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, q: [f64; 2], publish_late_ns: u64, release_after_ns: u64) -> WireSample {
        let tick = 1_000_000_000 + seq * 1_000_000;
        WireSample {
            seq,
            tick_mono_ns: tick,
            publish_ns: tick + publish_late_ns,
            release_ns: if release_after_ns > 0 { tick + release_after_ns } else { 0 },
            due_ns: 0,
            state: 0,
            flags: 0,
            q,
            qd: [0.0; 2],
            qdd: [0.0; 2],
            tau: [1.0, -1.0],
        }
    }

    #[test]
    fn errors_delays_gaps_and_the_end_come_off_the_wire() {
        let mut st = LiveState::default();
        st.observe(Seen::Control(Control { command: Control::START, reserved: 0, epoch_ns: 1_000_000_000 }));
        // The slave's sample 0 released to the master 600 ms later.
        st.observe(Seen::Sample(Stream::ToMaster, sample(0, [0.5, 0.25], 0, 600_000_000)));
        st.observe(Seen::Sample(Stream::MasterOut, sample(0, [0.6, 0.30], 40_000, 0)));
        st.observe(Seen::Sample(Stream::MasterOut, sample(1, [0.6, 0.30], 50_000, 0)));
        // Master ticks 2 and 3 held: not published.
        st.observe(Seen::Sample(Stream::MasterOut, sample(4, [0.7, 0.35], 60_000, 0)));
        let e = st.master.error().expect("error");
        assert!((e[0] - (0.5 - 0.7)).abs() < 1e-12 && (e[1] - (0.25 - 0.35)).abs() < 1e-12, "{e:?}");
        assert_eq!(st.master.unpublished, 2);
        assert_eq!(st.period_ns, Some(1_000_000));
        assert!((st.now_s().unwrap() - 0.004).abs() < 1e-9);
        assert_eq!(st.s2m.delay_ms(), Some(600.0));
        // m2s: 0, then 3 (1 and 2 lost).
        st.observe(Seen::Sample(Stream::ToSlave, sample(0, [0.6, 0.3], 0, 601_000_000)));
        st.observe(Seen::Sample(Stream::ToSlave, sample(3, [0.6, 0.3], 0, 602_000_000)));
        assert_eq!((st.m2s.missing, st.m2s.released), (2, 2));
        assert_eq!(st.master.publish_latency_p99_us(), Some(60.0));
        let line = st.status_line();
        assert!(
            line.contains("master tracking")
                && line.contains("max|e| 0.2000")
                && line.contains("s2m 600.0 ms"),
            "{line}"
        );
        assert!(!st.ended());
        st.observe(Seen::Status(Status { process: 1, state: Status::DONE, pid: 1 }));
        st.observe(Seen::Status(Status { process: 2, state: Status::STOPPED, pid: 2 }));
        assert!(st.ended());
        assert_eq!(st.ended[1], Some(false));
        // The next run's START starts afresh.
        st.observe(Seen::Control(Control { command: Control::START, reserved: 0, epoch_ns: 5 }));
        assert!(!st.started() && !st.ended());
    }
}
