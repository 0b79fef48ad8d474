//! `teleop process <master|slave|channel>`: one runtime process, as `teleop run`
//! starts it (three of these are the three OS processes of a run); also the
//! bridge across hosts and a plant the scenario has Teleop launch.

use std::process::ExitCode;

use teleop_common::vocab::Process;
use teleop_runtime::args::{ProcessConfig, Rejoin};
use teleop_runtime::chain;
use teleop_runtime::signals::{StopFlag, die_with_parent};

use crate::cli::ProcessCmd;
use crate::part::Part;

/// Runs the process; exit code 0 on a normal end or a requested stop, 1 on error.
pub fn run(cmd: &ProcessCmd) -> ExitCode {
    if cmd.process == Part::Bridge {
        // The bridge counts the peers its Zenoh session refused (issue 30).
        use tracing_subscriber::Layer;
        teleop_runtime::init_logging_with(Some(
            teleop_bridge::refusals::RefusalLayer.with_filter(teleop_bridge::refusals::filter()),
        ));
    } else {
        teleop_runtime::init_logging();
    }
    die_with_parent();
    let stop = match StopFlag::install() {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot install signal handlers: {e}");
            return ExitCode::from(1);
        }
    };
    let rejoin = cmd.restart.zip(cmd.epoch_ns).map(|(count, epoch_ns)| Rejoin { count, epoch_ns });
    let config = ProcessConfig::read(&cmd.config).map(|c| ProcessConfig { rejoin, ..c });
    let result = match (cmd.process, config) {
        (_, Err(e)) => Err(chain(&e)),
        (Part::Process(p), Ok(config)) => match p {
            Process::Master => teleop_master::run(&config, &stop),
            Process::Slave => teleop_slave::run(&config, &stop),
            Process::Channel => teleop_channel::run(&config, &stop),
        }
        .map_err(|e| chain(&e)),
        (Part::Bridge, Ok(config)) => teleop_bridge::run(&config, &stop).map_err(|e| chain(&e)),
        (Part::Plant(role), Ok(config)) => {
            crate::mirror::run_launched(&config, role, &stop).map_err(|e| format!("{e:#}"))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(1)
        }
    }
}
