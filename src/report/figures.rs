//! The figures: bifurcation diagram, waterfall of spectra, continuation overlay, basin map, and
//! the single-speed plots of `orbit`, each written as SVG and PNG.

use super::palette::sort_classes;
use super::plot::{
    CATEGORICAL, Panel, Series, Style, chart_svg, motion_color, panels_svg, scatter_svg,
    svg_to_png, write_svg_png,
};
use crate::analysis::attractors::UncertaintyFit;
use crate::analysis::coexistence::AttractorRow;
use crate::analysis::regimes::Regime;
use crate::analysis::summary::Line;
use crate::error::{Error, Result};
use crate::integrate::ensemble::Axis;
use crate::model::equations::{Contact, STATE_COLUMNS, State, XP, YP};
use plotters::prelude::*;
use plotters::style::RGBColor;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);
const ORANGE: RGBColor = RGBColor(255, 127, 14);

/// A point of a bifurcation diagram. Its `piece` tells the pieces of a k-piece set apart where
/// they overlap in the plotted coordinate (the paper-like two-piece set at 2040–2060 rad/s in
/// x_p): the shades alternate with the piece.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DiagramPoint {
    /// ω, rad/s.
    pub omega: f64,
    /// The plotted coordinate, μm.
    pub value: f64,
    /// Class, or attractor and class with several ICs.
    pub label: String,
    /// Which of the set's pieces the sample lies on, from 0, ranked by the pieces' mean value;
    /// 0 for a set of one piece. Defaults keep a checkpoint written before pieces were kept
    /// (its points were (ω, value, label) triples) readable.
    #[serde(default)]
    pub piece: u8,
    /// How many pieces the set has (k of period-k or of a k-piece torus), 1 for one, 0 for none
    /// (chaotic or failed).
    #[serde(default)]
    pub of: u8,
}

impl DiagramPoint {
    pub fn new(omega: f64, value: f64, label: &str) -> DiagramPoint {
        DiagramPoint {
            omega,
            value,
            label: label.to_string(),
            piece: 0,
            of: 1,
        }
    }
}

/// The piece of each of `values` (a set's plotted coordinate in visiting order) when the set has
/// `pieces` pieces visited in turn: sample n lies on subsequence n mod k, and the subsequences
/// are ranked by their mean so that the same piece gets the same rank at neighbouring speeds.
/// All 0 when there are fewer than two pieces, more than 255 or fewer samples than pieces.
pub fn diagram_pieces(values: &[f64], pieces: u32) -> Vec<u8> {
    let k = pieces as usize;
    if k < 2 || k > u8::MAX as usize || values.len() < k {
        return vec![0; values.len()];
    }
    let mean = |j: usize| {
        let sub: Vec<f64> = values[j..].iter().step_by(k).copied().collect();
        sub.iter().sum::<f64>() / sub.len() as f64
    };
    let means: Vec<f64> = (0..k).map(mean).collect();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| means[a].total_cmp(&means[b]));
    let mut rank = vec![0u8; k];
    for (r, &j) in order.iter().enumerate() {
        rank[j] = r as u8;
    }
    (0..values.len()).map(|n| rank[n % k]).collect()
}

/// The shade of piece `piece` of a set coloured `color`: even pieces in the colour itself, odd
/// ones darker, so that pieces next to each other in value (or over each other) differ.
pub fn piece_color(color: RGBColor, piece: u8) -> RGBColor {
    if piece.is_multiple_of(2) {
        color
    } else {
        let dark = |c: u8| (c as f64 * 0.5).round() as u8;
        RGBColor(dark(color.0), dark(color.1), dark(color.2))
    }
}

