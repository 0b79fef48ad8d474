//! The slave process and what is the remote side: the arm that follows, its
//! controller, and what it touches ([`environment`]). `teleop run` starts it as
//! `teleop process slave …`; `teleop sim` builds the same [`side`].

pub mod environment;
pub mod safe_state;

use teleop_common::control::Role;
use teleop_common::scenario::{ModelSide, Scenario};
use teleop_runtime::RuntimeError;
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::signals::StopFlag;

pub use environment::ModelledEnvironment;
pub use safe_state::DampedBrake;

/// The slave side: the shipped arm in the scenario's environment, braking where
/// it is when it must not track.
pub type SlaveSide = ModelSide<ModelledEnvironment, DampedBrake>;

/// The slave side of `sc` at tick 0.
pub fn side(sc: &Scenario) -> SlaveSide {
    sc.side_with(Role::Slave, ModelledEnvironment::new(sc.environment), DampedBrake::from(&sc.safety))
}

/// Runs the slave until the scenario ends or a stop arrives.
pub fn run(config: &ProcessConfig, stop: &StopFlag) -> Result<(), RuntimeError> {
    teleop_runtime::side::run(Role::Slave, config, stop, |sc| {
        (ModelledEnvironment::new(sc.environment), DampedBrake::from(&sc.safety))
    })
}
