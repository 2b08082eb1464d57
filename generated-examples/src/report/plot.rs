//! Line plots as SVG, through `plotters`.

use plotters::coord::Shift;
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

/// How a curve is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Line {
    /// A solid line, two pixels wide.
    Solid,
    /// A solid line, one pixel wide (an estimate beside the truth).
    Thin,
    /// Dashes (a reference).
    Dashed,
    /// A mark at each point, no line (a fixed position).
    Points,
}

/// A curve's colour (an index into the palette) and its line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Style {
    /// Palette index: curves of one robot share it.
    pub colour: usize,
    /// The line.
    pub line: Line,
}

impl Style {
    /// A solid line in colour `colour`.
    pub fn solid(colour: usize) -> Self {
        Style { colour, line: Line::Solid }
    }
}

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
    let styles: Vec<Style> = (0..series.len()).map(Style::solid).collect();
    line_plot_styled(path, (title, x_label, y_label), series, &styles, scale, shading)
}

/// Curve `i`'s style: the one given, else solid in colour `i`.
fn style_of(styles: &[Style], i: usize) -> Style {
    styles.get(i).copied().unwrap_or(Style::solid(i))
}

/// The file at `path` (its folder made), white, `height` pixels high,
/// split into the chart's area and the legend's panel beside it; the
/// whole is returned first, to present.
fn canvas(path: &Path, height: u32) -> Result<[DrawingArea<SVGBackend<'_>, Shift>; 3], Box<dyn Error>> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let root = SVGBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE)?;
    // The legend in its own panel: inside the chart it covered the data.
    let (plot_area, legend_area) = root.split_horizontally(760);
    Ok([root, plot_area, legend_area])
}

/// Legend entry `k`'s label; returns the row's y, where its sample goes.
fn legend_label<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, k: usize, label: &str) -> Result<i32, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let y = 50 + 20 * k as i32;
    area.draw(&Text::new(label, (38, y - 7), ("sans-serif", 13).into_font()))?;
    Ok(y)
}

fn shape(style: Style) -> ShapeStyle {
    let colour = Palette99::pick(style.colour);
    match style.line {
        Line::Solid | Line::Dashed => colour.stroke_width(2),
        Line::Thin => colour.stroke_width(1),
        Line::Points => colour.filled(),
    }
}

/// Draws one curve of `style` into `chart`, in the plane or in space.
fn draw_curve<DB: DrawingBackend, CT: CoordTranslate<From = P>, P: Clone + 'static>(
    chart: &mut ChartContext<DB, CT>,
    points: Vec<P>,
    style: Style,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    match style.line {
        Line::Solid | Line::Thin => {
            chart.draw_series(LineSeries::new(points, shape(style)))?;
        }
        Line::Dashed => {
            chart.draw_series(DashedLineSeries::new(points, 8, 5, shape(style)))?;
        }
        Line::Points => {
            chart.draw_series(points.into_iter().map(|p| Circle::new(p, 5, shape(style))))?;
        }
    }
    Ok(())
}

/// The legend's sample of `style` at row `y`.
fn legend_sample<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, y: i32, style: Style) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    match style.line {
        Line::Solid | Line::Thin => area.draw(&PathElement::new(vec![(8, y), (32, y)], shape(style)))?,
        Line::Dashed => {
            area.draw(&PathElement::new(vec![(8, y), (16, y)], shape(style)))?;
            area.draw(&PathElement::new(vec![(22, y), (32, y)], shape(style)))?;
        }
        Line::Points => area.draw(&Circle::new((20, y), 5, shape(style)))?,
    }
    Ok(())
}