/// Keeps one point per pixel, label and shade: a sweep's samples overlap heavily, and an SVG of every
/// one of them would be tens of megabytes for the same picture.
pub fn one_per_pixel(points: &[DiagramPoint], size: (f64, f64)) -> Vec<&DiagramPoint> {
    let (xr, yr) = points.iter().fold(
        (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        ),
        |(x, y), p| {
            (
                (x.0.min(p.omega), x.1.max(p.omega)),
                (y.0.min(p.value), y.1.max(p.value)),
            )
        },
    );
    let bin =
        |v: f64, (lo, hi): (f64, f64), n: f64| (((v - lo) / (hi - lo).max(1e-300)) * n) as i64;
    let mut seen = HashSet::new();
    points
        .iter()
        .filter(|p| {
            seen.insert((
                bin(p.omega, xr, size.0),
                bin(p.value, yr, size.1),
                p.label.clone(),
                p.piece % 2,
            ))
        })
        .collect()
}

/// The bifurcation diagram of displacement `coord` (a state index) against ω, points coloured by
/// motion class (or attractor), the pieces of a set in alternating shades.
pub fn write_bifurcation(
    dir: &Path,
    points: &[DiagramPoint],
    coord: usize,
) -> Result<Vec<PathBuf>> {
    let name = STATE_COLUMNS[coord].trim_end_matches("_m");
    let points = one_per_pixel(points, (1200.0, 700.0));
    let mut labels: Vec<String> = points.iter().map(|p| p.label.clone()).collect();
    labels.sort();
    labels.dedup();
    sort_classes(&mut labels, |l| l);
    let shaded = points.iter().any(|p| p.piece % 2 == 1);
    let series: Vec<Series> = labels
        .iter()
        .flat_map(|l| (0..2u8).map(move |shade| (l, shade)))
        .map(|(l, shade)| Series {
            label: if shade == 0 { l.clone() } else { String::new() },
            color: piece_color(motion_color(l), shade),
            points: points
                .iter()
                .filter(|p| &p.label == l && p.piece % 2 == shade)
                .map(|p| (p.omega, p.value))
                .collect(),
            size: 0,
        })
        .collect();
    let title = if shaded {
        format!(
            "Bifurcation diagram of {name} (stroboscopic samples; a set's pieces alternate light and dark)"
        )
    } else {
        format!("Bifurcation diagram of {name} (stroboscopic samples)")
    };
    let svg = scatter_svg(
        &title,
        "ω (rad/s)",
        &format!("{name} (μm)"),
        &series,
        (1200, 700),
        1,
    )?;
    write_svg_png(dir, "bifurcation", &svg)
}

/// Depth of the waterfall's dB scale: a line this far below the run's strongest is drawn at
/// its row's baseline.
const WATERFALL_DB: f64 = 80.0;

/// Spectra stacked by speed in dB: each line's height is 20 log10(a / a_max) above −80 dB, the
/// 80 dB span 2.5 rows; `ball_pass` is N_b ω_c / ω, marked with ω and 2ω. `of` is the speeds of
/// the sweep, of which these are every `stride`-th.
pub fn write_waterfall_plot(
    dir: &Path,
    spectra: &[(f64, Vec<Line>)],
    ball_pass: f64,
    (stride, of): (u64, u64),
) -> Result<Vec<PathBuf>> {
    let amax = spectra
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .fold(0.0, f64::max)
        .max(1e-300);
    let spacing = if spectra.len() > 1 {
        (spectra[spectra.len() - 1].0 - spectra[0].0) / (spectra.len() - 1) as f64
    } else {
        1.0
    };
    let height = |a: f64| {
        let db = 20.0 * (a.max(1e-300) / amax).log10();
        (db + WATERFALL_DB).max(0.0) / WATERFALL_DB * 2.5 * spacing
    };
    let series: Vec<Series> = spectra
        .iter()
        .map(|(w, sp)| Series {
            label: String::new(),
            color: BLUE,
            points: sp.iter().map(|(f, a)| (*f, w + height(*a))).collect(),
            size: 0,
        })
        .collect();
    let which = if stride > 1 {
        format!("{} of {of} speeds, one in {stride}", spectra.len())
    } else {
        format!("all {of} speeds")
    };
    let svg = chart_svg(
        &format!(
            "Waterfall: x_p spectra in dB ({which}; 0 dB = {:.2} μm, 80 dB = 2.5 rows)",
            amax * 1e6
        ),
        ORDER_AXIS,
        "ω (rad/s), spectrum offset",
        &series,
        (1000, 900),
        Style::Lines,
        &[
            (1.0, "ω".into()),
            (2.0, "2ω".into()),
            (ball_pass, "N_b ω_c".into()),
        ],
    )?;
    write_svg_png(dir, "waterfall", &svg)
}

