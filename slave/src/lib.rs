//! The slave process: the remote arm and its controller, ticking at the
//! scenario's rate. It runs `teleop_runtime::side`'s loop with [`Role::Slave`];
//! `teleop run` starts it as `teleop process slave …`.

use teleop_common::control::Role;
use teleop_runtime::RuntimeError;
use teleop_runtime::args::ProcessConfig;
use teleop_runtime::signals::StopFlag;

/// Runs the slave until the scenario ends or a stop arrives.
pub fn run(config: &ProcessConfig, stop: &StopFlag) -> Result<(), RuntimeError> {
    teleop_runtime::side::run(Role::Slave, config, stop)
}
