//! The engine: what happens to each sample on a link.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Pareto};

use super::profile::{Jitter, JitterDistribution, Loss, Ordering, Profile};

/// What the link does to one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fate {
    /// The sample is dropped.
    pub lost: bool,
    /// The delay this sample gets (s), before FIFO ordering.
    pub delay_s: f64,
    /// When it is released (s, in the sender's timebase): `t + delay`, and with
    /// `fifo` ordering at least the previous release.
    pub release_s: f64,
    /// It is delivered a second time, at the same release.
    pub duplicate: bool,
}

/// A profile being evaluated: its random state, its Markov states, its FIFO
/// cursor. Fates are keyed by sequence number: a skipped sequence number (a
/// sender that held a tick) still advances the random state, so the sim and the
/// runtime draw the same numbers for the same samples.
#[derive(Debug, Clone)]
pub struct LinkModel {
    profile: Profile,
    salt: u64,
    rng: ChaCha8Rng,
    next_seq: u64,
    jitter_state: f64,
    bad_state: bool,
    last_release_s: f64,
}

/// Pareto shape. netem's table uses 3, whose fourth moment is infinite: the
/// sample deviation then converges so slowly that 10 000 samples miss the
/// configured deviation by more than 5%. Shape 5 keeps the heavy right tail with
/// finite kurtosis, so the configured mean and deviation hold on every run.
const PARETO_SHAPE: f64 = 5.0;

impl LinkModel {
    /// A model at sequence number 0.
    pub fn new(profile: Profile) -> Self {
        Self::with_salt(profile, 0)
    }

