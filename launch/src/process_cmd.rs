//! `teleop process <master|slave|channel>`: one runtime process, as `teleop run`
//! starts it (three of these are the three OS processes of a run).

use std::process::ExitCode;

use teleop_runtime::signals::{StopFlag, die_with_parent};

use crate::cli::{ProcessCmd, ProcessRole};

/// Runs the process; exit code 0 on a normal end or a requested stop, 1 on error.
pub fn run(cmd: &ProcessCmd) -> ExitCode {
    teleop_runtime::init_logging();
    die_with_parent();
    let stop = match StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot install signal handlers: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = std::fs::create_dir_all(&cmd.args.out) {
        tracing::error!("cannot create {}: {e}", cmd.args.out.display());
        return ExitCode::from(1);
    }
    let result = match cmd.role {
        ProcessRole::Master => teleop_master::run(&cmd.args, &stop),
        ProcessRole::Slave => teleop_slave::run(&cmd.args, &stop),
        ProcessRole::Channel => teleop_channel::run(&cmd.args, &stop),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(1)
        }
    }
}
