//! A [`Chart`]: curves over time on fixed axes, drawn to be read (issue 25):
//! ticks at exactly the axes' steps with a light grid, labels at least 70 % of
//! the title's size, the legend in a strip right of the data, a palette without
//! yellow, and the slave's curves marked. The paper's figures are drawn so.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plots::{number, register_font};

/// An axis from `lo` to `hi` with a tick (and a grid line) every `step`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Axis {
    /// First tick.
    pub lo: f64,
    /// Last tick.
    pub hi: f64,
    /// Tick spacing.
    pub step: f64,
}

impl Axis {
    /// The ticks, `lo` to `hi` by `step`.
    pub fn ticks(&self) -> Vec<f64> {
        let n = ((self.hi - self.lo) / self.step).round().max(0.0) as usize;
        (0..=n).map(|i| self.lo + i as f64 * self.step).collect()
    }
}

/// How a [`Curve`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    /// A 2 px line (the master's curves).
    Line,
    /// A 2 px line with a hollow circle every `marker_every` points (the
    /// slave's curves: told apart from the master's without colour).
    Marked,
    /// A 1 px light line under its bold mean: a chattering signal, every tick.
    Thin,
    /// A 3 px line over its thin signal: the moving mean.
    Bold,
}

/// One curve of a [`Chart`]: `y[i]` at the chart's `t[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Its name (the legend's, the CSV column's).
    pub label: String,
    /// Values, one per time.
    pub y: Vec<f64>,
    /// Index into the palette.
    pub colour: usize,
    /// How it is drawn.
    pub stroke: Stroke,
    /// Listed in the legend (a moving mean is not: its signal is).
    pub in_legend: bool,
}

/// Points between two markers of a [`Stroke::Marked`] curve.
const MARKER_EVERY: usize = 250;

/// The paper's figures' palette (issue 25): Okabe–Ito without its yellow, then
/// black, grey and two dark tones, ten colours a colour-blind reader tells
/// apart (with the slave's markers and the thin/bold pairs where colour alone
/// would not do).
const PAPER_COLOURS: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(0, 0, 0),
    RGBColor(120, 120, 120),
    RGBColor(153, 0, 0),
    RGBColor(51, 34, 136),
];

/// Title size of a [`Chart`] (px); every other text is at least 70 % of it.
const CHART_TITLE_PX: u32 = 20;
/// Axis descriptions and tick labels (px): 80 % of the title.
const CHART_LABEL_PX: u32 = 16;
/// Width (px) of the legend's strip, right of the data.
const LEGEND_STRIP_PX: u32 = 200;

/// A figure of curves over time on fixed axes, made to be read: fixed ticks
/// with a light grid, labels at least 70 % of the title size, the legend in
/// its own strip right of the data, a palette without yellow (issue 25).
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// The title drawn above the plot.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// The x axis.
    pub x: Axis,
    /// The y axis.
    pub y: Axis,
    /// Times (the x of every curve).
    pub t: Vec<f64>,
    /// The curves, drawn in order.
    pub curves: Vec<Curve>,
}

fn draw_chart<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Chart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {}: {e}", c.title);
    root.fill(&WHITE).map_err(e)?;
    let (w, _) = root.dim_in_pixel();
    let (plot_area, legend_area) = root.split_horizontally(w.saturating_sub(LEGEND_STRIP_PX));
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&c.title, ("sans-serif", CHART_TITLE_PX))
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(c.x.lo..c.x.hi, c.y.lo..c.y.hi)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_desc(c.x_label.as_str())
        .y_desc(c.y_label.as_str())
        .axis_desc_style(("sans-serif", CHART_LABEL_PX))
        .draw()
        .map_err(e)?;
    // The grid and the tick labels at exactly the axes' steps (plotters'
    // own choice of ticks would not put one at the run's end).
    let grid = RGBColor(225, 225, 225).stroke_width(1);
    let font = ("sans-serif", CHART_LABEL_PX).into_font();
    for x in c.x.ticks() {
        chart.draw_series(LineSeries::new([(x, c.y.lo), (x, c.y.hi)], grid)).map_err(e)?;
        let (px, py) = chart.backend_coord(&(x, c.y.lo));
        let style = font.clone().color(&BLACK).pos(Pos::new(HPos::Center, VPos::Top));
        plot_area.draw(&Text::new(number(x), (px, py + 6), style)).map_err(e)?;
    }
    for y in c.y.ticks() {
        chart.draw_series(LineSeries::new([(c.x.lo, y), (c.x.hi, y)], grid)).map_err(e)?;
        let (px, py) = chart.backend_coord(&(c.x.lo, y));
        let style = font.clone().color(&BLACK).pos(Pos::new(HPos::Right, VPos::Center));
        plot_area.draw(&Text::new(number(y), (px - 6, py), style)).map_err(e)?;
    }
    for curve in &c.curves {
        let colour = PAPER_COLOURS[curve.colour % PAPER_COLOURS.len()];
        let style = match curve.stroke {
            Stroke::Line | Stroke::Marked => colour.stroke_width(2),
            Stroke::Thin => colour.mix(0.45).stroke_width(1),
            Stroke::Bold => colour.stroke_width(3),
        };
        let points: Vec<(f64, f64)> =
            c.t.iter().zip(&curve.y).filter(|(_, y)| y.is_finite()).map(|(t, y)| (*t, *y)).collect();
        chart.draw_series(LineSeries::new(points.iter().copied(), style)).map_err(e)?;
        if curve.stroke == Stroke::Marked {
            let marks =
                points.iter().step_by(MARKER_EVERY).map(|p| Circle::new(*p, 4, colour.stroke_width(2)));
            chart.draw_series(marks).map_err(e)?;
        }
    }
    // The legend, in its strip: a swatch (a filled bar; a circle for the
    // marked) and the name of each listed curve.
    let legend_font = ("sans-serif", CHART_LABEL_PX).into_font();
    let mut y = 60;
    for curve in c.curves.iter().filter(|c| c.in_legend) {
        let colour = PAPER_COLOURS[curve.colour % PAPER_COLOURS.len()];
        legend_area.draw(&Rectangle::new([(6, y - 2), (34, y + 2)], colour.filled())).map_err(e)?;
        if curve.stroke == Stroke::Marked {
            legend_area.draw(&Circle::new((20, y), 4, colour.stroke_width(2))).map_err(e)?;
        }
        let style = legend_font.clone().color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        legend_area.draw(&Text::new(curve.label.clone(), (42, y), style)).map_err(e)?;
        y += 26;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Size (px) of a [`Chart`].
const CHART_SIZE: (u32, u32) = (1100, 560);

/// Writes `<stem>.svg` and `<stem>.png` of a [`Chart`] into `dir`.
pub fn save_chart(dir: &Path, stem: &str, chart: &Chart) -> Result<()> {
    register_font();
    let svg = dir.join(format!("{stem}.svg"));
    draw_chart(&SVGBackend::new(&svg, CHART_SIZE).into_drawing_area(), chart)
        .with_context(|| format!("writing the figure {}", svg.display()))?;
    let png = dir.join(format!("{stem}.png"));
    draw_chart(&BitMapBackend::new(&png, CHART_SIZE).into_drawing_area(), chart)
        .with_context(|| format!("writing the figure {}", png.display()))?;
    Ok(())
}
