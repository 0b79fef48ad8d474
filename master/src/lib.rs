//! The master process and what is the operator's side: the arm the human
//! pushes, its controller, and where the push comes from ([`operator`]).
//! `teleop run` starts it as `teleop process master …`; `teleop sim` builds the
//! same [`side`].

pub mod operator;
pub mod safe_state;

use teleop_common::control::Role;
use teleop_common::scenario::{ModelSide, N, Scenario};
use teleop_runtime::RuntimeError;
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::signals::StopFlag;

pub use operator::ScriptedOperator;
pub use safe_state::ReleaseHand;

/// The master side: the shipped arm pushed by the scripted operator, letting go
/// of the operator's hand when it must not track.
pub type MasterSide = ModelSide<ScriptedOperator<N>, ReleaseHand>;

/// The master side of `sc` at tick 0.
pub fn side(sc: &Scenario) -> MasterSide {
    sc.side_with(Role::Master, ScriptedOperator::new(sc.human.clone()), ReleaseHand)
}

/// Runs the master until the scenario ends or a stop arrives.
pub fn run(config: &ProcessConfig, stop: &StopFlag) -> Result<(), RuntimeError> {
    teleop_runtime::side::run(Role::Master, config, stop, |sc| {
        (ScriptedOperator::new(sc.human.clone()), ReleaseHand)
    })
}
