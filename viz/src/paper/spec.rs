//! Figures 2 to 22 as the paper has them: quantity, legend and y axis (its
//! first and last tick, read from the paper's text), and why Teleop's differ
//! where they do (docs/PAPER.md derives each).

use crate::chart::Axis;

/// One of the paper's figures as the paper has it: what it plots, its
/// legend and its y axis (first and last tick and their spacing, read from
/// the paper's text), and why Teleop's differs where it does.
#[derive(Debug, Clone, Copy)]
pub struct PaperSpec {
    /// Figure number.
    pub number: u8,
    /// The paper's caption.
    pub caption: &'static str,
    /// What the paper plots.
    pub quantity: &'static str,
    /// The paper's legend (empty: it has none).
    pub legend: &'static [&'static str],
    /// The paper's y axis.
    pub axis: Axis,
    /// The y axis description.
    pub y_label: &'static str,
    /// Why Teleop's figure differs from the paper's, when it does (derived in
    /// docs/PAPER.md); empty where no cause is known.
    pub reason: &'static str,
}

const fn axis(lo: f64, hi: f64, step: f64) -> Axis {
    Axis { lo, hi, step }
}

const ERR: &str = "position error (rad)";
const TORQUE: &str = "torque (N m)";

/// The errors' peaks follow the arms' motion under the operator's push, whose
/// formula the paper does not give (MODEL §8's choice; Fig. 2 agrees).
const PUSH: &str = "open choice: the peak follows the arms' motion under F_h, whose formula the paper \
does not give (MODEL §8: 10 (1 - cos(pi t / 3)), Fig. 2 agrees in shape and range); not derived further";
/// The torque figures of the baselines.
const BASELINE_TORQUE: &str = "the paper's printed gains (eq. 42-44, all 30) give these torques; its \
text says the gains were chosen to match NFTSM's largest torque, which its printed values do not do here \
(PAPER.md)";
/// The NFTSM' comparison.
const NFTSM_PRIME: &str = "eq. 46 with the paper's alpha1 = 10 on its linear term is destabilised by the \
0.6 s delays (PAPER.md: it converges at T <= 0.1 s, and at 0.6 s with alpha1 <= 2)";
/// The surface, the torques and the weights of NFTSM.
const ADAPTIVE: &str = "not derived: eq. 21-23 at the paper's values; Teleop's surfaces leave zero for \
longer than the paper's figures suggest (PAPER.md)";

