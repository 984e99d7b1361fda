//! Figures for reports: line charts with bands, box plots and grouped bars, each written as a PNG
//! and an SVG from one description (drawn with `plotters`).
//!
//! Text needs a TrueType font. zoo does not ship one: it uses DejaVu Sans from the system
//! (Debian's `fonts-dejavu-core`, installed by `scripts/setup.sh`), or the file named by the
//! `ZOO_FONT` environment variable.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use zoo_core::ZooError;

/// Where the font is looked for (after `ZOO_FONT`).
const FONT_PATHS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/Library/Fonts/DejaVuSans.ttf",
];

/// Figure size in pixels (PNG) and user units (SVG).
const SIZE: (u32, u32) = (960, 600);

/// One line of a [`LineChart`], optionally with a shaded band (e.g. the seeds' min..max).
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values (same length as `x`).
    pub y: Vec<f64>,
    /// Lower and upper band edges at each x, drawn shaded behind the line.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// A line chart.
#[derive(Clone, Debug, Default)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// x-axis label (with its unit).
    pub x_label: String,
    /// y-axis label (with its unit).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// The five numbers of one box, plus the mean printed inside it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoxStats {
    /// Label under the box.
    pub name: String,
    /// 25th percentile (bottom of the box).
    pub q1: f64,
    /// Median (line in the box).
    pub median: f64,
    /// 75th percentile (top of the box).
    pub q3: f64,
    /// Mean (printed in the box).
    pub mean: f64,
    /// Lower whisker end.
    pub low: f64,
    /// Upper whisker end.
    pub high: f64,
    /// A second line under the name (the report puts the success rate there); `None`: no line.
    pub note: Option<String>,
}

/// A group of boxes sharing one label (e.g. one noise scale).
#[derive(Clone, Debug, Default)]
pub struct BoxGroup {
    /// Group label (empty for a single group).
    pub label: String,
    /// The boxes, drawn left to right.
    pub boxes: Vec<BoxStats>,
}

/// A box plot: 25th–75th percentile boxes with the median line and the mean printed inside.
#[derive(Clone, Debug, Default)]
pub struct BoxChart {
    /// Title above the plot.
    pub title: String,
    /// y-axis label (with its unit).
    pub y_label: String,
    /// Groups, left to right.
    pub groups: Vec<BoxGroup>,
}

/// Grouped bars: one group per category, one bar per series.
#[derive(Clone, Debug, Default)]
pub struct BarChart {
    /// Title above the plot.
    pub title: String,
    /// y-axis label (with its unit).
    pub y_label: String,
    /// Category labels (x axis).
    pub categories: Vec<String>,
    /// `(series name, one value per category)`; NaN values are not drawn.
    pub series: Vec<(String, Vec<f64>)>,
}

/// Writes `chart` to `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn line_chart(stem: &Path, chart: &LineChart) -> Result<Vec<PathBuf>, ZooError> {
    write_both(stem, chart)
}

/// Writes `chart` to `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn box_chart(stem: &Path, chart: &BoxChart) -> Result<Vec<PathBuf>, ZooError> {
    write_both(stem, chart)
}

/// Writes `chart` to `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn bar_chart(stem: &Path, chart: &BarChart) -> Result<Vec<PathBuf>, ZooError> {
    write_both(stem, chart)
}

/// The i-th series colour (colour-blind-safe Okabe–Ito order).
fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(120, 120, 120),
        RGBColor(0, 0, 0),
    ];
    C[i % C.len()]
}

fn load_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = std::env::var_os("ZOO_FONT")
            .map(PathBuf::from)
            .into_iter()
            .chain(FONT_PATHS.iter().map(PathBuf::from))
            .collect();
        let path = candidates.iter().find(|p| p.is_file()).ok_or_else(|| {
            format!(
                "no TrueType font for figure text: install Debian's fonts-dejavu-core \
                 (scripts/setup.sh does) or set ZOO_FONT to a .ttf file; looked at {}",
                candidates
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{}: not a usable TrueType font", path.display()))
    })
    .clone()
}

type DrawResult = Result<(), String>;

/// The kind of backend a figure is drawn on: it decides how a thick line is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    /// The PNG: pixels, filled by plotters' own rasterizer.
    Raster,
    /// The SVG: a polyline, stroked by whatever displays it.
    Vector,
}

/// A figure that can draw itself on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, target: Target)
    -> DrawResult;
}

