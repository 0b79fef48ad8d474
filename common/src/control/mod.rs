//! The six controllers behind one interface (MODEL §3-§6).
//!
//! A controller is computed in two halves that match MODEL §7: [`Controller::compute`]
//! (step 3: errors, surface, basis, torque; pure) and [`Controller::adapt`] (step 6:
//! explicit Euler of the adaptive laws with step 3's values). Every controller
//! reports the synchronisation error with MODEL §2's sign, `e = remote - local`.

pub mod baselines;
pub mod fuzzy;
pub mod nftsm;
pub mod surface;

use std::fmt;
use std::str::FromStr;

use nalgebra::{SMatrix, SVector};

pub use baselines::{Dff, PPlusD, PdPlusD};
pub use fuzzy::{RULES, fuzzy_basis};
pub use nftsm::{AdaptiveFuzzyGains, AdaptiveFuzzySmc};
pub use surface::{SlidingSurface, SurfaceKind, SurfaceParams};

use crate::plant::Joints;

/// Which side a controller sits on (`"master"` or `"slave"` in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The master arm, pushed by the human.
    Master,
    /// The slave arm, following the master.
    Slave,
}

impl Role {
    /// `"master"` or `"slave"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Master => "master",
            Self::Slave => "slave",
        }
    }
}

/// The six controller kinds, with their command-line names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// Adaptive fuzzy NFTSM, the paper's controller (MODEL §5 with eq. 12).
    Nftsm,
    /// The same controller on the NTSM surface (eq. 45).
    Ntsm,
    /// The same controller on the FTSM surface (eq. 46).
    Ftsm,
    /// P+d (eq. 42); `pd` on the command line.
    PPlusD,
    /// PD+d (eq. 43); `pdd` on the command line.
    PdPlusD,
    /// Direct force feedback (eq. 44).
    Dff,
}

impl ControllerKind {
    /// All six, in the order of the comparison table.
    pub const ALL: [Self; 6] = [Self::Nftsm, Self::Ntsm, Self::Ftsm, Self::PPlusD, Self::PdPlusD, Self::Dff];

    /// The command-line and file name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Nftsm => "nftsm",
            Self::Ntsm => "ntsm",
            Self::Ftsm => "ftsm",
            Self::PPlusD => "pd",
            Self::PdPlusD => "pdd",
            Self::Dff => "dff",
        }
    }

    /// The surface of the sliding-mode kinds; `None` for the baselines.
    pub fn surface(self) -> Option<SurfaceKind> {
        match self {
            Self::Nftsm => Some(SurfaceKind::Nftsm),
            Self::Ntsm => Some(SurfaceKind::Ntsm),
            Self::Ftsm => Some(SurfaceKind::Ftsm),
            Self::PPlusD | Self::PdPlusD | Self::Dff => None,
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("'{s}' is not a controller; allowed: nftsm, ntsm, ftsm, pd, pdd, dff"))
    }
}

/// The remote arm's state as delivered (MODEL §2), including its torque for DFF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteState<const N: usize> {
    /// `q(t - T)` (rad).
    pub q: Joints<N>,
    /// `q'(t - T)` (rad/s).
    pub qd: Joints<N>,
    /// `q''(t - T)` (rad/s²).
    pub qdd: Joints<N>,
    /// `tau(t - T)` (N m).
    pub tau: Joints<N>,
}

/// Everything a controller may read at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput<const N: usize> {
    /// Local `q` (rad).
    pub q: Joints<N>,
    /// Local `q'` (rad/s).
    pub qd: Joints<N>,
    /// Local `q''` (rad/s²), from the end of the previous tick (MODEL §7 step 1).
    pub qdd: Joints<N>,
    /// Local gravity `g(q)` (N m), used by P+d and PD+d.
    pub gravity: Joints<N>,
    /// The freshest remote sample (MODEL §7 step 2).
    pub remote: RemoteState<N>,
}

impl<const N: usize> ControlInput<N> {
    /// `e = q_remote - q` and `e' = q_remote' - q'` (MODEL §2).
    #[inline]
    pub fn errors(&self) -> (Joints<N>, Joints<N>) {
        (self.remote.q - self.q, self.remote.qd - self.qd)
    }
}

/// What one evaluation of a controller produced (MODEL §7 step 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput<const N: usize> {
    /// The torque `tau` (N m).
    pub tau: Joints<N>,
    /// `e = remote - local` (rad).
    pub e: Joints<N>,
    /// `e'` (rad/s).
    pub ed: Joints<N>,
    /// The sliding variable `s`; NaN for the baselines, which have none.
    pub s: Joints<N>,
    /// The fuzzy basis `varsigma`; NaN for the baselines.
    pub basis: SVector<f64, RULES>,
}

/// One of the six controllers (static dispatch: no allocation, no virtual call).
#[derive(Debug, Clone, PartialEq)]
pub enum Controller<const N: usize> {
    /// NFTSM, NTSM or FTSM (MODEL §5).
    Smc(AdaptiveFuzzySmc<N>),
    /// P+d (MODEL §6).
    PPlusD(PPlusD<N>),
    /// PD+d (MODEL §6).
    PdPlusD(PdPlusD<N>),
    /// DFF (MODEL §6).
    Dff(Dff<N>),
}

impl<const N: usize> Controller<N> {
    /// The kind.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Self::Smc(c) => match c.surface().kind() {
                SurfaceKind::Nftsm => ControllerKind::Nftsm,
                SurfaceKind::Ntsm => ControllerKind::Ntsm,
                SurfaceKind::Ftsm => ControllerKind::Ftsm,
            },
            Self::PPlusD(_) => ControllerKind::PPlusD,
            Self::PdPlusD(_) => ControllerKind::PdPlusD,
            Self::Dff(_) => ControllerKind::Dff,
        }
    }

    /// MODEL §7 step 3: the torque and the quantities that produced it.
    #[inline]
    pub fn compute(&self, input: &ControlInput<N>) -> ControlOutput<N> {
        match self {
            Self::Smc(c) => c.compute(input),
            Self::PPlusD(c) => c.compute(input),
            Self::PdPlusD(c) => c.compute(input),
            Self::Dff(c) => c.compute(input),
        }
    }

    /// MODEL §7 step 6: explicit Euler of the adaptive laws with step 3's `output`.
    #[inline]
    pub fn adapt(&mut self, output: &ControlOutput<N>, dt_s: f64) {
        if let Self::Smc(c) = self {
            c.adapt(output, dt_s);
        }
    }

    /// `(w_hat, theta)` of the adaptive controllers; `None` for the baselines.
    pub fn adaptive_state(&self) -> Option<(f64, &SMatrix<f64, RULES, N>)> {
        match self {
            Self::Smc(c) => Some((c.w_hat(), c.theta())),
            _ => None,
        }
    }
}

/// A vector of NaN, for quantities a controller does not have.
pub(crate) fn undefined<const R: usize>() -> SVector<f64, R> {
    SVector::<f64, R>::repeat(f64::NAN)
}