/// The frequency axis of every spectrum: orders of the shaft speed.
const ORDER_AXIS: &str = "order (× shaft speed)";

/// The up and down sweeps' diagrams on one plot: `passes` are (direction name, points).
pub fn write_continuation_plot(
    dir: &Path,
    passes: &[(&str, &[DiagramPoint])],
) -> Result<Vec<PathBuf>> {
    let colors = [BLUE, RED];
    let series: Vec<Series> = passes
        .iter()
        .enumerate()
        .map(|(k, (d, pts))| Series {
            label: format!("sweep {d}"),
            color: colors[k % 2],
            points: pts.iter().map(|p| (p.omega, p.value)).collect(),
            // Where the two sweeps coincide the first (up) shows as a ring around the second.
            size: if k == 0 { 3 } else { 1 },
        })
        .collect();
    let svg = scatter_svg(
        "Continuation: up and down sweeps (stroboscopic samples)",
        "ω (rad/s)",
        "x_p (μm)",
        &series,
        (1200, 700),
        1,
    )?;
    write_svg_png(dir, "continuation", &svg)
}

/// Grid spacing of an axis (SI); a nominal one for a single point.
fn spacing(a: &Axis) -> f64 {
    if a.n > 1 {
        (a.hi - a.lo) / (a.n - 1) as f64
    } else {
        1e-9
    }
}

/// Axis title and the factor from SI to the plotted unit (μm or mm/s).
fn axis_label(a: &Axis) -> (String, f64) {
    let name = STATE_COLUMNS[a.coord];
    if name.ends_with("_m_s") {
        (format!("{} (mm/s)", name.trim_end_matches("_m_s")), 1e3)
    } else {
        (format!("{} (μm)", name.trim_end_matches("_m")), 1e6)
    }
}

/// Rectangles of one attractor's basin: runs of equal labels along a row become one rectangle.
fn basin_rects(
    labels: &[usize],
    id: usize,
    x: &Axis,
    y: &Axis,
    color: RGBColor,
) -> Vec<Rectangle<(f64, f64)>> {
    let ((_, xs), (_, ys)) = (axis_label(x), axis_label(y));
    let (dx, dy) = (spacing(x), spacing(y));
    let mut rects = Vec::new();
    for j in 0..y.n {
        let mut i = 0;
        while i < x.n {
            if labels[j * x.n + i] != id {
                i += 1;
                continue;
            }
            let start = i;
            while i < x.n && labels[j * x.n + i] == id {
                i += 1;
            }
            let (xa, xb) = (
                (x.value(start) - dx / 2.0) * xs,
                (x.value(i - 1) + dx / 2.0) * xs,
            );
            let yc = y.value(j) * ys;
            rects.push(Rectangle::new(
                [(xa, yc - dy * ys / 2.0), (xb, yc + dy * ys / 2.0)],
                color.filled(),
            ));
        }
    }
    rects
}

/// Width of the key beside a basin map, pixels: the key never covers the basins.
const BASIN_KEY: u32 = 380;