impl Figure for LineChart {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        target: Target,
    ) -> DrawResult {
        draw_lines(root, self, target)
    }
}

impl Figure for BoxChart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _: Target) -> DrawResult {
        draw_boxes(root, self)
    }
}

impl Figure for BarChart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _: Target) -> DrawResult {
        draw_bars(root, self)
    }
}

/// Draws `fig` into an RGB buffer of [`SIZE`] (the PNG's pixels).
fn raster<F: Figure>(fig: &F) -> Result<Vec<u8>, String> {
    let mut rgb = vec![0u8; SIZE.0 as usize * SIZE.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        fig.draw(&root, Target::Raster)?;
        root.present().map_err(err)?;
    }
    Ok(rgb)
}

fn write_both<F: Figure>(stem: &Path, fig: &F) -> Result<Vec<PathBuf>, ZooError> {
    let fail = |path: &Path, reason: String| ZooError::Checkpoint {
        path: path.into(),
        reason: format!("cannot draw figure: {reason}"),
    };
    load_font().map_err(|r| fail(stem, r))?;
    if let Some(parent) = stem.parent() {
        std::fs::create_dir_all(parent).map_err(|e| ZooError::io(parent, e))?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    // Draw into temporary files and rename, so a figure on disk is never half-written.
    let png_tmp = stem.with_extension("png.tmp.png");
    let svg_tmp = stem.with_extension("svg.tmp.svg");
    // Drawn into memory and written with the `png` encoder zoo-envs' renderer uses (plotters'
    // own file output would add the `image` crate to the build).
    let rgb = raster(fig).map_err(|r| fail(&png, r))?;
    let image = zoo_envs::render::Image {
        width: SIZE.0,
        height: SIZE.1,
        rgb,
    };
    zoo_envs::render::write_png(&png_tmp, &image).map_err(|e| ZooError::io(&png_tmp, e))?;
    {
        let root = SVGBackend::new(&svg_tmp, SIZE).into_drawing_area();
        fig.draw(&root, Target::Vector).map_err(|r| fail(&svg, r))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    for (tmp, dst) in [(&png_tmp, &png), (&svg_tmp, &svg)] {
        std::fs::rename(tmp, dst).map_err(|e| ZooError::io(dst, e))?;
    }
    Ok(vec![png, svg])
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// An axis tick: `0`, `250`, `500k`, `1.5M` (env steps read at a glance; at most three decimals,
/// trailing zeros dropped).
fn tick(v: f64) -> String {
    let (x, unit) = match v.abs() {
        a if a >= 1e6 => (v / 1e6, "M"),
        a if a >= 1e3 => (v / 1e3, "k"),
        _ => (v, ""),
    };
    let digits = format!("{x:.3}");
    let digits = digits.trim_end_matches('0').trim_end_matches('.');
    let digits = if digits == "-0" { "0" } else { digits };
    format!("{digits}{unit}")
}

/// A padded `[lo, hi]` range over finite values (a unit range around a single value).
fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.06 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

/// A chart drawn with `f64` coordinates on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart of every figure on `root`: captioned `title`, over `x` by `y`, with `x_area` pixels
/// below the plot for the x axis' labels.
fn chart_on<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    x_area: u32,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<Chart<'a, DB>, String> {
    ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(x_area)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)
        .map_err(err)
}

/// The mesh of a chart whose x axis holds categories (labelled by the caller): horizontal lines
/// and the y axis described as `y_label` only.
fn category_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    y_label: &str,
) -> DrawResult {
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(err)
}

