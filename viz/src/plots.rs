//! The soak's pictures: latency histograms on log–log axes and time series of
//! p99, misses and RSS per interval, each as SVG and PNG (plotters), and a small
//! `soak.html` that shows them beside the figures of `soak.json`.
//!
//! PNG text is rasterised with ab_glyph from DejaVu Sans bytes compiled into the
//! binary (the `dejavu` crate), so rendering needs no system fonts.

use std::fmt::Write as _;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

mod heatmap;

/// Figure size (px) of every plot.
const SIZE: (u32, u32) = (960, 540);

/// Series colours, in order (colour-blind safe, Okabe–Ito, then black and
/// greys for the ten fuzzy weights).
const COLOURS: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
    RGBColor(120, 120, 120),
    RGBColor(153, 0, 0),
];

/// Bins per decade of the log-spaced latency histograms.
const BINS_PER_DECADE: f64 = 10.0;

/// A named histogram of latencies (values in ns).
#[derive(Debug)]
pub struct LatencyHist<'a> {
    /// Legend label.
    pub label: String,
    /// The histogram (ns).
    pub hist: &'a Histogram<u64>,
}

/// A named time series.
#[derive(Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

/// A horizontal reference line (a baseline's p99, say).
#[derive(Debug)]
pub struct Reference {
    /// Legend label.
    pub label: String,
    /// Its y value.
    pub y: f64,
}

/// One picture.
#[derive(Debug)]
pub enum Plot<'a> {
    /// Fraction of samples per log-spaced latency bin, log–log.
    Histogram {
        /// Title.
        title: String,
        /// x axis label (what the latency is).
        x_label: String,
        /// The histograms.
        series: Vec<LatencyHist<'a>>,
    },
    /// Lines over time.
    Lines {
        /// Title.
        title: String,
        /// x axis label.
        x_label: String,
        /// y axis label.
        y_label: String,
        /// Log y axis (latencies) or linear (counts, memory).
        log_y: bool,
        /// The lines.
        series: Vec<Series>,
        /// Horizontal reference lines.
        references: Vec<Reference>,
    },
    /// A value per cell of a grid of two axes, coloured (viridis-like) and
    /// written in the cell; an empty cell is grey.
    Heatmap {
        /// Title.
        title: String,
        /// x axis label.
        x_label: String,
        /// y axis label.
        y_label: String,
        /// The x axis's values, one per column.
        x_ticks: Vec<String>,
        /// The y axis's values, one per row.
        y_ticks: Vec<String>,
        /// `cells[row][column]`.
        cells: Vec<Vec<Option<f64>>>,
        /// How a value is coloured, shown in a bar right of the grid.
        scale: HeatScale,
    },
}

/// How a [`Plot::Heatmap`] colours its cells.
#[derive(Debug, Clone, PartialEq)]
pub enum HeatScale {
    /// Viridis-like from `lo` to `hi` (one scale for every map of a metric,
    /// so that maps compare), its colour bar labelled `label`.
    Continuous {
        /// The value of the darkest colour.
        lo: f64,
        /// The value of the brightest colour.
        hi: f64,
        /// The bar's label (the metric, with its unit).
        label: String,
    },
    /// A value `i` is category `i`: its colour and name, in the legend.
    Categories(Vec<(String, RGBColor)>),
}

impl Plot<'_> {
    fn title(&self) -> &str {
        match self {
            Plot::Histogram { title, .. } | Plot::Lines { title, .. } | Plot::Heatmap { title, .. } => title,
        }
    }
}

/// An axis label: no decimals at or above 10, at most two below.
pub(crate) fn number(v: f64) -> String {
    // No "-0" where an axis crosses zero.
    let v = if v.abs() < 1e-9 { 0.0 } else { v };
    if v.abs() >= 10.0 || v == v.trunc() {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font; an error here would only mean PNGs
        // without text, which the caller's check on the file would not catch, so
        // say it.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular()).is_err() {
            crate::warn("teleop: the embedded DejaVu Sans font did not load; PNG plots will have no text");
        }
    });
}

/// Log-spaced bins `[lo, hi)` (µs) with the fraction of each histogram's
/// samples in them, from 1 µs to just past the largest value.
fn log_bins(h: &Histogram<u64>, max_us: f64) -> Vec<(f64, f64, f64)> {
    let total = h.len().max(1) as f64;
    let step = 10f64.powf(1.0 / BINS_PER_DECADE);
    let mut bins = Vec::new();
    let mut lo = 1.0_f64;
    while lo < max_us * step {
        let hi = lo * step;
        let count = h.count_between((lo * 1e3) as u64, (hi * 1e3) as u64 - 1);
        bins.push((lo, hi, count as f64 / total));
        lo = hi;
    }
    // Values below 1 µs go in the first bin.
    if let Some(first) = bins.first_mut() {
        first.2 += h.count_between(0, 999) as f64 / total;
    }
    bins
}

