//! Line plots as SVG, through `plotters`.

use plotters::prelude::*;
use std::error::Error;
use std::path::Path;

/// One curve.
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

/// How the axes are scaled.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear axes.
    Linear,
    /// Logarithmic y axis; values at or below zero are drawn at the floor.
    LogY,
    /// Equal units on both axes (trajectories in the plane).
    Equal,
}

fn bounds(series: &[Series], log: bool) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(x, y) in &s.points {
            if !x.is_finite() || !y.is_finite() || (log && y <= 0.0) {
                continue;
            }
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        return (0.0, 1.0, if log { 1e-3 } else { 0.0 }, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + if log { y0 } else { 1.0 };
    }
    (x0, x1, y0, y1)
}

/// Draws `series` into an SVG file at `path`, the legend beside the chart.
pub fn line_plot(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series], scale: Scale) -> Result<(), Box<dyn Error>> {
    line_plot_shaded(path, title, x_label, y_label, series, scale, None)
}

/// Periods of the x axis drawn as grey bands behind the curves, with their
/// legend entry.
pub struct Shading<'a> {
    /// Legend entry.
    pub label: &'a str,
    /// `(start, end)` of each band.
    pub intervals: &'a [(f64, f64)],
}

const SHADE: RGBColor = RGBColor(215, 215, 215);

/// [`line_plot`] with grey bands behind the curves.
pub fn line_plot_shaded(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    scale: Scale,
    shading: Option<Shading>,
) -> Result<(), Box<dyn Error>> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let root = SVGBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    // The legend in its own panel: inside the chart it covered the data.
    let (plot_area, legend_area) = root.split_horizontally(760);
    let (mut x0, mut x1, mut y0, mut y1) = bounds(series, scale == Scale::LogY);
    if scale == Scale::Equal {
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let half = ((x1 - x0).max(y1 - y0) / 2.0) * 1.1;
        (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
    }
    let mut builder = ChartBuilder::on(&plot_area);
    builder.caption(title, ("sans-serif", 18)).margin(12).x_label_area_size(40).y_label_area_size(70);
    let palette = |i: usize| Palette99::pick(i).stroke_width(2);
    let bands = shading.as_ref().map_or(&[][..], |s| s.intervals);
    if scale == Scale::LogY {
        let (lo, hi) = (y0, y1 * 1.5);
        let mut chart = builder.build_cartesian_2d(x0..x1, (lo..hi).log_scale())?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).y_label_formatter(&|v| format!("{v:.0e}")).draw()?;
        chart.draw_series(bands.iter().map(|&(a, b)| Rectangle::new([(a, lo), (b, hi)], SHADE.filled())))?;
        for (i, s) in series.iter().enumerate() {
            let pts = s.points.iter().map(|&(x, y)| (x, y.max(y0)));
            chart.draw_series(LineSeries::new(pts, palette(i)))?;
        }
    } else {
        let pad = 0.05 * (y1 - y0);
        let (lo, hi) = (y0 - pad, y1 + pad);
        let mut chart = builder.build_cartesian_2d(x0..x1, lo..hi)?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw()?;
        chart.draw_series(bands.iter().map(|&(a, b)| Rectangle::new([(a, lo), (b, hi)], SHADE.filled())))?;
        for (i, s) in series.iter().enumerate() {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), palette(i)))?;
        }
    }
    let font = ("sans-serif", 13).into_font();
    let row = |k: usize| 50 + 20 * k as i32;
    for (i, s) in series.iter().enumerate() {
        let y = row(i);
        legend_area.draw(&PathElement::new(vec![(8, y), (32, y)], palette(i)))?;
        legend_area.draw(&Text::new(s.label.as_str(), (38, y - 7), font.clone()))?;
    }
    if let Some(s) = &shading {
        let y = row(series.len());
        legend_area.draw(&Rectangle::new([(8, y - 6), (32, y + 6)], SHADE.filled()))?;
        legend_area.draw(&Text::new(s.label, (38, y - 7), font.clone()))?;
    }
    root.present()?;
    Ok(())
}

/// Grouped bars: one group per category (`categories`), one bar per series
/// in each, the legend beside the chart. Series values are per category.
pub fn bar_chart(path: &Path, title: &str, y_label: &str, categories: &[&str], series: &[Series]) -> Result<(), Box<dyn Error>> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let root = SVGBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot_area, legend_area) = root.split_horizontally(760);
    let top = series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let hi = if top > 0.0 { top * 1.1 } else { 1.0 };
    let n = categories.len() as f64;
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..n, 0.0..hi)?;
    chart.configure_mesh().disable_x_mesh().x_labels(0).y_desc(y_label).draw()?;
    let colour = |i: usize| Palette99::pick(i).filled();
    // Each category's unit of x: a margin of 0.15 on either side, the bars between.
    let width = 0.7 / series.len().max(1) as f64;
    for (i, s) in series.iter().enumerate() {
        let bars = s.points.iter().enumerate().filter(|(_, p)| p.1.is_finite()).map(|(c, &(_, v))| {
            let x = c as f64 + 0.15 + i as f64 * width;
            Rectangle::new([(x, 0.0), (x + width * 0.9, v)], colour(i))
        });
        chart.draw_series(bars)?;
    }
    let font = ("sans-serif", 14).into_font();
    // The category's name under its group: an anchor at the group's
    // middle on the axis, the text a few pixels below it.
    let names = categories
        .iter()
        .enumerate()
        .map(|(c, name)| EmptyElement::at((c as f64 + 0.5, 0.0)) + Text::new(name.to_string(), (-24, 8), font.clone()));
    chart.draw_series(names)?;
    let row = |k: usize| 50 + 20 * k as i32;
    for (i, s) in series.iter().enumerate() {
        let y = row(i);
        legend_area.draw(&Rectangle::new([(8, y - 6), (32, y + 6)], colour(i)))?;
        legend_area.draw(&Text::new(s.label.as_str(), (38, y - 7), font.clone()))?;
    }
    root.present()?;
    Ok(())
}