/// [`line_plot_shaded`] with a [`Style`] per curve; `labels` are the
/// title and the two axes'.
pub fn line_plot_styled(
    path: &Path,
    (title, x_label, y_label): (&str, &str, &str),
    series: &[Series],
    styles: &[Style],
    scale: Scale,
    shading: Option<Shading>,
) -> Result<(), Box<dyn Error>> {
    let [root, plot_area, legend_area] = canvas(path, 560)?;
    let (mut x0, mut x1, mut y0, mut y1) = bounds(series, scale == Scale::LogY);
    if scale == Scale::Equal {
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let half = ((x1 - x0).max(y1 - y0) / 2.0) * 1.1;
        (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
    }
    let mut builder = ChartBuilder::on(&plot_area);
    builder.caption(title, ("sans-serif", 18)).margin(12).x_label_area_size(40).y_label_area_size(70);
    let bands = shading.as_ref().map_or(&[][..], |s| s.intervals);
    let style = |i: usize| style_of(styles, i);
    if scale == Scale::LogY {
        let (lo, hi) = (y0, y1 * 1.5);
        let mut chart = builder.build_cartesian_2d(x0..x1, (lo..hi).log_scale())?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).y_label_formatter(&|v| format!("{v:.0e}")).draw()?;
        chart.draw_series(bands.iter().map(|&(a, b)| Rectangle::new([(a, lo), (b, hi)], SHADE.filled())))?;
        for (i, s) in series.iter().enumerate() {
            draw_curve(&mut chart, s.points.iter().map(|&(x, y)| (x, y.max(y0))).collect(), style(i))?;
        }
    } else {
        let pad = 0.05 * (y1 - y0);
        let (lo, hi) = (y0 - pad, y1 + pad);
        let mut chart = builder.build_cartesian_2d(x0..x1, lo..hi)?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw()?;
        chart.draw_series(bands.iter().map(|&(a, b)| Rectangle::new([(a, lo), (b, hi)], SHADE.filled())))?;
        for (i, s) in series.iter().enumerate() {
            draw_curve(&mut chart, s.points.clone(), style(i))?;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let y = legend_label(&legend_area, i, &s.label)?;
        legend_sample(&legend_area, y, style(i))?;
    }
    if let Some(s) = &shading {
        let y = legend_label(&legend_area, series.len(), s.label)?;
        legend_area.draw(&Rectangle::new([(8, y - 6), (32, y + 6)], SHADE.filled()))?;
    }
    root.present()?;
    Ok(())
}

/// One curve in space.
pub struct Series3 {
    /// Legend entry.
    pub label: String,
    /// Points `(x, y, z)`.
    pub points: Vec<(f64, f64, f64)>,
}

/// Curves in space, seen from above at an angle, each with its [`Style`];
/// the legend beside the chart.
pub fn line_plot_3d(path: &Path, title: &str, series: &[Series3], styles: &[Style]) -> Result<(), Box<dyn Error>> {
    let [root, plot_area, legend_area] = canvas(path, 700)?;
    let range = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let (lo, hi) =
            series.iter().flat_map(|s| s.points.iter().map(f)).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if lo.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (lo.min(0.0), lo.max(0.0) + 1.0)
        }
    };
    let ((x0, x1), (y0, y1), (z0, z1)) = (range(&|p| p.0), range(&|p| p.1), range(&|p| p.2));
    let mut chart =
        ChartBuilder::on(&plot_area).caption(title, ("sans-serif", 18)).margin(12).build_cartesian_3d(x0..x1, z0..z1, y0..y1)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.5;
        p.yaw = 0.6;
        p.scale = 0.8;
        p.into_matrix()
    });
    chart.configure_axes().draw()?;
    for (i, s) in series.iter().enumerate() {
        // plotters' 3-D y axis is the vertical one: (x, z, y).
        draw_curve(&mut chart, s.points.iter().map(|&(x, y, z)| (x, z, y)).collect(), style_of(styles, i))?;
        let y = legend_label(&legend_area, i, &s.label)?;
        legend_sample(&legend_area, y, style_of(styles, i))?;
    }
    legend_label(&legend_area, series.len() + 1, "x, y, z [m], observer frame")?;
    root.present()?;
    Ok(())
}

/// Grouped bars: one group per category (`categories`), one bar per series
/// in each, the legend beside the chart. Series values are per category.
pub fn bar_chart(path: &Path, title: &str, y_label: &str, categories: &[&str], series: &[Series]) -> Result<(), Box<dyn Error>> {
    let [root, plot_area, legend_area] = canvas(path, 560)?;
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
    for (i, s) in series.iter().enumerate() {
        let y = legend_label(&legend_area, i, &s.label)?;
        legend_area.draw(&Rectangle::new([(8, y - 6), (32, y + 6)], colour(i)))?;
    }
    root.present()?;
    Ok(())
}
