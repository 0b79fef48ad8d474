//! `teleop run`: the three processes of a run, supervised, then its results.
//!
//! Start-up: the launcher refuses an instance that a live run holds (a lock file
//! and iceoryx2's list of live nodes), cleans what dead nodes of the instance left
//! behind (a SIGKILLed run), opens the control and status services, spawns the
//! channel, the master and the slave (`teleop process <role>`), waits until all
//! three report READY, and hands them one epoch: tick `k` of both sides is due at
//! `epoch + k · period` ([`crate::supervise`]). It then supervises: a process that
//! exits early or crashes ends the run with its name and exit status or signal,
//! and the other two are stopped; SIGINT/SIGTERM stops all three. Whatever
//! happened, the logs written so far are converted into `master.csv`,
//! `slave.csv` and `summary.json` ([`crate::results`]).

use std::process::ExitCode;

use anyhow::Result;
use teleop_common::vocab::Process;
use teleop_record::outcome::Verdict;
use teleop_record::summary::{comparison_table, runtime_table};

use crate::cli::RunArgs;
use crate::plan::RunPlan;
use crate::results::{ResultsOf, convert, report_outcome, split_results};
use crate::supervise::{Executed, Observer, execute};

/// The live status line on a terminal (a tap on the run; `--quiet`: none).
struct Live(Option<crate::live::LiveStatus>);

impl Observer for Live {
    fn on_poll(&mut self, _: &[(Process, u32)], _: &std::path::Path) {
        if let Some(l) = self.0.as_mut() {
            l.poll();
        }
    }
}

impl Live {
    fn finish(&mut self) {
        if let Some(l) = self.0.as_mut() {
            l.finish();
        }
    }
}

/// `teleop run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    use std::io::IsTerminal;
    let plan = RunPlan::of_run(args)?;
    let mut live = Live(
        (!plan.quiet && std::io::stderr().is_terminal())
            .then(|| crate::live::LiveStatus::new(&plan.instance)),
    );
    let result = execute(&plan, &mut live).and_then(|executed| {
        live.finish();
        let verdict = results(&plan, &executed)?;
        crate::console::out(&format!("results in {}", executed.out.display()));
        Ok(report_outcome(&verdict, &executed.out))
    });
    live.finish();
    result
}

/// The run's results, printed, and what the run says of itself.
fn results(plan: &RunPlan, executed: &Executed) -> Result<Verdict> {
    let Executed { out, outcome, .. } = executed;
    let sc = &plan.scenario;
    let pages = plan
        .pages
        .then(|| teleop_viz::pages::scenario_sections(plan.scenario_file().as_deref(), &plan.overrides));
    let results =
        ResultsOf { dir: out, scenario: sc, clock: plan.clock, instance: &plan.instance, outcome, pages };
    let report = match &plan.split {
        None => convert(results)?,
        Some(split) => match split_results(results, split.role)? {
            Some(report) => report,
            None => return Ok(Verdict::of(outcome)),
        },
    };
    if plan.mcap {
        crate::results::export_mcap_beside(out)?;
    }
    crate::console::out(&comparison_table(std::slice::from_ref(&report.summary)));
    crate::console::out(&runtime_table(&report));
    for line in report.summary.hosts.iter().flat_map(|h| h.lines()) {
        crate::console::out(&line);
    }
    Ok(Verdict::of_summary(&report.summary, outcome.ending))
}