/// The legend of the chart's labelled series, in a white box at `position`.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> DrawResult {
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(err)
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: &LineChart,
    target: Target,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let xs = c.series.iter().flat_map(|s| s.x.iter().copied());
    let ys = c.series.iter().flat_map(|s| {
        let band = s
            .band
            .iter()
            .flat_map(|(lo, hi)| lo.iter().chain(hi.iter()).copied());
        s.y.iter().copied().chain(band).collect::<Vec<_>>()
    });
    let (x0, x1) = padded(xs);
    let (y0, y1) = padded(ys);
    let mut chart = chart_on(root, &c.title, 48, x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .x_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    for (i, s) in c.series.iter().enumerate() {
        let col = color(i);
        if let Some((lo, hi)) = &s.band {
            let mut poly: Vec<(f64, f64)> = s.x.iter().copied().zip(hi.iter().copied()).collect();
            poly.extend(s.x.iter().copied().zip(lo.iter().copied()).rev());
            poly.retain(|(x, y)| x.is_finite() && y.is_finite());
            if poly.len() >= 3 {
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, col.mix(0.18).filled())))
                    .map_err(err)?;
            }
        }
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .copied()
                .zip(s.y.iter().copied())
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
        if pts.len() < 3 {
            // Too short for a visible line: mark the points.
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))
                .map_err(err)?;
        }
        let line = col.stroke_width(2);
        let drawn = match target {
            Target::Vector => chart.draw_series(LineSeries::new(pts, line)),
            // plotters fills a thick polyline as one outline polygon. Where a noisy curve (a
            // training curve: several points per pixel column) turns back within a pixel or two,
            // that outline crosses itself and the fill leaves holes in the line
            // (plotters-rs/plotters#549). A two-point path's outline is a plain quadrilateral,
            // so each segment is drawn on its own.
            Target::Raster => chart.draw_series(
                pts.windows(2)
                    .map(|w| PathElement::new(vec![w[0], w[1]], line)),
            ),
        };
        drawn
            .map_err(err)?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3)));
    }
    if !c.series.is_empty() {
        draw_legend(&mut chart, legend_corner(c, (x0, x1), (y0, y1)).position())?;
    }
    Ok(())
}

/// A corner of the plot area, where a line chart's legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Corner {
    UpperRight,
    UpperLeft,
    LowerLeft,
    LowerRight,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
            Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

/// The corner whose legend-sized box covers the fewest of the chart's points (lines and band
/// edges), ties going to the first of upper right, upper left, lower left, lower right (the order
/// of matplotlib's `loc="best"`): a training curve that rises to the right gets its legend at the
/// upper left, one that falls gets it at the upper right. The box is a quarter of the width and
/// one twentieth of the height per series plus one (the legend's rows and border).
fn legend_corner(c: &LineChart, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> Corner {
    let w = 0.25 * (x1 - x0);
    let h = ((c.series.len() + 1) as f64 / 20.0).min(0.5) * (y1 - y0);
    let points = c.series.iter().flat_map(|s| {
        let band = s
            .band
            .iter()
            .flat_map(|(lo, hi)| s.x.iter().zip(lo).chain(s.x.iter().zip(hi)));
        s.x.iter().zip(&s.y).chain(band).map(|(x, y)| (*x, *y))
    });
    let mut counts = [0usize; 4];
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        let (left, right) = (x <= x0 + w, x >= x1 - w);
        let (low, high) = (y <= y0 + h, y >= y1 - h);
        counts[0] += usize::from(high && right);
        counts[1] += usize::from(high && left);
        counts[2] += usize::from(low && left);
        counts[3] += usize::from(low && right);
    }
    let corners = [
        Corner::UpperRight,
        Corner::UpperLeft,
        Corner::LowerLeft,
        Corner::LowerRight,
    ];
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best]
}

