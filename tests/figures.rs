//! Figures and pages (issue 12): every sim, run and `teleop paper` writes its
//! figures as valid SVG and PNG and a `report.html` that links every one.

mod support;

use std::path::Path;
use std::time::Duration;

use support::{instance, run_with_watchdog, teleop};

const LIMIT: Duration = Duration::from_secs(120);

/// The figures `report.html` in `dir` shows, each checked: the SVG is an SVG
/// holding its caption's first word, the PNG a PNG.
fn linked_figures(dir: &Path) -> Vec<String> {
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
    assert!(html.starts_with("<!doctype html>") && html.ends_with("</html>\n"), "not a whole page");
    assert!(!html.contains("http://") && !html.contains("https://"), "the page must work offline");
    let stems: Vec<String> = html
        .split("<img src=\"")
        .skip(1)
        .map(|s| s.split(".svg\"").next().expect("stem").to_string())
        .collect();
    for stem in &stems {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(svg.starts_with("<svg"), "{stem}.svg is not an SVG");
        // Drawn data: a polyline of more than 10 points (a legend's sample line has 2).
        let longest = svg
            .split("points=\"")
            .skip(1)
            .map(|p| p.split('"').next().unwrap_or("").split(' ').count())
            .max();
        assert!(longest.is_some_and(|n| n > 10), "{stem}.svg has no data line");
        let png =
            std::fs::read(dir.join(format!("{stem}.png"))).unwrap_or_else(|e| panic!("{stem}.png: {e}"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        assert!(html.contains(&format!("href=\"{stem}.png\"")), "{stem}: no link to the PNG");
    }
    // And every figure in the directory is on the page.
    for e in std::fs::read_dir(dir).expect("dir").flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "svg") {
            let stem = p.file_stem().and_then(|s| s.to_str()).expect("utf8").to_string();
            assert!(stems.contains(&stem), "{stem}.svg is not on report.html");
        }
    }
    stems
}

