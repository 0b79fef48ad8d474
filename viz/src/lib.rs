//! Teleop's plots, figures and pages (issue 24): drawn from a
//! [`teleop_record::summary::Summary`] and data handed in, never from logs.
//!
//! - [`plots`]: one plot as SVG and PNG (lines, heat maps, histograms) and
//!   the HTML page around them.
//! - [`figures`]: the figures of a run or simulation (MODEL §8) and the
//!   paper's figures 2 to 22 under their numbers.
//! - [`pages`]: `report.html` of one run and of a comparison.
//! - [`soak`]: a soak's plots and `soak.html`.
//! - [`sweep`]: a sweep's figures and `sweep.html`.

pub mod chart;
pub mod figures;
pub mod pages;
pub mod paper;
pub mod plots;
pub mod soak;
pub mod sweep;

use std::sync::OnceLock;

static WARN: OnceLock<fn(&str)> = OnceLock::new();

/// Where this crate's warnings go (the launcher's console and `launch.log`);
/// without one, to stderr. Set once, before drawing.
pub fn set_warning_sink(sink: fn(&str)) {
    let _ = WARN.set(sink);
}

/// Says `line` where [`set_warning_sink`] asked.
pub(crate) fn warn(line: &str) {
    match WARN.get() {
        Some(sink) => sink(line),
        None => {
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "{line}");
        }
    }
}
