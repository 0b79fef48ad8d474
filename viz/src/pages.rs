//! `report.html`: one self-contained page per output directory (issue 12) —
//! the tables Teleop prints, every figure, and the scenario and profiles
//! that ran.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_common::network::Profile;
use teleop_common::scenario::{Overrides, PAPER_TOML};

use crate::plots::{Section, page};
use teleop_record::summary::{Summary, comparison_table, safety_lines};

/// The page's file name in every output directory.
pub const REPORT_HTML: &str = teleop_record::dir::REPORT_PAGE;

/// The scenario as it ran: the file's text (the paper's when none) and the
/// command line's overrides.
pub fn scenario_sections(scenario: Option<&Path>, overrides: &Overrides) -> Vec<Section> {
    let (name, text) = match scenario {
        Some(p) => (
            p.display().to_string(),
            std::fs::read_to_string(p).unwrap_or_else(|e| format!("(could not read it now: {e})")),
        ),
        None => ("the paper's (scenarios/paper.toml)".to_string(), PAPER_TOML.to_string()),
    };
    let mut out = vec![Section::Pre(format!("Scenario: {name}"), text)];
    if *overrides != Overrides::default() {
        let json = serde_json::to_string_pretty(overrides).unwrap_or_default();
        out.push(Section::Pre("Command-line overrides".into(), json));
    }
    out
}

/// Each profile that ran (by the summary's network), with its text.
fn profile_sections(s: &Summary) -> Vec<Section> {
    let mut names: Vec<&str> = [&s.network.m2s, &s.network.s2m]
        .iter()
        .flat_map(|d| d.segments.iter().map(|g| g.profile.as_str()))
        .filter(|n| *n != "constant")
        .collect();
    names.sort_unstable();
    names.dedup();
    names
        .into_iter()
        .map(|n| {
            let text = Profile::text_of(n)
                .unwrap_or_else(|_| "(not in the library: its figures are in summary.json)".into());
            Section::Pre(format!("Profile {n}"), text)
        })
        .collect()
}

/// The page of one simulation or run: `extra` holds the run's own tables
/// (timing, channel).
pub fn single(
    dir: &Path,
    title: &str,
    s: &Summary,
    extra: Option<String>,
    scenario: Vec<Section>,
    figures: Vec<(String, String)>,
) -> Result<()> {
    let mut sections = vec![Section::Pre("Results".into(), comparison_table(std::slice::from_ref(s)))];
    if let Some(e) = extra {
        sections.push(Section::Pre("Loops and channel".into(), e));
    }
    sections
        .push(Section::Pre("Network: each profile segment, configured → achieved".into(), s.network.lines()));
    sections.push(Section::Pre("Safety and outcome".into(), safety_lines(s)));
    sections.extend(scenario);
    sections.extend(profile_sections(s));
    sections.push(Section::Figures(figures));
    sections.push(Section::Links(
        "Files".into(),
        [teleop_record::dir::MASTER_CSV, teleop_record::dir::SLAVE_CSV, teleop_record::dir::SUMMARY]
            .iter()
            .filter(|f| dir.join(f).exists())
            .map(|f| (f.to_string(), f.to_string()))
            .collect(),
    ));
    let path = dir.join(REPORT_HTML);
    std::fs::write(&path, page(title, &sections)).with_context(|| format!("writing {}", path.display()))
}

/// The page of several controllers' runs: the comparison table, the
/// comparison figures and a link to each run's own page.
pub fn comparison(
    dir: &Path,
    title: &str,
    summaries: &[Summary],
    subdirs: &[String],
    scenario: Vec<Section>,
    figures: Vec<(String, String)>,
) -> Result<()> {
    let mut sections = vec![Section::Pre("Comparison".into(), comparison_table(summaries))];
    if let Some(first) = summaries.first() {
        sections.push(Section::Pre("Network (the same for every controller)".into(), first.network.lines()));
    }
    sections.push(Section::Links(
        "Each controller".into(),
        subdirs.iter().map(|d| (format!("{d}/{REPORT_HTML}"), d.clone())).collect(),
    ));
    sections.extend(scenario);
    sections.push(Section::Figures(figures));
    let path = dir.join(REPORT_HTML);
    std::fs::write(&path, page(title, &sections)).with_context(|| format!("writing {}", path.display()))
}