/// The basin map at speed `omega`: each attractor's basin in its colour, the key beside it, the
/// uncertainty exponent with its error in the title.
#[allow(
    clippy::too_many_arguments,
    reason = "a basin map is its labels, attractors and their marks on two axes, with its speed and fit"
)]
pub fn basin_svg(
    labels: &[usize],
    atts: &[AttractorRow],
    marks: &[&[[f64; 2]]],
    x: &Axis,
    y: &Axis,
    omega: f64,
    fit: Option<&UncertaintyFit>,
) -> Result<String> {
    let err = |e: &dyn std::fmt::Debug| Error::Plot(format!("{e:?}"));
    let ((xl, xs), (yl, ys)) = (axis_label(x), axis_label(y));
    let (dx, dy) = (spacing(x), spacing(y));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900 + BASIN_KEY, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (plot, key) = root.split_horizontally(900);
        let title = match fit {
            Some(UncertaintyFit {
                alpha,
                std_err: Some(e),
                ..
            }) => format!("Basins at ω = {omega} rad/s (uncertainty exponent {alpha:.3} ± {e:.3})"),
            Some(f) => format!(
                "Basins at ω = {omega} rad/s (uncertainty exponent {:.2}, two spacings)",
                f.alpha
            ),
            None => format!("Basins at ω = {omega} rad/s"),
        };
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(
                ((x.lo - dx / 2.0) * xs)..((x.hi + dx / 2.0) * xs),
                ((y.lo - dy / 2.0) * ys)..((y.hi + dy / 2.0) * ys),
            )
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(xl)
            .y_desc(yl)
            .disable_mesh()
            .draw()
            .map_err(|e| err(&e))?;
        let (xr, yr) = (chart.x_range(), chart.y_range());
        let inside: Vec<Vec<(f64, f64)>> = marks
            .iter()
            .map(|m| {
                m.iter()
                    .map(|p| (p[0] * xs, p[1] * ys))
                    .filter(|p| xr.contains(&p.0) && yr.contains(&p.1))
                    .collect()
            })
            .collect();
        for a in atts {
            let color = motion_color(&format!("A{} ", a.attractor));
            chart
                .draw_series(basin_rects(labels, a.attractor, x, y, color))
                .map_err(|e| err(&e))?;
        }
        // The marks over every basin: a black dot ringed in white shows on any colour.
        for (a, pts) in atts.iter().zip(&inside) {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, WHITE.filled())))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, BLACK.filled())))
                .map_err(|e| err(&e))?;
            if let Some(&p) = pts.first() {
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("A{}", a.attractor),
                        p,
                        ("sans-serif", 15).into_font().color(&BLACK),
                    )))
                    .map_err(|e| err(&e))?;
            }
        }
        for (k, a) in atts.iter().enumerate() {
            let color = motion_color(&format!("A{} ", a.attractor));
            let yk = 60 + 44 * k as i32;
            key.draw(&Rectangle::new([(8, yk - 7), (22, yk + 7)], color.filled()))
                .map_err(|e| err(&e))?;
            key.draw(&Text::new(
                format!(
                    "A{}: {}, basin {:.1} %",
                    a.attractor,
                    a.motion,
                    100.0 * a.share
                ),
                (30, yk - 8),
                ("sans-serif", 14),
            ))
            .map_err(|e| err(&e))?;
            let outside = match (marks.get(k), inside.get(k)) {
                (Some(m), Some(i)) if !m.is_empty() && i.is_empty() => "; its set lies off the map",
                _ => "",
            };
            key.draw(&Text::new(
                format!("x_p extent {:.3} μm{outside}", a.x_p_extent_m * 1e6),
                (30, yk + 9),
                ("sans-serif", 13),
            ))
            .map_err(|e| err(&e))?;
        }
        if marks.iter().any(|m| !m.is_empty()) {
            let yk = 60 + 44 * atts.len() as i32;
            key.draw(&Circle::new((15, yk), 4, BLACK.filled()))
                .map_err(|e| err(&e))?;
            for (j, line) in [
                "each attractor's stroboscopic set,".to_string(),
                format!(
                    "its first point's last {} returns",
                    marks.iter().map(|m| m.len()).max().unwrap_or(0)
                ),
                "(projected on these two coordinates)".to_string(),
            ]
            .iter()
            .enumerate()
            {
                key.draw(&Text::new(
                    line.clone(),
                    (30, yk - 8 + 16 * j as i32),
                    ("sans-serif", 13),
                ))
                .map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// basin.svg and basin.png.
pub fn write_basin_map(dir: &Path, svg: &str) -> Result<Vec<PathBuf>> {
    let png = svg_to_png(svg)?;
    Ok(vec![
        super::atomic::write_bytes(dir, "basin.svg", svg.as_bytes())?,
        super::atomic::write_bytes(dir, "basin.png", &png)?,
    ])
}

/// What the single-speed plots show: the dense window with its times (s), the Poincaré samples,
/// the x_p spectrum in multiples of the shaft frequency, and the title's speed and class.
pub struct OrbitPlots<'a> {
    pub omega: f64,
    pub motion: String,
    pub dense: &'a [State<f64>],
    pub times: Vec<f64>,
    pub samples: &'a [State<f64>],
    /// (frequency / (ω/2π), amplitude m).
    pub spectrum: Vec<Line>,
    /// The spectrum's amplitude in dB re 1 μm (true) or in μm.
    pub spectrum_db: bool,
    /// Dense points the time history and the contact forces show (the first few revolutions
    /// of the dense window; the spectrum uses all of it).
    pub plot_points: usize,
    pub ball_pass: f64,
    /// Bearing contacts (right, left) at every step end of the dense window: `contacts[k]` at
    /// `times[k + 1]`.
    pub contacts: &'a [[Contact<f64>; 2]],
    /// Ball-pass phase ψ of each sample, rad (analysis::torus::ball_pass_phase).
    pub psi: Vec<f64>,
    /// The pieces the map visits in turn (analysis::classify::Motion::pieces): the double section
    /// colours samples n mod that many.
    pub pieces: u32,
}

/// The double section: each stroboscopic sample's x_p against its ball-pass phase ψ. A response
/// locked to the forcing torus draws k curves over ψ (one colour per piece n mod k; a doubled
/// torus's one curve covering ψ twice in one colour), a 3-torus a band, chaos a cloud.
fn double_section(p: &OrbitPlots, title: String) -> Result<String> {
    let points: Vec<(f64, f64)> = p
        .samples
        .iter()
        .zip(&p.psi)
        .map(|(s, psi)| (psi / std::f64::consts::TAU, s[XP] * 1e6))
        .collect();
    chart_svg(
        &title,
        PSI_AXIS,
        "x_p (μm)",
        &section_series(&points, p.pieces),
        (900, 600),
        Style::Points(2),
        &[],
    )
}

const PSI_AXIS: &str = "ball-pass phase ψ / 2π";

/// A double section's points (ψ/2π, x_p in μm), in sample order, as one series per
/// subsequence n mod k (k the pieces, 0 or 1 for one series; more than the palette's colours
/// are drawn in one).
fn section_series(points: &[(f64, f64)], pieces: u32) -> Vec<Series> {
    let k = (pieces as usize).clamp(1, CATEGORICAL.len());
    (0..k)
        .map(|j| Series {
            label: if k > 1 {
                format!("n mod {k} = {j}")
            } else {
                String::new()
            },
            color: CATEGORICAL[j],
            points: points
                .iter()
                .enumerate()
                .filter(|(n, _)| n % k == j)
                .map(|(_, p)| *p)
                .collect(),
            size: 0,
        })
        .collect()
}

/// One speed's double section kept for the sweep report: instance 0 of the speed (IC 0, cell
/// 0), its class, and its samples as (ψ/2π, x_p in μm), single precision (a picture).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SectionData {
    pub omega: f64,
    pub motion: String,
    /// The pieces the map visits in turn (an older checkpoint calls the field period).
    #[serde(alias = "period")]
    pub pieces: u32,
    pub points: Vec<(f32, f32)>,
}