/// The legend box, the same on every plot.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &Plot<'_>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {}: {e}", plot.title());
    root.fill(&WHITE).map_err(e)?;
    match plot {
        Plot::Histogram { title, x_label, series } => {
            let max_us =
                series.iter().map(|s| s.hist.max() as f64 / 1e3).fold(10.0, f64::max).max(10.0) * 1.5;
            let bins: Vec<_> = series.iter().map(|s| log_bins(s.hist, max_us)).collect();
            let smallest = series.iter().map(|s| 1.0 / s.hist.len().max(1) as f64).fold(1.0, f64::min);
            let floor = smallest / 2.0;
            let mut chart = ChartBuilder::on(root)
                .caption(title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(72)
                .build_cartesian_2d((1f64..max_us).log_scale(), (floor..1.5f64).log_scale())
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc(x_label.as_str())
                .x_label_formatter(&|v| number(*v))
                .y_desc("fraction of samples")
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()
                .map_err(e)?;
            for (i, (s, b)) in series.iter().zip(&bins).enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                // A step outline; empty bins drop to the floor.
                let mut pts = Vec::with_capacity(b.len() * 2);
                for &(lo, hi, f) in b {
                    let y = if f > 0.0 { f } else { floor };
                    pts.push((lo, y));
                    pts.push((hi, y));
                }
                chart
                    .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                    .map_err(e)?
                    .label(format!("{} (n = {})", s.label, s.hist.len()))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
            }
            legend(&mut chart).map_err(e)?;
        }
        Plot::Lines { series, references, log_y, .. } => {
            let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
            let x_max = xs.fold(1.0, f64::max);
            let ys: Vec<f64> = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .chain(references.iter().map(|r| r.y))
                .collect();
            let y_max = ys.iter().copied().fold(f64::MIN, f64::max);
            let y_min = ys.iter().copied().fold(f64::MAX, f64::min);
            // Headroom above the data for the legend box (upper right).
            if *log_y {
                let lo = ys.iter().copied().filter(|&y| y > 0.0).fold(f64::MAX, f64::min);
                let lo = if lo == f64::MAX { 1.0 } else { lo };
                let hi = if y_max > lo { y_max * 8.0 } else { lo * 10.0 };
                draw_lines(root, plot, 0.0..x_max, (lo / 2.0..hi).log_scale())?;
            } else {
                // A margin below the lowest point: a thick line on the plot's
                // edge is otherwise drawn over the axis labels in PNG.
                let base = y_min.min(0.0);
                let span = if y_max > base { y_max - base } else { 1.0 };
                let lo = base - span * 0.03;
                let hi = if y_max > base { y_max + span * 0.4 } else { base + 1.0 };
                draw_lines(root, plot, 0.0..x_max, lo..hi)?;
            }
        }
        Plot::Heatmap { .. } => heatmap::draw_heatmap(root, plot)?,
    }
    root.present().map_err(e)?;
    Ok(())
}