fn draw_boxes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &BoxChart) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    // Slots: each box takes 1, each group is followed by a gap of 0.6.
    let mut slots: Vec<(f64, usize, &BoxStats)> = Vec::new();
    let mut group_centres: Vec<(f64, &str)> = Vec::new();
    let mut x = 0.0;
    for g in &c.groups {
        let start = x;
        for (i, b) in g.boxes.iter().enumerate() {
            slots.push((x + 0.5, i, b));
            x += 1.0;
        }
        group_centres.push(((start + x) / 2.0, g.label.as_str()));
        x += 0.6;
    }
    let width = (x - 0.6).max(1.0);
    let notes = slots.iter().any(|(_, _, b)| b.note.is_some());
    let (y0, y1) = padded(
        slots
            .iter()
            .flat_map(|(_, _, b)| [b.low, b.high, b.q1, b.q3, b.mean]),
    );
    let x_area = if c.groups.len() > 1 { 70 } else { 48 } + if notes { 18 } else { 0 };
    let mut chart = chart_on(root, &c.title, x_area, 0.0..width, y0..y1)?;
    category_mesh(&mut chart, &c.y_label)?;
    for (xc, i, b) in &slots {
        let col = color(*i);
        let (l, r) = (xc - 0.35, xc + 0.35);
        chart
            .draw_series([
                PathElement::new(vec![(*xc, b.low), (*xc, b.q1)], BLACK.stroke_width(1)),
                PathElement::new(vec![(*xc, b.q3), (*xc, b.high)], BLACK.stroke_width(1)),
                PathElement::new(
                    vec![(xc - 0.15, b.low), (xc + 0.15, b.low)],
                    BLACK.stroke_width(1),
                ),
                PathElement::new(
                    vec![(xc - 0.15, b.high), (xc + 0.15, b.high)],
                    BLACK.stroke_width(1),
                ),
            ])
            .map_err(err)?;
        chart
            .draw_series([
                Rectangle::new([(l, b.q1), (r, b.q3)], col.mix(0.35).filled()),
                Rectangle::new([(l, b.q1), (r, b.q3)], col.stroke_width(2)),
            ])
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(l, b.median), (r, b.median)],
                BLACK.stroke_width(3),
            )))
            .map_err(err)?;
        let (px, py) = chart.backend_coord(&(*xc, (b.q1 + b.q3) / 2.0));
        let (_, y_axis) = chart.backend_coord(&(*xc, y0));
        root.draw(&Text::new(format!("{:.1}", b.mean), (px, py), centered(14)))
            .map_err(err)?;
        root.draw(&Text::new(b.name.clone(), (px, y_axis + 14), centered(14)))
            .map_err(err)?;
        if let Some(note) = &b.note {
            root.draw(&Text::new(note.clone(), (px, y_axis + 31), centered(12)))
                .map_err(err)?;
        }
    }
    if c.groups.len() > 1 {
        for (xc, label) in &group_centres {
            let (px, y_axis) = chart.backend_coord(&(*xc, y0));
            root.draw(&Text::new(
                label.to_string(),
                (px, y_axis + if notes { 58 } else { 40 }),
                centered(17),
            ))
            .map_err(err)?;
        }
    }
    Ok(())
}

/// A text style of `size` px centred on its anchor point.
fn centered(size: u32) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", size).into_font()).pos(Pos::new(HPos::Center, VPos::Center))
}

fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &BarChart) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let n_cat = c.categories.len().max(1);
    let n_ser = c.series.len().max(1);
    let (lo, hi) = padded(
        c.series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .chain(std::iter::once(0.0)),
    );
    let mut chart = chart_on(root, &c.title, 90, 0.0..n_cat as f64, lo..hi)?;
    category_mesh(&mut chart, &c.y_label)?;
    let w = 0.8 / n_ser as f64;
    for (s, (name, values)) in c.series.iter().enumerate() {
        let col = color(s);
        let bars: Vec<Rectangle<(f64, f64)>> = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(k, v)| {
                let x = k as f64 + 0.1 + s as f64 * w;
                Rectangle::new([(x, 0.0), (x + w * 0.92, *v)], col.filled())
            })
            .collect();
        chart
            .draw_series(bars)
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], col.filled()));
    }
    let (_, y_axis) = chart.backend_coord(&(0.0, lo));
    for (k, name) in c.categories.iter().enumerate() {
        let (px, _) = chart.backend_coord(&(k as f64 + 0.5, lo));
        let style = TextStyle::from(("sans-serif", 14).into_font())
            .transform(FontTransform::Rotate270)
            .pos(Pos::new(HPos::Right, VPos::Center));
        root.draw(&Text::new(name.clone(), (px, y_axis + 6), style))
            .map_err(err)?;
    }
    if !c.series.is_empty() {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_env_steps() {
        let got: Vec<String> = [
            0.0, -0.0, 0.25, 250.0, 500_000.0, 1e6, 1.5e6, 4e6, 1.31e9, -2e3, 12_345.0,
        ]
        .iter()
        .map(|v| tick(*v))
        .collect();
        assert_eq!(
            got,
            [
                "0", "0", "0.25", "250", "500k", "1M", "1.5M", "4M", "1310M", "-2k", "12.345k"
            ]
        );
    }

    /// A training curve has several points per pixel column and jumps up and down between them.
    /// In the PNG every column the line crosses must be painted without a hole, from its top
    /// row to its bottom one (plotters' fill of a thick polyline left holes there).
    #[test]
    fn a_noisy_line_has_no_holes_in_the_png() {
        let n = 2000;
        let mut state = 12345u64;
        let mut noise = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let x: Vec<f64> = (0..n).map(f64::from).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| f64::from(i) / f64::from(n) + 0.3 * noise())
            .collect();
        let chart = LineChart {
            title: "t".into(),
            x_label: "env steps".into(),
            y_label: "success".into(),
            series: vec![Series {
                name: "a".into(),
                x,
                y,
                band: None,
            }],
        };
        load_font().unwrap();
        let rgb = raster(&chart).unwrap();
        let c = color(0);
        let (w, h) = (SIZE.0 as usize, SIZE.1 as usize);
        let is_line = |col: usize, row: usize| {
            let i = (row * w + col) * 3;
            rgb[i..i + 3] == [c.0, c.1, c.2]
        };
        let mut columns = 0;
        // The left half only: the legend's sample line is in the lower right corner.
        for col in 0..w / 2 {
            let rows: Vec<usize> = (0..h).filter(|&r| is_line(col, r)).collect();
            if let (Some(&first), Some(&last)) = (rows.first(), rows.last()) {
                columns += 1;
                assert_eq!(
                    rows.len(),
                    last - first + 1,
                    "pixel column {col}: the line has holes between rows {first} and {last}"
                );
            }
        }
        assert!(
            columns > 300,
            "the line covers only {columns} pixel columns"
        );
    }

    /// The legend goes where the lines are not: the upper left for a rising curve, the upper right
    /// for a falling one, the lower right for one that hugs the top (its band counts too).
    #[test]
    fn the_legend_goes_to_the_emptiest_corner() {
        let chart = |y: Vec<f64>, band: Option<(Vec<f64>, Vec<f64>)>| LineChart {
            series: vec![Series {
                name: "a".into(),
                x: (0..y.len()).map(|i| i as f64).collect(),
                y,
                band,
            }],
            ..LineChart::default()
        };
        let rising: Vec<f64> = (0..100).map(f64::from).collect();
        let falling: Vec<f64> = rising.iter().rev().copied().collect();
        let range = ((0.0, 99.0), (0.0, 99.0));
        let corner = |c: &LineChart| legend_corner(c, range.0, range.1);
        assert_eq!(corner(&chart(rising.clone(), None)), Corner::UpperLeft);
        assert_eq!(corner(&chart(falling, None)), Corner::UpperRight);
        // A flat line at the top, its band reaching down to the bottom on the left half only.
        let top = vec![99.0; 100];
        let lo: Vec<f64> = (0..100).map(|i| if i < 50 { 0.0 } else { 99.0 }).collect();
        let hugging = chart(top.clone(), Some((lo, top)));
        assert_eq!(corner(&hugging), Corner::LowerRight);
    }

    #[test]
    fn writes_png_and_svg_of_each_kind() {
        let dir = tempfile::tempdir().unwrap();
        let lines = LineChart {
            title: "t".into(),
            x_label: "env steps".into(),
            y_label: "reward".into(),
            series: vec![Series {
                name: "a".into(),
                x: vec![0.0, 1.0, 2.0],
                y: vec![1.0, 2.0, 1.5],
                band: Some((vec![0.5, 1.5, 1.0], vec![1.5, 2.5, 2.0])),
            }],
        };
        let b = BoxStats {
            name: "SA".into(),
            q1: 1.0,
            median: 2.0,
            q3: 3.0,
            mean: 2.2,
            low: 0.0,
            high: 4.0,
            note: Some("12.5 % success".into()),
        };
        let boxes = BoxChart {
            title: "b".into(),
            y_label: "reward".into(),
            groups: vec![
                BoxGroup {
                    label: "ns 1.0".into(),
                    boxes: vec![b.clone(), b.clone()],
                },
                BoxGroup {
                    label: "ns 1.5".into(),
                    boxes: vec![b],
                },
            ],
        };
        let bars = BarChart {
            title: "c".into(),
            y_label: "reward".into(),
            categories: vec!["cube".into(), "pen".into()],
            series: vec![("SA".into(), vec![1.0, f64::NAN])],
        };
        let mut files = line_chart(&dir.path().join("l"), &lines).unwrap();
        files.extend(box_chart(&dir.path().join("b"), &boxes).unwrap());
        files.extend(bar_chart(&dir.path().join("c"), &bars).unwrap());
        assert_eq!(files.len(), 6);
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            if f.extension().unwrap() == "png" {
                assert_eq!(&bytes[1..4], b"PNG", "{}", f.display());
            } else {
                let text = String::from_utf8(bytes).unwrap();
                assert!(text.contains("<svg"), "{}", f.display());
            }
        }
    }
}
