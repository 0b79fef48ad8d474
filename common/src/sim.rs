//! Both sides in one process, in virtual time (MODEL §2, §7): the reference run.
//!
//! At tick `k` each side sees the remote sample published at tick `k - d`, with
//! `d = round(T / dt)` for its direction, and MODEL §2's initial history while
//! `k < d`. Both sides compute tick `k` at the same instant, so a sample cannot be
//! seen in the tick that publishes it: a delay shorter than half a tick is taken as
//! one tick (`d >= 1`), which is also what a real channel delivers.

use crate::control::Role;
use crate::plant::Arm;
use crate::tick::{Sample, Side, TickOutput, Timing};

/// The number of ticks a sample is held for a delay `delay_s`: `max(1, round(T/dt))`.
pub fn delay_ticks(delay_s: f64, timing: &Timing) -> usize {
    ((delay_s * timing.rate_hz).round() as usize).max(1)
}

/// A fixed delay of `d` ticks: a ring of the last `d` samples, allocated once.
#[derive(Debug, Clone)]
pub struct DelayLine<const N: usize> {
    ring: Vec<Option<Sample<N>>>,
    next: usize,
}

impl<const N: usize> DelayLine<N> {
    /// A line that delivers each sample `delay_ticks` ticks after it was pushed.
    pub fn new(delay_ticks: usize) -> Self {
        Self { ring: vec![None; delay_ticks.max(1)], next: 0 }
    }

    /// The sample visible now: the one pushed `d` pushes ago, if any.
    #[inline]
    pub fn visible(&self) -> Option<&Sample<N>> {
        self.ring[self.next].as_ref()
    }

    /// Pushes this tick's sample (overwriting the one just made visible).
    #[inline]
    pub fn push(&mut self, s: Sample<N>) {
        self.ring[self.next] = Some(s);
        self.next = (self.next + 1) % self.ring.len();
    }
}

/// The two sides and the two directions of the network.
#[derive(Debug, Clone)]
pub struct Simulation<A, const N: usize> {
    master: Side<A, N>,
    slave: Side<A, N>,
    master_to_slave: DelayLine<N>,
    slave_to_master: DelayLine<N>,
}

impl<A: Arm<N>, const N: usize> Simulation<A, N> {
    /// A simulation with constant delays `T_m` (master to slave) and `T_s` (slave to
    /// master) in seconds.
    pub fn new(master: Side<A, N>, slave: Side<A, N>, tm_s: f64, ts_s: f64) -> Self {
        assert_eq!(master.role(), Role::Master, "first side must be the master");
        assert_eq!(slave.role(), Role::Slave, "second side must be the slave");
        let timing = *master.timing();
        Self {
            master,
            slave,
            master_to_slave: DelayLine::new(delay_ticks(tm_s, &timing)),
            slave_to_master: DelayLine::new(delay_ticks(ts_s, &timing)),
        }
    }

    /// The master side.
    pub fn master(&self) -> &Side<A, N> {
        &self.master
    }

    /// The slave side.
    pub fn slave(&self) -> &Side<A, N> {
        &self.slave
    }

    /// Runs one tick of both sides and returns `(master, slave)` outputs.
    #[inline]
    pub fn step(&mut self) -> (TickOutput<N>, TickOutput<N>) {
        let m = self.master.tick(self.slave_to_master.visible());
        let s = self.slave.tick(self.master_to_slave.visible());
        self.master_to_slave.push(m.sample);
        self.slave_to_master.push(s.sample);
        (m, s)
    }

    /// Runs `ticks` ticks, handing each pair of outputs to `sink`.
    pub fn run<F: FnMut(&TickOutput<N>, &TickOutput<N>)>(&mut self, ticks: u64, mut sink: F) {
        for _ in 0..ticks {
            let (m, s) = self.step();
            sink(&m, &s);
        }
    }
}
