//! `teleop soak`: its flags checked and turned into a run's plan (a soak's:
//! timing-only logs, `on_fault = stop`, no pages), then `crate::soak`.

use std::process::ExitCode;

use anyhow::{Result, anyhow};
use teleop_common::scenario::{OnFault, Overrides};
use teleop_common::vocab::ClockMode;

use crate::cli::{SoakArgs, SplitArgs, parse_duration_s};
use crate::plan::{PlanRequest, RunPlan};
use crate::soak::SoakSettings;

/// `teleop soak`.
pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let duration_s = parse_duration_s(&args.duration).map_err(|e| anyhow!(e))?;
    if let Some(l) = args.max_missed_per_million
        && !(l.is_finite() && (0.0..=1e6).contains(&l))
    {
        anyhow::bail!(
            "--max-missed-per-million = {l}: allowed: held ticks per million ticks, from 0 to 1000000"
        );
    }
    let plan = RunPlan::new(PlanRequest {
        scenario_path: args.scenario.scenario.clone(),
        overrides: Overrides {
            rate_hz: args.rate,
            soak_s: Some(duration_s),
            // A soak measures loop timing: a dead process ends it (a restart
            // would splice two processes' timing into one).
            on_fault: Some(OnFault::Stop),
            ..args.scenario.overrides()
        },
        instance: &args.instance,
        out: args.out.clone(),
        force: args.force,
        clock: ClockMode::Realtime,
        rt: &args.rt,
        split: &SplitArgs::default(),
        // A soak draws its own figures (timing), not a run's.
        pages: false,
        mcap: false,
        // A soak has its own progress line.
        quiet: true,
    })?;
    let settings = SoakSettings {
        duration_s,
        max_missed_per_million: args.max_missed_per_million,
        baseline: args.baseline,
    };
    crate::soak::soak(&plan, &settings)
}