/// Most samples a kept double section holds (the last ones of the record).
pub const SECTION_SAMPLES: usize = 1000;

/// Most panels of the sweep's double sections.
pub const MAX_SECTION_PANELS: usize = 12;

/// The kept section of each regime that lies nearest the middle of its speed range, for the
/// `MAX_SECTION_PANELS` regimes of most speeds (in speed order); regimes with no kept section
/// inside them have no panel.
pub fn regime_sections<'a>(regimes: &[Regime], kept: &'a [SectionData]) -> Vec<&'a SectionData> {
    let mut chosen: Vec<(&Regime, &SectionData)> = regimes
        .iter()
        .filter_map(|r| {
            let mid = 0.5 * (r.start_rad_s + r.end_rad_s);
            kept.iter()
                .filter(|s| {
                    s.motion == r.motion && s.omega >= r.start_rad_s && s.omega <= r.end_rad_s
                })
                .min_by(|a, b| (a.omega - mid).abs().total_cmp(&(b.omega - mid).abs()))
                .map(|s| (r, s))
        })
        .collect();
    chosen.sort_by_key(|c| std::cmp::Reverse(c.0.speeds));
    chosen.truncate(MAX_SECTION_PANELS);
    chosen.sort_by(|a, b| a.1.omega.total_cmp(&b.1.omega));
    chosen.into_iter().map(|c| c.1).collect()
}

