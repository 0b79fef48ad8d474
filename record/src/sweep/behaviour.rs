//! How a run ends, whatever its horizon (MODEL §10, issue 26): diverged,
//! saturated, settled, unstable, converging or oscillating, read from the
//! run's own signals (its summary's error envelope, torque-limit ticks and
//! settle time).

use crate::summary::{RunOutcome, Summary};

use super::PointOutcome;

/// A joint that turned further than this from zero (rad) has left any arm's
/// range: a full turn. The model's arms have no joint limits of their own.
pub const PHYSICAL_RANGE_RAD: f64 = 2.0 * std::f64::consts::PI;

/// A run whose torque sat at `max_torque_nm` on more than this share of its
/// ticks (either side) is `saturated`.
pub const SATURATED_SHARE: f64 = 0.05;

/// The last third's peak `|e|` above the middle third's by more than this
/// share: the envelope grows (`unstable`); below it by more than this share:
/// it decays (`converging`).
pub const ENVELOPE_MARGIN: f64 = 0.1;

/// A run is `settled` only if every `|e|` stayed below the settle threshold
/// for at least this long before its end (s): an error that dips under the
/// threshold in the last instants (a growing oscillation's node) has not
/// settled, and the envelope classifies it.
pub const SETTLED_HOLD_S: f64 = 1.0;

/// How a point ended, with a converging run's fitted decay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Behaviour {
    /// The class.
    pub outcome: PointOutcome,
    /// `converging`: the envelope's fitted decay rate (1/s), `ln` of the peak
    /// falling this much a second.
    pub decay_rate_per_s: Option<f64>,
    /// `converging`: when the fitted envelope would fall below the settle
    /// threshold (s from the start).
    pub predicted_settle_s: Option<f64>,
}

impl Behaviour {
    fn of(outcome: PointOutcome) -> Self {
        Self { outcome, decay_rate_per_s: None, predicted_settle_s: None }
    }
}

/// The thirds of a run of `duration_s`: the peak of the windows that start in
/// its middle and in its last third.
fn thirds(window_s: f64, peaks: &[f64], duration_s: f64) -> (f64, f64) {
    let third = duration_s / 3.0;
    let peak_in = |from: f64, to: f64| {
        peaks
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                let t = *i as f64 * window_s;
                t >= from - 1e-9 && t < to - 1e-9
            })
            .map(|(_, p)| *p)
            .fold(0.0, f64::max)
    };
    (peak_in(third, 2.0 * third), peak_in(2.0 * third, duration_s))
}

