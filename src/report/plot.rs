//! Plots: drawn as SVG with plotters (no font needed), rasterised to PNG with resvg and an
//! embedded DejaVu Sans so the PNG has the same labels on a machine without fonts.

use super::atomic::write_bytes;
use crate::error::{Error, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// DejaVu Sans (license in src/fonts/LICENSE).
const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// A set of points drawn in one colour, with a legend entry.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
    /// Point radius or line width in pixels; 0 for the chart style's own.
    pub size: u32,
}

pub use super::palette::CATEGORICAL;

/// The colour of a motion class label in every plot (report::palette).
pub fn motion_color(label: &str) -> RGBColor {
    super::palette::class_color(label)
}

fn err<E: std::fmt::Debug>(e: E) -> Error {
    Error::Plot(format!("{e:?}"))
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.03).max(hi.abs().max(1.0) * 1e-9);
    (lo - pad, hi + pad)
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Filled circles of this radius (pixels).
    Points(u32),
    /// A polyline through the points in order.
    Lines,
}

/// A scatter plot as an SVG document.
pub fn scatter_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    size: (u32, u32),
    point: u32,
) -> Result<String> {
    chart_svg(
        title,
        x_label,
        y_label,
        series,
        size,
        Style::Points(point),
        &[],
    )
}

/// A chart of point or line series as an SVG document, with optional labelled vertical markers.
pub fn chart_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    size: (u32, u32),
    style: Style,
    markers: &[(f64, String)],
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let labels = Labels {
            title,
            title_size: 22,
            x: x_label,
            y: y_label,
        };
        draw_chart(&root, &labels, series, style, markers)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One panel of a grid: its title and series.
pub struct Panel {
    pub title: String,
    pub series: Vec<Series>,
}

/// Panels of point series in a grid of `cols` columns, each `panel` pixels, under one title,
/// as an SVG document (each panel scaled to its own data).
pub fn panels_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
    cols: usize,
    panel: (u32, u32),
    point: u32,
) -> Result<String> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (panel.0 * cols as u32, panel.1 * rows as u32 + 40);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let body = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        for (area, p) in body.split_evenly((rows, cols)).iter().zip(panels) {
            let labels = Labels {
                title: &p.title,
                title_size: 16,
                x: x_label,
                y: y_label,
            };
            draw_chart(area, &labels, &p.series, Style::Points(point), &[])?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// A chart's title (and its font size) and axis descriptions.
struct Labels<'a> {
    title: &'a str,
    title_size: u32,
    x: &'a str,
    y: &'a str,
}

fn draw_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    labels: &Labels,
    series: &[Series],
    style: Style,
    markers: &[(f64, String)],
) -> Result<()> {
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(labels.title, ("sans-serif", labels.title_size))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    for (x, label) in markers.iter().filter(|m| m.0 >= x0 && m.0 <= x1) {
        let c = RGBColor(120, 120, 120);
        chart
            .draw_series(LineSeries::new([(*x, y0), (*x, y1)], c.stroke_width(1)))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (*x, y1 - (y1 - y0) * 0.04),
                ("sans-serif", 14).into_font().color(&c),
            )))
            .map_err(err)?;
    }
    for s in series.iter().filter(|s| !s.points.is_empty()) {
        let c = s.color;
        let drawn = match style {
            Style::Points(r) => {
                let r = if s.size > 0 { s.size } else { r };
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .map(|&(x, y)| Circle::new((x, y), r, c.filled())),
                    )
                    .map_err(err)?
            }
            Style::Lines => chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    c.stroke_width(s.size.max(1)),
                ))
                .map_err(err)?,
        };
        if !s.label.is_empty() {
            drawn
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        }
    }
    if series.iter().any(|s| !s.label.is_empty()) {
        draw_legend(&mut chart, 0.85)?;
    }
    Ok(())
}

/// The legend box, upper left on every plot, over a white background of `opacity`.
pub fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    opacity: f64,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)
}

/// Rasterises an SVG document to PNG bytes.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>> {
    let mut opt = resvg::usvg::Options::default();
    let db = opt.fontdb_mut();
    db.load_font_data(FONT.to_vec());
    db.set_sans_serif_family("DejaVu Sans");
    opt.font_family = "DejaVu Sans".into();
    let tree = resvg::usvg::Tree::from_str(svg, &opt).map_err(err)?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| Error::Plot("empty image".into()))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(err)
}

/// Writes `stem.svg` and `stem.png` into `dir`, each atomically.
pub fn write_svg_png(dir: &Path, stem: &str, svg: &str) -> Result<Vec<PathBuf>> {
    let png = svg_to_png(svg)?;
    Ok(vec![
        write_bytes(dir, &format!("{stem}.svg"), svg.as_bytes())?,
        write_bytes(dir, &format!("{stem}.png"), &png)?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_has_the_svg_size_and_drawn_pixels() {
        let s = Series {
            label: "period-1".into(),
            color: motion_color("period-1"),
            points: vec![(0.0, 0.0), (1.0, 2.0), (2.0, 1.0)],
            size: 0,
        };
        let svg = scatter_svg("test", "ω (rad/s)", "x_p (μm)", &[s], (400, 300), 3).unwrap();
        assert!(svg.contains("ω (rad/s)") && svg.contains("<circle"));
        let png = svg_to_png(&svg).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert_eq!((w, h), (400, 300));
    }
}
