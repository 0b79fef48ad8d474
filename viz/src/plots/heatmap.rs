//! Heat maps: cells on a viridis-like scale or in categorical colours, with
//! their colour bar or legend strip beside the plot.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{HeatScale, Plot};
/// A colour for `t` in `[0, 1]` on a viridis-like scale (dark blue to yellow).
fn scale_colour(t: f64) -> RGBColor {
    const STOPS: [(f64, (f64, f64, f64)); 5] = [
        (0.0, (68.0, 1.0, 84.0)),
        (0.25, (59.0, 82.0, 139.0)),
        (0.5, (33.0, 145.0, 140.0)),
        (0.75, (94.0, 201.0, 98.0)),
        (1.0, (253.0, 231.0, 37.0)),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let i = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let ((t0, a), (t1, b)) = (STOPS[i - 1], STOPS[i]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Width (px) of a heat map's colour bar strip.
const BAR_STRIP_PX: u32 = 170;

pub(super) fn draw_heatmap<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &Plot<'_>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let Plot::Heatmap { title, x_label, y_label, x_ticks, y_ticks, cells, scale } = plot else {
        return Ok(());
    };
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {title}: {e}");
    let (nx, ny) = (x_ticks.len().max(1), y_ticks.len().max(1));
    let (w, _) = root.dim_in_pixel();
    let (grid_area, bar_area) = root.split_horizontally(w.saturating_sub(BAR_STRIP_PX));
    let mut chart = ChartBuilder::on(&grid_area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..nx as f64, 0f64..ny as f64)
        .map_err(e)?;
    // The axes carry the grid's values, one under each column and beside each
    // row (drawn by hand: plotters places numeric labels where it likes).
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_desc(x_label.as_str())
        .y_desc(y_label.as_str())
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    let font = ("sans-serif", 14).into_font();
    let anchor = |h, v| font.clone().color(&BLACK).pos(Pos::new(h, v));
    for (i, t) in x_ticks.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        grid_area.draw(&Text::new(t.clone(), (px, py + 6), anchor(HPos::Center, VPos::Top))).map_err(e)?;
    }
    for (i, t) in y_ticks.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(0.0, i as f64 + 0.5));
        grid_area.draw(&Text::new(t.clone(), (px - 6, py), anchor(HPos::Right, VPos::Center))).map_err(e)?;
    }
    let empty = RGBColor(210, 210, 210);
    for (row, line) in cells.iter().enumerate() {
        for (col, cell) in line.iter().enumerate() {
            let (colour, text, dark) = match (scale, cell) {
                (_, None) => (empty, "-".to_string(), false),
                (_, Some(v)) if !v.is_finite() => (empty, "-".to_string(), false),
                (HeatScale::Continuous { lo, hi, .. }, Some(v)) => {
                    let f = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                    (scale_colour(f), format!("{v:.3}"), f < 0.6)
                }
                (HeatScale::Categories(c), Some(v)) => {
                    let colour = c.get(*v as usize).map_or(empty, |c| c.1);
                    (colour, String::new(), false)
                }
            };
            let (x, y) = (col as f64, row as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new([(x, y), (x + 1.0, y + 1.0)], colour.filled())))
                .map_err(e)?;
            if !text.is_empty() {
                let style = ("sans-serif", 13).into_font().color(if dark { &WHITE } else { &BLACK });
                chart
                    .draw_series(std::iter::once(Text::new(
                        text,
                        (x + 0.5, y + 0.5),
                        style.pos(Pos::new(HPos::Center, VPos::Center)),
                    )))
                    .map_err(e)?;
            }
        }
    }
    draw_bar(&bar_area, scale).map_err(e)
}

/// A heat map's colour bar (continuous) or legend (categories).
fn draw_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: &HeatScale,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let font = ("sans-serif", 14).into_font();
    let left = |f: &FontDesc<'static>| f.clone().color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    match scale {
        HeatScale::Continuous { lo, hi, label } => {
            let (top, bottom) = (60, 440);
            let steps = 64;
            for i in 0..steps {
                let f0 = i as f64 / steps as f64;
                let y1 = bottom - ((bottom - top) as f64 * f0) as i32;
                let y0 = bottom - ((bottom - top) as f64 * (f0 + 1.0 / steps as f64)) as i32;
                area.draw(&Rectangle::new(
                    [(10, y0), (34, y1)],
                    scale_colour(f0 + 0.5 / steps as f64).filled(),
                ))?;
            }
            area.draw(&Rectangle::new([(10, top), (34, bottom)], BLACK.stroke_width(1)))?;
            for i in 0..=4 {
                let f = i as f64 / 4.0;
                let y = bottom - ((bottom - top) as f64 * f) as i32;
                let v = lo + (hi - lo) * f;
                area.draw(&Text::new(format!("{v:.3}"), (40, y), left(&font)))?;
            }
            area.draw(&Text::new(label.clone(), (6, top - 24), left(&font)))?;
        }
        HeatScale::Categories(categories) => {
            for (i, (name, colour)) in categories.iter().enumerate() {
                let y = 70 + 28 * i as i32;
                area.draw(&Rectangle::new([(10, y - 9), (34, y + 9)], colour.filled()))?;
                area.draw(&Text::new(name.clone(), (42, y), left(&font)))?;
            }
        }
    }
    Ok(())
}
