//! `teleop paper --out DIR`: the paper's comparisons in one command (issue 12).
//! All six controllers run the paper's scenario (MODEL §8) as `teleop sim
//! --controller all` does, and the paper's figures 2 to 22 are drawn from
//! them under their numbers (`fig03_master_errors_vs_pd.png`, …), placed in
//! the paper's order with its captions in `DIR/report.html`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use teleop_common::scenario::Scenario;

use crate::simulate::{ControllerChoice, SimConfig, print_results, simulate_config_traced};
use teleop_record::summary::comparison_table;
use teleop_viz::figures::{Traces, paper_figures, write};
use teleop_viz::plots::{Section, page};

/// What the paper claims of each comparison (section IV), beside the figures.
const CLAIMS: &str = "The paper (section IV) compares the adaptive fuzzy NFTSM controller with three \
classic teleoperation laws (P+d: Figs. 3-5, PD+d: Figs. 6-8, DFF: Figs. 9-11) and with two terminal \
sliding-mode laws (NTSM: Figs. 12-13, FTSM: Figs. 14-15) on a two-link master and slave under a 0.6 s \
delay each way, with the human force of Fig. 2. It claims that NFTSM synchronises much faster than the \
classic laws, faster than NTSM and FTSM, with bounded torques (Figs. 17-18), sliding surfaces that reach \
zero (Fig. 16) and bounded adaptive parameters (Figs. 19-22). Teleop's runs of the same scenario are \
below; the comparison table gives the figures (settle time, IAE) the claims rest on.";

/// `teleop paper --out DIR [--force]`.
pub fn run(out: &Path, force: bool) -> Result<ExitCode> {
    teleop_record::dir::check_out_dir(out, force)?;
    let config = SimConfig {
        scenario: None,
        overrides: Default::default(),
        controller: ControllerChoice::All,
        plots: true,
        run_id: teleop_common::run_id::new_run_id(),
        scenario_sha256: None,
    };
    let sc = Scenario::paper();
    let runs = simulate_config_traced(&config, &sc, out)?;
    let summaries: Vec<_> = runs.iter().map(|(s, _)| s.clone()).collect();
    let code = print_results(&sc, &summaries, out);
    let labelled: Vec<(String, &Traces)> =
        runs.iter().filter_map(|(s, t)| Some((s.controller_label(), t.as_ref()?))).collect();
    // The paper's figures and page are written after the simulations: partial
    // until the marker goes.
    let marker = out.join(crate::simulate::INCOMPLETE_MARKER);
    teleop_record::rows::write_replacing(
        &marker,
        "teleop paper was writing its figures here and did not finish: run teleop paper again\n",
    )?;
    let mut figures = write(out, &paper_figures(&labelled))?;
    // Then the comparisons `--controller all` draws: every law on one axis.
    figures.extend(write(out, &teleop_viz::figures::comparison_figures(&labelled))?);
    let subdirs: Vec<(String, String)> = summaries
        .iter()
        .map(|s| (format!("{}/report.html", s.controller_label()), s.controller_label()))
        .collect();
    let sections = vec![
        Section::Pre("What the paper claims".into(), CLAIMS.into()),
        Section::Pre("Teleop's runs of the paper's scenario".into(), comparison_table(&summaries)),
        Section::Links("Each controller's own page (all its figures)".into(), subdirs),
        Section::Figures(figures),
    ];
    let path = out.join(teleop_viz::pages::REPORT_HTML);
    std::fs::write(&path, page("Yang, Hua and Guan, reproduced by Teleop", &sections))?;
    std::fs::remove_file(&marker)?;
    crate::console::out(&format!("the paper's figures 2-22 and report.html in {}", out.display()));
    Ok(code)
}