/// The least-squares line through `ln(peak)` over the windows of the last
/// two thirds: `(intercept, slope)` in `ln(rad)` and `1/s`.
fn log_fit(window_s: f64, peaks: &[f64], duration_s: f64) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = peaks
        .iter()
        .enumerate()
        .map(|(i, p)| ((i as f64 + 0.5) * window_s, *p))
        .filter(|(t, p)| *t >= duration_s / 3.0 && *p > 0.0 && p.is_finite())
        .map(|(t, p)| (t, p.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mt, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let var: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let cov: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    (var > 0.0).then(|| {
        let slope = cov / var;
        (my - slope * mt, slope)
    })
}

/// Classifies a run (MODEL §10), in this order: `faulted` (a fault or an
/// interruption ended it), `diverged` (non-finite, or a joint beyond
/// [`PHYSICAL_RANGE_RAD`]), `saturated` (at the torque limit on more than
/// [`SATURATED_SHARE`] of its ticks), `settled` (every `|e|` below the settle
/// threshold from [`SETTLED_HOLD_S`] or more before the end on), then by the error envelope's last third against
/// its middle third: `unstable` (higher by more than [`ENVELOPE_MARGIN`]),
/// `converging` (lower by more than it, with the fitted decay rate and the time
/// it would settle), `oscillating` (neither).
pub fn classify(s: &Summary, duration_s: f64, settle_threshold_rad: f64) -> Behaviour {
    match s.outcome {
        RunOutcome::Faulted | RunOutcome::Interrupted => return Behaviour::of(PointOutcome::Faulted),
        RunOutcome::Diverged => return Behaviour::of(PointOutcome::Diverged),
        RunOutcome::Completed => {}
    }
    let Some(env) = &s.envelope else {
        // A summary without an envelope (written before it existed).
        return Behaviour::of(if s.settle_time_s.is_some() {
            PointOutcome::Settled
        } else {
            PointOutcome::Oscillating
        });
    };
    let peaks: Vec<f64> = env.peak_abs_err_rad.iter().map(|p| p.unwrap_or(f64::INFINITY)).collect();
    if env.max_abs_q_rad.is_none_or(|q| q > PHYSICAL_RANGE_RAD) || peaks.iter().any(|p| !p.is_finite()) {
        return Behaviour::of(PointOutcome::Diverged);
    }
    let ticks = s.ticks.max(1) as f64;
    let limited = s.safety.master.torque_limited_ticks.max(s.safety.slave.torque_limited_ticks) as f64;
    if limited / ticks > SATURATED_SHARE {
        return Behaviour::of(PointOutcome::Saturated);
    }
    if s.settle_time_s.is_some_and(|t| t <= duration_s - SETTLED_HOLD_S) {
        return Behaviour::of(PointOutcome::Settled);
    }
    let (middle, last) = thirds(env.window_s, &peaks, duration_s);
    if last > middle * (1.0 + ENVELOPE_MARGIN) {
        return Behaviour::of(PointOutcome::Unstable);
    }
    if last < middle * (1.0 - ENVELOPE_MARGIN)
        && let Some((a, b)) = log_fit(env.window_s, &peaks, duration_s)
        && b < 0.0
    {
        let settle = ((settle_threshold_rad.ln() - a) / b).max(duration_s);
        return Behaviour {
            outcome: PointOutcome::Converging,
            decay_rate_per_s: Some(-b),
            predicted_settle_s: Some(settle),
        };
    }
    Behaviour::of(PointOutcome::Oscillating)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::ErrorEnvelope;

    /// A completed 18 s run's summary whose envelope is `peak(t)` per 0.5 s
    /// window, never settled.
    fn summary(peak: impl Fn(f64) -> f64) -> Summary {
        let mut s = Summary::empty_paper_run();
        s.ticks = 18_000;
        s.settle_time_s = None;
        s.envelope = Some(ErrorEnvelope {
            window_s: 0.5,
            peak_abs_err_rad: (0..36).map(|i| Some(peak((i as f64 + 0.5) * 0.5))).collect(),
            max_abs_q_rad: Some(1.0),
        });
        s
    }

    #[test]
    fn each_class_from_the_envelope_it_is_defined_by() {
        let class = |s: &Summary| classify(s, 18.0, 0.02).outcome;
        assert_eq!(class(&summary(|t| 0.1 * (0.1 * t).exp())), PointOutcome::Unstable);
        assert_eq!(class(&summary(|t| 0.3 + 0.01 * (5.0 * t).sin())), PointOutcome::Oscillating);
        let slow = classify(&summary(|t| 0.5 * (-0.2 * t).exp()), 18.0, 0.02);
        assert_eq!(slow.outcome, PointOutcome::Converging);
        let rate = slow.decay_rate_per_s.expect("rate");
        assert!((rate - 0.2).abs() < 1e-9, "{rate}");
        // 0.5 e^(-0.2 t) = 0.02 at t = ln(25) / 0.2 = 16.09 s: before the end, so
        // the end (the fitted line's crossing is in the past).
        assert_eq!(slow.predicted_settle_s, Some(18.0));
        let slower = classify(&summary(|t| 2.0 * (-0.1 * t).exp()), 18.0, 0.02);
        let want = (100.0f64).ln() / 0.1;
        assert!((slower.predicted_settle_s.expect("settle") - want).abs() < 1e-6);
        let mut settled = summary(|_| 0.01);
        settled.settle_time_s = Some(3.0);
        assert_eq!(class(&settled), PointOutcome::Settled);
        // Settled 0.5 s before the end: less than SETTLED_HOLD_S, so the envelope
        // decides (a growing oscillation's node).
        let mut late = summary(|t| 0.1 * (0.1 * t).exp());
        late.settle_time_s = Some(17.5);
        assert_eq!(class(&late), PointOutcome::Unstable);
        late.settle_time_s = Some(17.0);
        assert_eq!(class(&late), PointOutcome::Settled, "held for SETTLED_HOLD_S");
        let mut saturated = settled.clone();
        saturated.safety.slave.torque_limited_ticks = 1_000;
        assert_eq!(class(&saturated), PointOutcome::Saturated);
        let mut far = summary(|_| 0.3);
        far.envelope.as_mut().expect("env").max_abs_q_rad = Some(18.0);
        assert_eq!(class(&far), PointOutcome::Diverged);
        let mut nan = summary(|_| 0.3);
        nan.envelope.as_mut().expect("env").peak_abs_err_rad[30] = None;
        assert_eq!(class(&nan), PointOutcome::Diverged);
        let mut faulted = settled;
        faulted.outcome = RunOutcome::Faulted;
        assert_eq!(class(&faulted), PointOutcome::Faulted);
    }

    #[test]
    fn the_thirds_take_the_windows_that_start_in_them() {
        let peaks = [9.0, 9.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(thirds(1.0, &peaks, 6.0), (2.0, 4.0));
    }

    #[test]
    fn a_decaying_envelope_is_fitted_exactly() {
        // peak = 0.5 e^(-0.3 t) at each window's centre.
        let peaks: Vec<f64> = (0..24).map(|i| 0.5 * (-0.3 * (i as f64 + 0.5) * 0.5).exp()).collect();
        let (a, b) = log_fit(0.5, &peaks, 12.0).expect("fit");
        assert!((b + 0.3).abs() < 1e-12 && (a - 0.5f64.ln()).abs() < 1e-12, "{a} {b}");
    }
}