fn sim(dir: &Path, args: &[&str]) {
    let mut c = teleop();
    c.arg("sim").args(args).arg("--out").arg(dir);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_simulation_draws_the_papers_set_for_each_side_and_a_page_that_shows_them() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("sim");
    sim(&out, &["--tm", "0.3"]);
    let stems = linked_figures(&out);
    for want in [
        "human_force",
        "master_errors",
        "slave_errors",
        "master_torques",
        "slave_torques",
        "master_sliding_surface",
        "slave_fuzzy_weights",
        "master_upper_bound",
        "positions_joint1",
        "positions_joint2",
    ] {
        assert!(stems.iter().any(|s| s == want), "no {want} in {stems:?}");
    }
    // Free motion: no contact figure; a simulation has no achieved-delay figure.
    assert!(!stems.iter().any(|s| s == "environment_torque" || s == "achieved_delay"), "{stems:?}");
    let svg = std::fs::read_to_string(out.join("positions_joint1.svg")).expect("svg");
    for series in ["master q", "slave q", "slave as the master saw it", "master as the slave saw it"] {
        assert!(svg.contains(series), "positions_joint1.svg lacks the series {series:?}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    assert!(html.contains("Scenario: the paper") && html.contains("tm_s"), "the scenario is on the page");
    assert!(html.contains("master.csv") && html.contains("summary.json"));
    // --no-plots: none of it.
    let bare = tmp.path().join("bare");
    sim(&bare, &["--no-plots"]);
    assert!(!bare.join("report.html").exists());
    assert!(
        !std::fs::read_dir(&bare)
            .expect("dir")
            .flatten()
            .any(|e| e.path().extension().is_some_and(|x| x == "png"))
    );
}

#[test]
fn baselines_have_no_sliding_surface_figure_and_a_wall_contact_is_drawn() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("wall.toml");
    std::fs::write(
        &sc,
        "name = \"wall\"\nduration_s = 2.0\n[master.controller]\nkind = \"pd\"\n[slave.controller]\nkind = \"pd\"\n\
         [slave.environment]\nkind = \"wall\"\njoint = 2\nposition_rad = 0.36\nstiffness_nm_per_rad = 500\n",
    )
    .expect("write");
    let out = tmp.path().join("sim");
    sim(&out, &[sc.to_str().expect("utf8")]);
    let stems = linked_figures(&out);
    assert!(stems.iter().any(|s| s == "environment_torque"), "{stems:?}");
    assert!(!stems.iter().any(|s| s.contains("sliding_surface") || s.contains("fuzzy")), "{stems:?}");
}

#[test]
fn every_controller_is_compared_on_one_axis_per_quantity() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("all");
    sim(&out, &["--controller", "all"]);
    let stems = linked_figures(&out);
    assert_eq!(stems.iter().filter(|s| s.starts_with("compare_")).count(), 8, "{stems:?}");
    let svg = std::fs::read_to_string(out.join("compare_slave_errors_joint1.svg")).expect("svg");
    for k in ["nftsm", "ntsm", "ftsm", "pd", "pdd", "dff"] {
        // plotters writes each legend entry as `<text …>\nLABEL\n</text>`.
        assert!(svg.contains(&format!(">\n{k}\n</text>")), "compare_slave_errors_joint1.svg lacks {k}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    for k in ["nftsm", "dff"] {
        assert!(html.contains(&format!("href=\"{k}/report.html\"")), "no link to {k}'s page");
        linked_figures(&out.join(k));
    }
}

#[test]
fn a_run_draws_the_achieved_delay_and_the_safety_states() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = tmp.path().join("run.toml");
    std::fs::write(
        &sc,
        "name = \"run\"\nduration_s = 2.0\n[network]\ntm_s = 0.1\nts_s = 0.1\n\
         [[faults]]\nat_s = 0.8\nkind = \"blackout\"\nduration_s = 0.3\ntarget = \"m2s\"\n",
    )
    .expect("write");
    let out = tmp.path().join("run");
    let mut c = teleop();
    c.args(["run", "--clock", "virtual", "--instance", &instance("figs")]).arg(&sc).arg("--out").arg(&out);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stems = linked_figures(&out);
    for want in ["achieved_delay", "channel_delay", "safety_states", "master_errors", "positions_joint2"] {
        assert!(stems.iter().any(|s| s == want), "no {want} in {stems:?}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    assert!(
        html.contains("Loops and channel") && html.contains("link_lost"),
        "the run's tables are on the page"
    );
    // teleop report rebuilds the page and the figures.
    std::fs::remove_file(out.join("report.html")).expect("rm");
    std::fs::remove_file(out.join("achieved_delay.png")).expect("rm");
    let mut c = teleop();
    c.arg("report").arg(&out);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    linked_figures(&out);
}

/// The block of `docs/PAPER.md` between `<!-- NAME:begin -->` and
/// `<!-- NAME:end -->`.
fn paper_md_block(name: &str) -> String {
    let md = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/PAPER.md"))
        .expect("docs/PAPER.md");
    let begin = format!("<!-- {name}:begin -->\n");
    let start = md.find(&begin).unwrap_or_else(|| panic!("PAPER.md has no {begin}")) + begin.len();
    let end = md[start..].find(&format!("<!-- {name}:end -->")).expect("end marker") + start;
    md[start..end].to_string()
}

#[test]
fn the_paper_is_reproduced_in_one_command_with_its_figures_in_its_order() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("paper");
    let mut c = teleop();
    c.args(["paper", "--out"]).arg(&out);
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    assert!(html.starts_with("<!doctype html>") && html.ends_with("</html>\n"), "not a whole page");
    assert!(!html.contains("http://") && !html.contains("https://"), "the page must work offline");
    // Self-contained: every image is embedded, one for each figure of the
    // directory, each the bytes of its PNG, in the paper's order.
    let images: Vec<(&str, &str)> = html
        .split("<h2>")
        .skip(1)
        .filter_map(|s| {
            let (caption, rest) = s.split_once("</h2>")?;
            let src = rest.split("<img src=\"").nth(1)?.split('"').next()?;
            Some((caption, src))
        })
        .collect();
    let svgs = std::fs::read_dir(&out)
        .expect("dir")
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "svg"))
        .count();
    assert_eq!(images.len(), svgs, "one embedded image per figure");
    assert!(!html.contains(".svg\""), "no figure is linked instead of embedded");
    let numbers: Vec<u32> =
        images.iter().filter_map(|(c, _)| c.strip_prefix("Fig. ")?.split('.').next()?.parse().ok()).collect();
    assert_eq!(numbers, (2..=22).collect::<Vec<u32>>(), "figures 2 to 22, in order");
    let fig = |n: u32| -> String {
        let prefix = format!("fig{n:02}_");
        std::fs::read_dir(&out)
            .expect("dir")
            .flatten()
            .filter_map(|e| e.file_name().into_string().ok())
            .find(|f| f.starts_with(&prefix) && f.ends_with(".png"))
            .expect("png")
    };
    use base64::Engine as _;
    let first = images[0].1.strip_prefix("data:image/png;base64,").expect("a PNG data URI");
    let png = std::fs::read(out.join(fig(2))).expect("png");
    assert_eq!(base64::engine::general_purpose::STANDARD.decode(first).expect("base64"), png);
    // Every table, and the header naming what ran.
    for heading in ["This report", "The paper&#x27;s claims", "Figure by figure"] {
        let h = heading.replace("&#x27;", "'");
        assert!(html.contains(&format!("<h2>{h}")), "no {h} table");
    }
    assert!(html.matches("<table>").count() >= 3);
    for field in [">date<", " UTC<", "commit ", "teleop paper --out", "nftsm completed", "Theorem 2"] {
        assert!(html.contains(field), "the page lacks {field}");
    }
    // Each figure's CSV beside it, with its legend's columns.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paper.json")).expect("paper.json"))
            .expect("json");
    let rows: Vec<teleop_viz::paper::PaperRow> =
        serde_json::from_value(report["figures"].clone()).expect("rows");
    assert_eq!(rows.len(), 21);
    for r in &rows {
        let csv = fig(u32::from(r.figure)).replace(".png", ".csv");
        let text = std::fs::read_to_string(out.join(&csv)).expect("csv");
        let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
        assert_eq!(header[0], "t_s", "{csv}");
        for l in &r.teleop_legend {
            assert!(header.contains(&l.as_str()), "{csv} lacks {l}");
        }
        assert_eq!(text.lines().count(), 6001, "{csv}: every tick");
        // Every value drawn lies inside the axes drawn, and the paper's axis
        // is inside those.
        let [lo, hi] = r.drawn_axis;
        assert!(
            lo <= r.paper_axis[0] && hi >= r.paper_axis[1],
            "{csv}: {:?} {:?}",
            r.drawn_axis,
            r.paper_axis
        );
        for line in text.lines().skip(1) {
            let mut cells = line.split(',').map(|c| c.parse::<f64>().expect("number"));
            let t = cells.next().expect("t_s");
            assert!((0.0..=6.0).contains(&t), "{csv}: t = {t}");
            for v in cells.filter(|v| v.is_finite()) {
                assert!(v >= lo - 1e-3 && v <= hi + 1e-3, "{csv}: {v} outside [{lo}, {hi}]");
            }
        }
    }
    // docs/PAPER.md holds the same tables as paper.json.
    assert_eq!(
        paper_md_block("figures"),
        teleop_viz::paper::table_markdown(&rows),
        "docs/PAPER.md's figure table is not paper.json's (paste teleop_viz::paper::table_markdown of a fresh run)"
    );
    let claims: Vec<teleop_viz::paper::Claim> =
        serde_json::from_value(report["claims"].clone()).expect("claims");
    assert_eq!(
        paper_md_block("claims"),
        teleop_viz::paper::markdown(&teleop_viz::paper::claim_cells(&claims)),
        "docs/PAPER.md's claims table is not paper.json's"
    );
}