/// Figures 2 to 22 as the paper has them.
pub const PAPER_FIGURES: [PaperSpec; 21] = [
    PaperSpec {
        number: 2,
        caption: "The human insert force",
        quantity: "F_h, both master joints",
        legend: &[],
        axis: axis(0.0, 20.0, 2.0),
        y_label: "force (N)",
        reason: "",
    },
    PaperSpec {
        number: 3,
        caption: "The position tracking errors at master side",
        quantity: "q_m - q_s(t - T_s), P+d and NFTSM",
        legend: &["P+d1", "P+d2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.8, 0.6, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 4,
        caption: "The position tracking errors at slave side",
        quantity: "q_m(t - T_m) - q_s, P+d and NFTSM",
        legend: &["P+d1", "P+d2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.4, 1.2, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 5,
        caption: "The master/slave control torques",
        quantity: "tau_m, tau_s of P+d",
        legend: &["mtau1", "mtau2", "stau1", "stau2"],
        axis: axis(-10.0, 50.0, 10.0),
        y_label: TORQUE,
        reason: BASELINE_TORQUE,
    },
    PaperSpec {
        number: 6,
        caption: "The position tracking error at master side",
        quantity: "q_m - q_s(t - T_s), PD+d and NFTSM",
        legend: &["PD+d1", "PD+d2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.8, 0.6, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 7,
        caption: "The position tracking error at slave side",
        quantity: "q_m(t - T_m) - q_s, PD+d and NFTSM",
        legend: &["PD+d1", "PD+d2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.4, 1.2, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 8,
        caption: "The master/slave control torques",
        quantity: "tau_m, tau_s of PD+d",
        legend: &["mtau1", "mtau2", "stau1", "stau2"],
        axis: axis(-10.0, 50.0, 10.0),
        y_label: TORQUE,
        reason: BASELINE_TORQUE,
    },
    PaperSpec {
        number: 9,
        caption: "The position tracking error at master side",
        quantity: "q_m - q_s(t - T_s), DFF and NFTSM",
        legend: &["DFF1", "DFF2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.8, 0.6, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 10,
        caption: "The position tracking error at slave side",
        quantity: "q_m(t - T_m) - q_s, DFF and NFTSM",
        legend: &["DFF1", "DFF2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.4, 1.2, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 11,
        caption: "The master/slave control torques",
        quantity: "tau_m, tau_s of DFF",
        legend: &["mtau1", "mtau2", "stau1", "stau2"],
        axis: axis(-20.0, 50.0, 10.0),
        y_label: TORQUE,
        reason: BASELINE_TORQUE,
    },
    PaperSpec {
        number: 12,
        caption: "The position tracking errors at master side",
        quantity: "q_m - q_s(t - T_s), NTSM (eq. 45) and NFTSM",
        legend: &["NTSM1", "NTSM2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.8, 0.6, 0.2),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 13,
        caption: "The position tracking errors at slave side",
        quantity: "q_m(t - T_m) - q_s, NTSM (eq. 45) and NFTSM",
        legend: &["NTSM1", "NTSM2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.5, 2.0, 0.5),
        y_label: ERR,
        reason: PUSH,
    },
    PaperSpec {
        number: 14,
        caption: "The position tracking errors at master side",
        quantity: "q_m - q_s(t - T_s), NFTSM' (eq. 46) and NFTSM",
        legend: &["NFTSM'1", "NFTSM'2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.8, 0.6, 0.2),
        y_label: ERR,
        reason: NFTSM_PRIME,
    },
    PaperSpec {
        number: 15,
        caption: "The position tracking errors at slave side",
        quantity: "q_m(t - T_m) - q_s, NFTSM' (eq. 46) and NFTSM",
        legend: &["NFTSM'1", "NFTSM'2", "NFTSM1", "NFTSM2"],
        axis: axis(-0.4, 1.6, 0.2),
        y_label: ERR,
        reason: NFTSM_PRIME,
    },
    PaperSpec {
        number: 16,
        caption: "The values of sliding mode surface",
        quantity: "s_m, s_s of NFTSM",
        legend: &["sm1", "sm2", "ss1", "ss2"],
        axis: axis(-10.0, 25.0, 5.0),
        y_label: "s",
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 17,
        caption: "The control torque of master",
        quantity: "tau_m of NFTSM",
        legend: &["mtau1", "mtau2"],
        axis: axis(-15.0, 15.0, 5.0),
        y_label: TORQUE,
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 18,
        caption: "The control torque of slave",
        quantity: "tau_s of NFTSM",
        legend: &["stau1", "stau2"],
        axis: axis(-30.0, 50.0, 10.0),
        y_label: TORQUE,
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 19,
        caption: "The values of fuzzy tuning parameters at master side",
        quantity: "theta_m of NFTSM, 5 rules x 2 joints",
        legend: &[],
        axis: axis(-1.0, 2.0, 0.5),
        y_label: "theta",
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 20,
        caption: "The values of fuzzy tuning parameters at slave side",
        quantity: "theta_s of NFTSM, 5 rules x 2 joints",
        legend: &[],
        axis: axis(-0.5, 4.5, 0.5),
        y_label: "theta",
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 21,
        caption: "The upper bound at master side",
        quantity: "w_hat_m of NFTSM (eq. 23), the switching gain of each joint",
        legend: &["wm1", "wm2"],
        axis: axis(0.0, 10.0, 2.0),
        y_label: "upper bound (N m)",
        reason: ADAPTIVE,
    },
    PaperSpec {
        number: 22,
        caption: "The upper bound at slave side",
        quantity: "w_hat_s of NFTSM (eq. 23), the switching gain of each joint",
        legend: &["ws1", "ws2"],
        axis: axis(0.0, 10.0, 2.0),
        y_label: "upper bound (N m)",
        reason: ADAPTIVE,
    },
];
