//! `teleop paper --out DIR`: the paper's comparisons in one command (issues 12
//! and 25). All six controllers run the paper's scenario (MODEL §8) as `teleop
//! sim --controller all` does; the paper's figures 2 to 22 are drawn from their
//! CSVs under their numbers (`fig03_master_errors_vs_pd.svg`, `.png` and the
//! `.csv` of what it draws), and the reproduction table sets each beside the
//! paper's own (`paper.json`, and `report.html`, a page with every figure
//! embedded that a researcher can send).

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde::Serialize;
use teleop_common::scenario::Scenario;
use teleop_common::vocab::PerRole;
use teleop_record::rows::read_columns;

use crate::simulate::{ControllerChoice, SimConfig, print_results, simulate_config_traced};
use teleop_record::summary::{Summary, comparison_cells};
use teleop_viz::figures::{Traces, write};
use teleop_viz::paper::{self, Claim, PaperRow, RunColumns};
use teleop_viz::plots::{Section, page};

/// `paper.json`'s schema.
pub const PAPER_SCHEMA_VERSION: u32 = 1;

/// The file of the reproduction table.
pub const PAPER_JSON: &str = "paper.json";

/// The reproduction table and the claims as Markdown.
pub const PAPER_MD: &str = "paper.md";

/// `paper.json`: every figure beside the paper's, and the text's claims with
/// Teleop's verdicts.
#[derive(Debug, Serialize)]
struct PaperReport<'a> {
    schema_version: u32,
    figures: &'a [PaperRow],
    claims: &'a [Claim],
}

/// Each run's two CSVs, every tick, by controller.
fn read_runs(out: &Path, summaries: &[Summary]) -> Result<Vec<(String, RunColumns)>> {
    summaries
        .iter()
        .map(|s| {
            let dir = out.join(s.controller_label());
            let side = |f: &str| read_columns(&dir.join(f));
            Ok((
                s.controller_label(),
                PerRole {
                    master: side(teleop_record::dir::MASTER_CSV)?,
                    slave: side(teleop_record::dir::SLAVE_CSV)?,
                },
            ))
        })
        .collect()
}

/// `paper.json` and `paper.md`: the reproduction table and the claims.
fn write_tables(out: &Path, rows: &[PaperRow], claims: &[Claim]) -> Result<()> {
    let report = PaperReport { schema_version: PAPER_SCHEMA_VERSION, figures: rows, claims };
    teleop_record::dir::write_atomic(
        &out.join(PAPER_JSON),
        (serde_json::to_string_pretty(&report)? + "\n").as_bytes(),
    )?;
    // The same tables as Markdown, to paste into notes (docs/PAPER.md holds them).
    let markdown = format!(
        "## Figure by figure\n\n{}\n## The paper's claims\n\n{}",
        paper::table_markdown(rows),
        paper::markdown(&paper::claim_cells(claims))
    );
    teleop_record::dir::write_atomic(&out.join(PAPER_MD), markdown.as_bytes())?;
    Ok(())
}

/// The page: its header, the claims, the runs, Theorem 2, the figure table,
/// links and every figure embedded.
fn sections(
    out: &Path,
    summaries: &[Summary],
    code: ExitCode,
    rows: &[PaperRow],
    claims: &[Claim],
    embedded: Vec<(String, Vec<u8>)>,
) -> Vec<Section> {
    vec![
        Section::TextTable("This report".into(), header(out, summaries, code)),
        Section::Text("What the paper claims, and what Teleop measured".into(), vec![intro()]),
        Section::TextTable("The paper's claims".into(), paper::claim_cells(claims)),
        Section::Table("Teleop's runs of the paper's scenario".into(), comparison_cells(summaries)),
        Section::Text("Theorem 2's predicted time".into(), vec![THEOREM2.into()]),
        Section::TextTable(
            "Figure by figure: the paper's and Teleop's (docs/PAPER.md derives every difference)".into(),
            paper::table_cells(rows),
        ),
        Section::Links(
            "Each controller's own page (all its figures), and the data".into(),
            summaries
                .iter()
                .map(|s| (format!("{}/report.html", s.controller_label()), s.controller_label()))
                .chain([(PAPER_JSON.to_string(), PAPER_JSON.to_string())])
                .collect(),
        ),
        Section::Embedded(embedded),
    ]
}