    /// A model whose random stream is the profile's seed mixed with `salt`: the
    /// two directions of a link use different salts ([`LinkModel::direction_salt`]),
    /// so one profile on both directions does not lose the same samples both ways.
    pub fn with_salt(profile: Profile, salt: u64) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(profile.seed ^ salt);
        Self {
            profile,
            salt,
            rng,
            next_seq: 0,
            jitter_state: 0.0,
            bad_state: false,
            last_release_s: f64::NEG_INFINITY,
        }
    }

    /// The salt of a direction: 0 master → slave, a fixed odd constant slave →
    /// master.
    pub fn direction_salt(direction: crate::vocab::Direction) -> u64 {
        match direction {
            crate::vocab::Direction::MasterToSlave => 0,
            crate::vocab::Direction::SlaveToMaster => 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The smallest delay this profile can give (s), for the virtual clock's
    /// look-ahead: the constant delay, else 0.
    pub fn min_delay_s(&self) -> f64 {
        self.profile.is_constant().unwrap_or(0.0)
    }

    /// [`LinkModel::min_delay_s`] in receiver ticks at `rate_hz`, at least one (as
    /// [`release_tick`] rounds it): how far the virtual clock may look ahead.
    pub fn min_delay_ticks(&self, rate_hz: f64) -> u64 {
        ((self.min_delay_s() * rate_hz).round() as u64).max(1)
    }

    /// Replaces the profile from the next sample on. The FIFO constraint starts
    /// afresh with the new profile, so its delays hold from the very next sample;
    /// samples of the old profile still in flight keep their release times, and
    /// any the new ones overtake are ignored by the receiver as stale.
    pub fn swap(&mut self, profile: Profile) {
        let next = self.next_seq;
        *self = Self::with_salt(profile, self.salt);
        self.next_seq = next;
    }

    fn standard_jitter(&mut self, j: &Jitter) -> f64 {
        // A draw with mean 0 and standard deviation 1 (uniform: on [-√3, √3]).
        let x = match j.distribution {
            JitterDistribution::Uniform => (self.rng.random::<f64>() * 2.0 - 1.0) * 3f64.sqrt(),
            JitterDistribution::Normal => Normal::new(0.0, 1.0).map_or(0.0, |n| n.sample(&mut self.rng)),
            JitterDistribution::Pareto => standard_pareto(&mut self.rng),
            JitterDistribution::Paretonormal => {
                let p = standard_pareto(&mut self.rng);
                let n = Normal::new(0.0, 1.0).map_or(0.0, |n| n.sample(&mut self.rng));
                (3.0 * p + n) / 10f64.sqrt()
            }
        };
        let rho = j.correlation;
        self.jitter_state = rho * self.jitter_state + (1.0 - rho * rho).sqrt() * x;
        self.jitter_state
    }

    fn draw(&mut self, t_s: f64) -> Fate {
        let p = &self.profile;
        if let Some(trace) = &p.trace {
            // A function of the send time, not of the sequence number (MODEL §2).
            let (delay_s, lost) = trace.at(t_s);
            return Fate { lost, delay_s, release_s: t_s + delay_s, duplicate: false };
        }
        let base = p.delay.at(t_s);
        let jitter = p.jitter;
        let loss = p.loss;
        let dup_p = p.duplicate;
        let delay_s = match jitter {
            Some(j) => (base + j.std_dev_s() * self.standard_jitter(&j)).max(0.0),
            None => base,
        };
        let lost = match loss {
            Loss::None => false,
            Loss::Bernoulli { p } => self.rng.random::<f64>() < p,
            Loss::GilbertElliott { p, r, one_minus_h, one_minus_k } => {
                // Transition, then lose with the new state's probability (netem).
                let u = self.rng.random::<f64>();
                self.bad_state = if self.bad_state { u >= r } else { u < p };
                let q = if self.bad_state { one_minus_h } else { one_minus_k };
                self.rng.random::<f64>() < q
            }
        };
        let duplicate = dup_p > 0.0 && self.rng.random::<f64>() < dup_p;
        Fate { lost, delay_s, release_s: t_s + delay_s, duplicate }
    }

    /// Advances the random state over samples `next..seq` that were never seen
    /// (a restarted channel joining a run), as [`LinkModel::fate`] would.
    pub fn skip_to(&mut self, seq: u64) {
        while self.next_seq < seq {
            let _ = self.draw(0.0);
            self.next_seq += 1;
        }
    }

    /// The fate of sample `seq` sent at `t_s`. Sequence numbers must not go back;
    /// skipped ones advance the model as if they had been sent (at `t_s`).
    pub fn fate(&mut self, seq: u64, t_s: f64) -> Fate {
        // A skipped sample was never sent: it draws its numbers but holds no
        // place in the FIFO.
        while self.next_seq < seq {
            let _ = self.draw(t_s);
            self.next_seq += 1;
        }
        let mut f = self.draw(t_s);
        self.next_seq = seq + 1;
        if self.profile.ordering == Ordering::Fifo && !f.lost {
            f.release_s = f.release_s.max(self.last_release_s);
            self.last_release_s = f.release_s;
        }
        f
    }
}

fn standard_pareto(rng: &mut ChaCha8Rng) -> f64 {
    let mean = PARETO_SHAPE / (PARETO_SHAPE - 1.0);
    let sd = (PARETO_SHAPE / ((PARETO_SHAPE - 1.0).powi(2) * (PARETO_SHAPE - 2.0))).sqrt();
    Pareto::new(1.0, PARETO_SHAPE).map_or(0.0, |d| (d.sample(rng) - mean) / sd)
}

/// The receiver tick at which a sample sent at tick `seq` (time `t_s`) with
/// `fate` becomes visible, at `rate_hz`: `seq + max(1, round((release - t) r))`.
/// A sample is never visible in the tick that sent it (both sides compute a tick
/// at the same instant); for a constant delay `T` this is MODEL §7's
/// `k - round(T/dt)`. The simulator and the virtual-clock channel both use it.
pub fn release_tick(seq: u64, t_s: f64, fate: &Fate, rate_hz: f64) -> u64 {
    let ticks = ((fate.release_s - t_s) * rate_hz).round();
    seq + (ticks.max(1.0) as u64)
}