/// double_sections: one double-section panel per regime (`regime_sections`), as SVG and PNG;
/// nothing when no regime has a kept section.
pub fn write_double_sections(
    dir: &Path,
    regimes: &[Regime],
    kept: &[SectionData],
) -> Result<Vec<PathBuf>> {
    let panels: Vec<Panel> = regime_sections(regimes, kept)
        .into_iter()
        .map(|s| {
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|&(a, b)| (a as f64, b as f64))
                .collect();
            Panel {
                title: format!("ω = {} rad/s, {}", s.omega, s.motion),
                series: section_series(&points, s.pieces),
            }
        })
        .collect();
    if panels.is_empty() {
        return Ok(Vec::new());
    }
    let svg = panels_svg(
        "Double sections: x_p against the ball-pass phase, one speed per regime",
        PSI_AXIS,
        "x_p (μm)",
        &panels,
        3,
        (520, 380),
        2,
    )?;
    write_svg_png(dir, "double_sections", &svg)
}

/// time_history, phase_portrait, orbits, poincare_map, contact_force, spectrum and
/// double_section, as SVG and PNG.
pub fn write_orbit_plots(dir: &Path, p: &OrbitPlots) -> Result<Vec<PathBuf>> {
    let um = 1e6;
    let title = |what: &str| format!("{what} at ω = {} rad/s ({})", p.omega, p.motion);
    let one = |label: &str, color: RGBColor, pts: Vec<(f64, f64)>| Series {
        label: label.into(),
        color,
        points: pts,
        size: 0,
    };
    let t_ms = |k: usize| p.times[k] * 1e3;
    let d = p.dense;
    // The time history and the contact forces: the first plotted revolutions only.
    let shown = &d[..p.plot_points.clamp(1, d.len())];
    let plots = [
        (
            "time_history",
            title("Time history"),
            "t (ms)",
            "displacement (μm)",
            (1100, 500),
            Style::Lines,
            vec![
                one(
                    "x_p",
                    BLUE,
                    shown
                        .iter()
                        .enumerate()
                        .map(|(k, s)| (t_ms(k), s[XP] * um))
                        .collect(),
                ),
                one(
                    "y_p",
                    ORANGE,
                    shown
                        .iter()
                        .enumerate()
                        .map(|(k, s)| (t_ms(k), s[YP] * um))
                        .collect(),
                ),
            ],
        ),
        (
            "phase_portrait",
            title("Phase portrait"),
            "x_p (μm)",
            "ẋ_p (mm/s)",
            (800, 700),
            Style::Lines,
            vec![one(
                "",
                BLUE,
                d.iter().map(|s| (s[XP] * um, s[8] * 1e3)).collect(),
            )],
        ),
        (
            "orbits",
            title("Orbits"),
            "x (μm)",
            "y (μm)",
            (800, 700),
            Style::Lines,
            vec![
                one(
                    "disk (x_p, y_p)",
                    BLUE,
                    d.iter().map(|s| (s[XP] * um, s[YP] * um)).collect(),
                ),
                one(
                    "right journal (x_R, y_R)",
                    ORANGE,
                    d.iter().map(|s| (s[0] * um, s[1] * um)).collect(),
                ),
            ],
        ),
        (
            "poincare_map",
            title("Poincaré map (once per revolution)"),
            "x_p (μm)",
            "ẋ_p (mm/s)",
            (800, 700),
            Style::Points(2),
            vec![one(
                "",
                BLUE,
                p.samples.iter().map(|s| (s[XP] * um, s[8] * 1e3)).collect(),
            )],
        ),
    ];
    let force = |k: &Contact<f64>| (k.fx * k.fx + k.fy * k.fy).sqrt();
    let over_time = |f: &dyn Fn(&[Contact<f64>; 2]) -> f64| {
        p.contacts[..(p.plot_points.saturating_sub(1)).clamp(1, p.contacts.len().max(1))]
            .iter()
            .enumerate()
            .map(|(k, c)| (t_ms(k + 1), f(c)))
            .collect::<Vec<_>>()
    };
    let contact = (
        "contact_force",
        title("Bearing contact forces"),
        "t (ms)",
        "force (N)",
        (1100, 500),
        Style::Lines,
        vec![
            // The right bearing wide underneath, the left thin on top: where the two carry the
            // same load both stay visible.
            Series {
                size: 4,
                ..one("right bearing |f|", BLUE, over_time(&|c| force(&c[0])))
            },
            one("left bearing |f|", ORANGE, over_time(&|c| force(&c[1]))),
            one(
                "right bearing, largest ball load",
                RGBColor(44, 160, 44),
                over_time(&|c| c[0].q_max),
            ),
        ],
    );
    let mut files = Vec::new();
    for (stem, t, xl, yl, size, style, series) in plots.into_iter().chain([contact]) {
        files.extend(write_svg_png(
            dir,
            stem,
            &chart_svg(&t, xl, yl, &series, size, style, &[])?,
        )?);
    }
    let level = |a: f64| {
        if p.spectrum_db {
            20.0 * (a * um).max(1e-6).log10()
        } else {
            a * um
        }
    };
    let spec = vec![one(
        "",
        BLUE,
        p.spectrum
            .iter()
            .filter(|(f, _)| *f <= 8.0)
            .map(|(f, a)| (*f, level(*a)))
            .collect(),
    )];
    let markers = [
        (1.0, "ω".into()),
        (2.0, "2ω".into()),
        (p.ball_pass, "N_b ω_c".into()),
    ];
    let svg = chart_svg(
        &title("Amplitude spectrum of x_p (Hann window)"),
        ORDER_AXIS,
        if p.spectrum_db {
            "amplitude (dB re 1 μm)"
        } else {
            "amplitude (μm)"
        },
        &spec,
        (1100, 500),
        Style::Lines,
        &markers,
    )?;
    files.extend(write_svg_png(dir, "spectrum", &svg)?);
    let ds = double_section(p, title("Double section: x_p against the ball-pass phase"))?;
    files.extend(write_svg_png(dir, "double_section", &ds)?);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_are_ranked_by_their_mean_whatever_sample_comes_first() {
        // Three pieces visited in turn, with means 5, −2 and 1: ranks 2, 0, 1.
        let set: Vec<f64> = (0..30)
            .map(|n| [5.0, -2.0, 1.0][n % 3] + 0.01 * n as f64)
            .collect();
        let ranks = diagram_pieces(&set, 3);
        assert_eq!(&ranks[..6], &[2, 0, 1, 2, 0, 1]);
        // Starting one sample later (another phase of the same orbit) gives each piece its rank.
        let later = diagram_pieces(&set[1..], 3);
        assert_eq!(&later[..3], &[0, 1, 2]);
        assert!(diagram_pieces(&set, 1).iter().all(|&r| r == 0));
        assert!(
            diagram_pieces(&set[..2], 3).iter().all(|&r| r == 0),
            "fewer samples than pieces"
        );
    }

    #[test]
    fn points_of_a_checkpoint_written_before_pieces_still_read() {
        // Older parts stored each point as an (ω, value, label) triple.
        let old = rmp_serde::to_vec_named(&vec![(2050.0, -31.5, "period-2".to_string())]).unwrap();
        let read: Vec<DiagramPoint> = rmp_serde::from_slice(&old).unwrap();
        assert_eq!(
            read,
            vec![DiagramPoint {
                of: 0,
                ..DiagramPoint::new(2050.0, -31.5, "period-2")
            }]
        );
        let new = DiagramPoint {
            piece: 1,
            of: 2,
            ..DiagramPoint::new(2050.0, -31.5, "period-2")
        };
        let back: DiagramPoint =
            rmp_serde::from_slice(&rmp_serde::to_vec_named(&new).unwrap()).unwrap();
        assert_eq!(back, new);
    }

    #[test]
    fn odd_pieces_are_drawn_darker_and_thinning_keeps_both_shades() {
        assert_eq!(piece_color(RGBColor(44, 160, 44), 0), RGBColor(44, 160, 44));
        assert_eq!(piece_color(RGBColor(44, 160, 44), 1), RGBColor(22, 80, 22));
        // Two pieces over each other in one pixel: one point of each is kept.
        let pts: Vec<DiagramPoint> = (0..4)
            .map(|n| DiagramPoint {
                piece: n % 2,
                of: 2,
                ..DiagramPoint::new(1.0, 0.0, "period-2")
            })
            .collect();
        assert_eq!(one_per_pixel(&pts, (10.0, 10.0)).len(), 2);
    }

    fn regime(start: f64, end: f64, motion: &str, speeds: usize) -> Regime {
        Regime {
            start_rad_s: start,
            end_rad_s: end,
            motion: motion.into(),
            period: 0,
            speeds,
            unsettled: 0,
            xp_extent_min_m: 0.0,
            xp_extent_max_m: 0.0,
            lyapunov_min_1_s: 0.0,
            lyapunov_max_1_s: 0.0,
        }
    }

    fn kept(omega: f64, motion: &str) -> SectionData {
        SectionData {
            omega,
            motion: motion.into(),
            pieces: 1,
            points: vec![(0.5, 1.0)],
        }
    }

    #[test]
    fn each_regime_shows_its_kept_section_nearest_its_middle() {
        let regimes = [
            regime(1700.0, 1750.0, "period-1", 6),
            regime(1760.0, 1760.0, "chaotic", 1),
            regime(1770.0, 1900.0, "quasi-periodic", 14),
        ];
        let sections = [
            kept(1700.0, "period-1"),
            kept(1720.0, "period-1"),
            kept(1740.0, "period-1"),
            // Inside the chaotic regime's range but of another class (another IC's regime
            // boundary falls elsewhere): not its picture.
            kept(1760.0, "period-1"),
            kept(1770.0, "quasi-periodic"),
            kept(1800.0, "quasi-periodic"),
        ];
        let got: Vec<f64> = regime_sections(&regimes, &sections)
            .iter()
            .map(|s| s.omega)
            .collect();
        assert_eq!(got, [1720.0, 1800.0]);
    }

    #[test]
    fn the_widest_regimes_keep_their_panels_in_speed_order() {
        let n = MAX_SECTION_PANELS + 3;
        // Regime i spans i + 1 speeds: the three narrowest (i = 0, 1, 2) lose their panels.
        let regimes: Vec<Regime> = (0..n)
            .map(|i| regime(100.0 * i as f64, 100.0 * i as f64 + 50.0, "chaotic", i + 1))
            .collect();
        let sections: Vec<SectionData> = (0..n)
            .rev()
            .map(|i| kept(100.0 * i as f64 + 20.0, "chaotic"))
            .collect();
        let got: Vec<f64> = regime_sections(&regimes, &sections)
            .iter()
            .map(|s| s.omega)
            .collect();
        let want: Vec<f64> = (3..n).map(|i| 100.0 * i as f64 + 20.0).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn a_locked_section_is_split_into_its_subsequences() {
        let points: Vec<(f64, f64)> = (0..10).map(|n| (n as f64 / 10.0, n as f64)).collect();
        let s = section_series(&points, 3);
        assert_eq!(s.len(), 3);
        assert_eq!(s[1].label, "n mod 3 = 1");
        assert_eq!(s[1].points, [(0.1, 1.0), (0.4, 4.0), (0.7, 7.0)]);
        let one = section_series(&points, 0);
        assert_eq!((one.len(), one[0].points.len()), (1, 10));
        assert!(one[0].label.is_empty());
    }
}