/// What the page says of Theorem 2's predicted time, where it shows it.
const THEOREM2: &str = "The comparison table's last column, Thm 2 T, is Theorem 2's bound on the \
convergence time (reaching time T1, eq. 30, plus the sliding time T2, eq. 31), computed before the run \
from the initial errors, gains and inertia bounds (MODEL §9). It bounds the continuous-time system in \
free motion, without delay; the runs are discrete (1 kHz), delayed by 0.6 s each way, disturbed and \
pushed by the operator. It is not a prediction of the settle time the table measures, and the two are \
never compared as the same quantity.";

/// `teleop paper --out DIR [--force]`.
pub fn run(out: &Path, force: bool) -> Result<ExitCode> {
    teleop_record::dir::check_out_dir(out, force)?;
    let config = SimConfig {
        scenario: None,
        overrides: Default::default(),
        controller: ControllerChoice::All,
        plots: true,
        run_id: teleop_common::run_id::new_run_id(),
        started_unix_ns: Some(teleop_common::run_id::unix_now_ns()),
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
    let columns = read_runs(out, &summaries)?;
    let refs: Vec<(String, &RunColumns)> = columns.iter().map(|(k, c)| (k.clone(), c)).collect();
    let dt_s = sc.timing.dt_s();
    let figures = paper::paper_figures(&refs, dt_s);
    paper::write(out, &figures)?;
    let rows = paper::rows(&figures);
    let claims = paper::claims(&summaries, &refs, dt_s);
    write_tables(out, &rows, &claims)?;
    // Then the comparisons `--controller all` draws: every law on one axis.
    let comparisons = write(out, &teleop_viz::figures::comparison_figures(&labelled))?;
    let embedded = figures
        .iter()
        .map(|f| (f.caption.clone(), f.stem.clone()))
        .chain(comparisons.into_iter().map(|(stem, caption)| (caption, stem)))
        .map(|(caption, stem)| {
            let png = out.join(format!("{stem}.png"));
            Ok((caption, std::fs::read(&png).with_context(|| format!("reading {}", png.display()))?))
        })
        .collect::<Result<Vec<_>>>()?;
    let sections = sections(out, &summaries, code, &rows, &claims, embedded);
    let path = out.join(teleop_viz::pages::REPORT_HTML);
    std::fs::write(&path, page("Yang, Hua and Guan, reproduced by Teleop", &sections))?;
    std::fs::remove_file(&marker)?;
    crate::console::out(&format!(
        "the paper's figures 2-22 (each with its CSV), paper.json and report.html in {}",
        out.display()
    ));
    Ok(code)
}

fn intro() -> String {
    "The paper (Yang, Hua and Guan, section IV) compares its adaptive fuzzy NFTSM controller with three \
     classic teleoperation laws (P+d: Figs. 3-5, PD+d: Figs. 6-8, DFF: Figs. 9-11) and two terminal \
     sliding-mode laws (NTSM, eq. 45: Figs. 12-13; NFTSM', eq. 46: Figs. 14-15) on a two-link master and \
     slave under a 0.6 s delay each way, pushed by the human force of Fig. 2. Teleop ran the same scenario \
     with every one of them (MODEL §8); the tables below give each claim's measured verdict and each \
     figure beside the paper's axis and legend."
        .into()
}

/// The page's header: when, which Teleop, what was run and how it ended.
fn header(out: &Path, summaries: &[Summary], code: ExitCode) -> Vec<Vec<String>> {
    let now = time::OffsetDateTime::now_utc()
        .format(time::macros::format_description!("[year]-[month]-[day] [hour]:[minute]:[second] UTC"))
        .unwrap_or_else(|_| "unknown".into());
    let outcomes: Vec<String> = summaries
        .iter()
        .map(|s| {
            format!(
                "{} {}",
                s.controller_label(),
                serde_json::to_value(s.outcome)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default()
            )
        })
        .collect();
    let exit = if code == ExitCode::SUCCESS { "0" } else { "non-zero (see the comparison table)" };
    [
        ("date", now),
        ("Teleop", format!("{} (commit {})", env!("CARGO_PKG_VERSION"), env!("TELEOP_COMMIT"))),
        ("command", format!("teleop paper --out {}", out.display())),
        ("scenario", "paper (scenarios/paper.toml; MODEL §8): T_m = T_s = 0.6 s, 6 s at 1 kHz".into()),
        ("outcome", format!("{}; exit code {exit}", outcomes.join(", "))),
    ]
    .into_iter()
    .fold(vec![vec!["".to_string(), "this run".to_string()]], |mut rows, (k, v)| {
        rows.push(vec![k.to_string(), v]);
        rows
    })
}