fn draw_lines<DB: DrawingBackend, Y>(
    root: &DrawingArea<DB, Shift>,
    plot: &Plot<'_>,
    x: Range<f64>,
    y: Y,
) -> Result<()>
where
    DB::ErrorType: 'static,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let Plot::Lines { title, x_label, y_label, series, references, .. } = plot else {
        return Ok(());
    };
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {title}: {e}");
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(x.clone(), y)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_label.as_str())
        .y_desc(y_label.as_str())
        .x_label_formatter(&|v| number(*v))
        .y_label_formatter(&|v| number(*v))
        .draw()
        .map_err(e)?;
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        // A zigzag (the min/max envelope of a noisy signal) drawn 2 px wide
        // grows miter spikes past the axes in PNG: such series are drawn 1 px wide.
        let (lo, hi) =
            s.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p.1), h.max(p.1)));
        let step = (hi - lo) * 0.01;
        let reversals = s
            .points
            .windows(3)
            .filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0 && (w[1].1 - w[0].1).abs() > step)
            .count();
        let width = if s.points.len() > 100 && reversals * 5 > s.points.len() { 1 } else { 2 };
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), colour.stroke_width(width)))
            .map_err(e)?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        if s.points.len() == 1 {
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, colour.filled()))).map_err(e)?;
        }
    }
    for (i, r) in references.iter().enumerate() {
        let colour = COLOURS[(series.len() + i) % COLOURS.len()];
        let dashed = DashedLineSeries::new([(x.start, r.y), (x.end, r.y)], 8, 6, colour.stroke_width(2));
        chart
            .draw_series(dashed)
            .map_err(e)?
            .label(r.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    legend(&mut chart).map_err(e)?;
    Ok(())
}

/// Writes `<stem>.svg` and `<stem>.png` into `dir`.
pub fn save(dir: &Path, stem: &str, plot: &Plot<'_>) -> Result<()> {
    register_font();
    let svg = dir.join(format!("{stem}.svg"));
    draw(&SVGBackend::new(&svg, SIZE).into_drawing_area(), plot)
        .with_context(|| format!("writing the figure {}", svg.display()))?;
    let png = dir.join(format!("{stem}.png"));
    draw(&BitMapBackend::new(&png, SIZE).into_drawing_area(), plot)
        .with_context(|| format!("writing the figure {}", png.display()))?;
    Ok(())
}

/// Escapes text for HTML.
pub fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The soak's page: a title, tables (rows of cells, first row the header), the
/// pictures (`stem`, caption) and a link to `soak.json` ([`page`]'s layout).
pub fn html(title: &str, tables: &[(String, Vec<Vec<String>>)], pictures: &[(&str, &str)]) -> String {
    let mut sections: Vec<Section> =
        tables.iter().map(|(c, rows)| Section::Table(c.clone(), rows.clone())).collect();
    sections.push(Section::Figures(pictures.iter().map(|(s, c)| (s.to_string(), c.to_string())).collect()));
    sections.push(Section::Links(
        "Numbers and serialised histograms".into(),
        vec![("soak.json".into(), "soak.json".into())],
    ));
    page(title, &sections)
}

/// One part of an HTML page.
#[derive(Debug, Clone)]
pub enum Section {
    /// A table: caption, rows of cells (the first row is the header).
    Table(String, Vec<Vec<String>>),
    /// Preformatted text (a printed table, a scenario file): caption, text.
    Pre(String, String),
    /// Figures `(stem, caption)`: each shown as its SVG, linked to its PNG.
    Figures(Vec<(String, String)>),
    /// Links: caption, `(href, text)`.
    Links(String, Vec<(String, String)>),
    /// Paragraphs of text (wrapped): caption, paragraphs.
    Text(String, Vec<String>),
    /// A table of text (left-aligned, wrapped cells): caption, rows (the
    /// first row the header).
    TextTable(String, Vec<Vec<String>>),
    /// Figures embedded in the page (it needs no other file): `(caption,
    /// PNG bytes)` each.
    Embedded(Vec<(String, Vec<u8>)>),
}

/// A self-contained HTML page (no script, no network: it works opened from
/// disk): a title and its sections.
pub fn page(title: &str, sections: &[Section]) -> String {
    let mut s = String::new();
    let t = html_escape(title);
    let _ = write!(
        s,
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}\n\
         table {{ border-collapse: collapse; margin-bottom: 1.5em; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }}\n\
         th:first-child, td:first-child {{ text-align: left; }}\n\
         pre {{ background: #f6f6f6; padding: 0.8em; overflow-x: auto; }}\n\
         img {{ width: 100%; border: 1px solid #ddd; }}\n</style>\n</head>\n<body>\n<h1>{t}</h1>\n"
    );
    for section in sections {
        match section {
            Section::Table(caption, rows) => {
                let _ = writeln!(s, "<h2>{}</h2>\n<table>", html_escape(caption));
                for (i, row) in rows.iter().enumerate() {
                    let cell = if i == 0 { "th" } else { "td" };
                    s.push_str("<tr>");
                    for c in row {
                        let _ = write!(s, "<{cell}>{}</{cell}>", html_escape(c));
                    }
                    s.push_str("</tr>\n");
                }
                s.push_str("</table>\n");
            }
            Section::Pre(caption, text) => {
                let _ = writeln!(s, "<h2>{}</h2>\n<pre>{}</pre>", html_escape(caption), html_escape(text));
            }
            Section::Figures(figures) => {
                for (stem, caption) in figures {
                    let _ = writeln!(
                        s,
                        "<h2>{c}</h2>\n<p><a href=\"{stem}.png\"><img src=\"{stem}.svg\" alt=\"{c}\"></a></p>",
                        c = html_escape(caption),
                        stem = html_escape(stem)
                    );
                }
            }
            Section::Text(caption, paragraphs) => {
                let _ = writeln!(s, "<h2>{}</h2>", html_escape(caption));
                for p in paragraphs {
                    let _ = writeln!(s, "<p>{}</p>", html_escape(p));
                }
            }
            Section::TextTable(caption, rows) => {
                let _ = writeln!(s, "<h2>{}</h2>\n<table>", html_escape(caption));
                for (i, row) in rows.iter().enumerate() {
                    let cell = if i == 0 { "th" } else { "td" };
                    s.push_str("<tr>");
                    for c in row {
                        let _ = write!(
                            s,
                            "<{cell} style=\"text-align: left; vertical-align: top\">{}</{cell}>",
                            html_escape(c)
                        );
                    }
                    s.push_str("</tr>\n");
                }
                s.push_str("</table>\n");
            }
            Section::Embedded(figures) => {
                use base64::Engine as _;
                for (caption, png) in figures {
                    let data = base64::engine::general_purpose::STANDARD.encode(png);
                    let _ = writeln!(
                        s,
                        "<h2>{c}</h2>\n<p><img src=\"data:image/png;base64,{data}\" alt=\"{c}\"></p>",
                        c = html_escape(caption)
                    );
                }
            }
            Section::Links(caption, links) => {
                let _ = writeln!(s, "<h2>{}</h2>\n<ul>", html_escape(caption));
                for (href, text) in links {
                    let _ =
                        writeln!(s, "<li><a href=\"{}\">{}</a></li>", html_escape(href), html_escape(text));
                }
                s.push_str("</ul>\n");
            }
        }
    }
    s.push_str("</body>\n</html>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_bins_hold_every_sample_once() {
        let mut h = Histogram::<u64>::new(3).expect("hist");
        for v in [200u64, 5_000, 5_100, 80_000, 80_000, 3_000_000] {
            h.record(v).expect("record");
        }
        let bins = log_bins(&h, 4_000.0);
        let total: f64 = bins.iter().map(|b| b.2).sum();
        assert!((total - 1.0).abs() < 1e-12, "fractions sum to {total}");
        let at = |us: f64| bins.iter().find(|b| b.0 <= us && us < b.1).map(|b| b.2).expect("bin");
        assert!((at(80.0) - 2.0 / 6.0).abs() < 1e-12);
        assert!((bins[0].2 - 1.0 / 6.0).abs() < 1e-12, "the sub-µs value is in the first bin");
    }

    #[test]
    fn both_formats_are_written_and_the_png_is_a_png() {
        let dir = tempfile::tempdir().expect("tmp");
        let mut h = Histogram::<u64>::new(3).expect("hist");
        for v in 0..10_000u64 {
            h.record(20_000 + v * 7).expect("record");
        }
        let plots = [
            Plot::Histogram {
                title: "wake".into(),
                x_label: "µs".into(),
                series: vec![LatencyHist { label: "m".into(), hist: &h }],
            },
            Plot::Lines {
                title: "p99".into(),
                x_label: "min".into(),
                y_label: "µs".into(),
                log_y: true,
                series: vec![Series { label: "m".into(), points: vec![(0.5, 80.0), (1.5, 90.0)] }],
                references: vec![Reference { label: "base".into(), y: 70.0 }],
            },
            Plot::Lines {
                title: "rss".into(),
                x_label: "min".into(),
                y_label: "MiB".into(),
                log_y: false,
                series: vec![Series { label: "one point".into(), points: vec![(0.0, 3.0)] }],
                references: vec![],
            },
        ];
        for (i, p) in plots.iter().enumerate() {
            save(dir.path(), &format!("p{i}"), p).expect("save");
            let svg = std::fs::read_to_string(dir.path().join(format!("p{i}.svg"))).expect("svg");
            assert!(svg.starts_with("<svg") && svg.contains(p.title()), "{i}: {}", &svg[..80.min(svg.len())]);
            let png = std::fs::read(dir.path().join(format!("p{i}.png"))).expect("png");
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{i}");
        }
    }

    #[test]
    fn html_escapes_what_it_is_given() {
        let page = html("a <b>", &[("t".into(), vec![vec!["x&y".into()]])], &[("wake", "Wake <latency>")]);
        assert!(
            page.contains("a &lt;b&gt;") && page.contains("x&amp;y") && page.contains("src=\"wake.svg\"")
        );
        assert!(!page.contains("<b>"));
    }
}
