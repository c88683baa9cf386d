//! Regime maps: map.csv (one row per cell) and the motion, Lyapunov, amplitude, peak ball load and
//! contact-loss maps as SVG and PNG, over speed × parameter or parameter × parameter.

use super::atomic::write_bytes;
use super::columnar::{Format, write_as};
use super::csv::num;
use super::plot::svg_to_png;
use super::units;
use crate::analysis::classify::Motion;
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One axis of a map: its title (with unit), CSV column and values, in grid order.
#[derive(Clone, Debug)]
pub struct MapAxis {
    /// The axis as a reader names it, with its display unit.
    pub title: String,
    pub column: &'static str,
    /// SI values of the grid.
    pub values: Vec<f64>,
    /// From SI to the axis's display unit (ticks show values × factor).
    pub factor: f64,
}

/// What one cell of a map found (from its first initial condition).
#[derive(Clone, Debug)]
pub struct MapCell {
    /// Shaft speed, rad/s.
    pub omega: f64,
    /// The varied parameters' values, SI, in --param order.
    pub params: Vec<f64>,
    pub motion: Motion,
    pub pieces: u32,
    /// λ1 and its standard error, 1/s (NaN when not computed).
    pub lyapunov: (f64, f64),
    /// Extent of the x_p Poincaré set, m.
    pub xp_extent: f64,
    /// Distinct attractors among the cell's initial conditions (None with a single IC).
    pub attractors: Option<usize>,
    /// Over the record window, the larger of the two bearings': peak resultant force (N), peak
    /// ball load (N) and contact-loss fraction (NaN when not measured).
    pub peak_force_n: f64,
    pub peak_ball_n: f64,
    pub contact_loss: f64,
    /// Revolutions before the record, and whether it had settled (analysis::settle; true where
    /// no settling ran).
    pub transient_revs: u64,
    pub settled: bool,
}

/// A map: cells row-major (y slowest), `cells[j * nx + i]` at (x.values[i], y.values[j]).
pub struct RegimeMap {
    pub x: MapAxis,
    pub y: MapAxis,
    /// Column names of the varied parameters (in --param order).
    pub param_columns: Vec<&'static str>,
    pub cells: Vec<MapCell>,
}

impl RegimeMap {
    fn nx(&self) -> usize {
        self.x.values.len()
    }
    fn ny(&self) -> usize {
        self.y.values.len()
    }
}

/// The class as the motion map names it: period-k and k-piece tori told apart.
pub fn map_label(c: &MapCell) -> String {
    match c.motion {
        Motion::QuasiPeriodic if c.pieces > 1 => format!("quasi-periodic, {} pieces", c.pieces),
        m => m.label(),
    }
}

fn map_color(c: &MapCell) -> RGBColor {
    super::palette::class_color(&map_label(c))
}

/// Colour scale levels of the continuous maps (cells of one level merge into one rectangle).
const LEVELS: f64 = 20.0;

fn mix(a: (f64, f64, f64), b: (f64, f64, f64), t: f64) -> RGBColor {
    let c = |x: f64, y: f64| (x + (y - x) * t).round() as u8;
    RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Diverging blue–white–red, centred on 0, for t in [−1, 1].
fn diverging(t: f64) -> RGBColor {
    let t = ((t.clamp(-1.0, 1.0) * LEVELS).round()) / LEVELS;
    if t < 0.0 {
        mix((255.0, 255.0, 255.0), (59.0, 76.0, 192.0), -t)
    } else {
        mix((255.0, 255.0, 255.0), (180.0, 4.0, 38.0), t)
    }
}

/// Sequential white–dark blue for t in [0, 1].
fn sequential(t: f64) -> RGBColor {
    mix(
        (247.0, 251.0, 255.0),
        (8.0, 48.0, 107.0),
        ((t.clamp(0.0, 1.0) * LEVELS).round()) / LEVELS,
    )
}

const GREY: RGBColor = RGBColor(160, 160, 160);

/// map.csv: one row per cell, SI.
pub fn write_map_csv(dir: &Path, m: &RegimeMap, format: Format) -> Result<PathBuf> {
    let with_ics = m.cells.first().is_some_and(|c| c.attractors.is_some());
    let mut header = String::from("omega_rad_s");
    for c in &m.param_columns {
        header += &format!(",{c}");
    }
    header += ",motion,period,pieces,lyapunov_1_s,lyapunov_std_err_1_s,x_p_extent_m,peak_force_N,\
        peak_ball_load_N,contact_loss,transient_revs,settled";
    if with_ics {
        header += ",attractors";
    }
    let rows = m.cells.iter().map(|c| {
        let params: String = c.params.iter().map(|v| format!(",{v:e}")).collect();
        let mut line = format!(
            "{}{params},{},{},{},{},{},{:e}",
            c.omega,
            c.motion.label(),
            c.motion.period(),
            c.pieces,
            num(c.lyapunov.0),
            num(c.lyapunov.1),
            c.xp_extent
        );
        line += &format!(
            ",{},{},{},{},{}",
            num(c.peak_force_n),
            num(c.peak_ball_n),
            num(c.contact_loss),
            c.transient_revs,
            c.settled
        );
        if let Some(a) = c.attractors {
            line += &format!(",{a}");
        }
        line
    });
    write_as(dir, "map", format, &header, rows)
}

/// The five maps, each as SVG and PNG.
pub fn write_map_plots(dir: &Path, m: &RegimeMap) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    // Motion classes, with a legend of the ones present.
    let mut labels: Vec<(String, RGBColor)> = Vec::new();
    for c in &m.cells {
        let l = map_label(c);
        if !labels.iter().any(|x| x.0 == l) {
            labels.push((l, map_color(c)));
        }
    }
    super::palette::sort_classes(&mut labels, |l| &l.0);
    files.extend(write_heatmap(
        dir,
        "map_motion",
        "Motion",
        m,
        &|c| map_color(c),
        &Key::Classes(labels),
    )?);
    // λ1, diverging about 0, scaled to the 98th percentile of |λ1|.
    let mut mags: Vec<f64> = m
        .cells
        .iter()
        .map(|c| c.lyapunov.0.abs())
        .filter(|v| v.is_finite())
        .collect();
    mags.sort_by(f64::total_cmp);
    let lmax = mags
        .get((mags.len() as f64 * 0.98) as usize)
        .or(mags.last())
        .copied()
        .unwrap_or(1.0)
        .max(1e-9);
    let lyap = |c: &MapCell| {
        if c.lyapunov.0.is_finite() {
            diverging(c.lyapunov.0 / lmax)
        } else {
            GREY
        }
    };
    let bar = Key::Bar {
        title: "λ1 (1/s)".into(),
        range: (-1.0, 1.0),
        color: &|t| diverging(t),
        ticks: [-1.0, -0.5, 0.0, 0.5, 1.0]
            .iter()
            .map(|t| (*t, units::significant(t * lmax, 3)))
            .collect(),
    };
    files.extend(write_heatmap(
        dir,
        "map_lyapunov",
        "Largest Lyapunov exponent",
        m,
        &lyap,
        &bar,
    )?);
    // x_p extent: on a log scale where it spans more than two decades.
    let extents: Vec<f64> = m
        .cells
        .iter()
        .map(|c| c.xp_extent)
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let amax = extents.iter().copied().fold(0.0, f64::max).max(1e-300);
    let amin = extents.iter().copied().fold(amax, f64::min);
    let log = amax / amin > 100.0;
    let t_of = |a: f64| {
        if log {
            (a.max(amin) / amin).log10() / (amax / amin).log10()
        } else {
            a / amax
        }
    };
    let amp = |c: &MapCell| {
        if c.xp_extent.is_finite() {
            sequential(t_of(c.xp_extent))
        } else {
            GREY
        }
    };
    let bar = Key::Bar {
        title: format!("extent (μm){}", if log { ", log scale" } else { "" }),
        range: (0.0, 1.0),
        color: &|t| sequential(t),
        ticks: [0.0, 0.25, 0.5, 0.75, 1.0]
            .iter()
            .map(|t| {
                let a = if log {
                    amin * (amax / amin).powf(*t)
                } else {
                    t * amax
                };
                (*t, units::significant(a * 1e6, 3))
            })
            .collect(),
    };
    files.extend(write_heatmap(
        dir,
        "map_amplitude",
        "Extent of the x_p Poincaré set",
        m,
        &amp,
        &bar,
    )?);
    // Bearing loads: the peak ball load (fatigue) and the time without contact (rattle).
    let qmax = m
        .cells
        .iter()
        .map(|c| c.peak_ball_n)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-300);
    let load = |c: &MapCell| {
        if c.peak_ball_n.is_finite() {
            sequential(c.peak_ball_n / qmax)
        } else {
            GREY
        }
    };
    let (unit, f) = if qmax >= 1e4 {
        ("kN", 1e-3)
    } else {
        ("N", 1.0)
    };
    let bar = Key::Bar {
        title: format!("peak ball load ({unit})"),
        range: (0.0, 1.0),
        color: &|t| sequential(t),
        ticks: [0.0, 0.25, 0.5, 0.75, 1.0]
            .iter()
            .map(|t| (*t, units::significant(t * qmax * f, 3)))
            .collect(),
    };
    files.extend(write_heatmap(
        dir,
        "map_load",
        "Peak ball load (larger bearing)",
        m,
        &load,
        &bar,
    )?);
    let loss = |c: &MapCell| {
        if c.contact_loss.is_finite() {
            sequential(c.contact_loss)
        } else {
            GREY
        }
    };
    let bar = Key::Bar {
        title: "time with no ball loaded (%)".into(),
        range: (0.0, 1.0),
        color: &|t| sequential(t),
        ticks: [0.0, 0.25, 0.5, 0.75, 1.0]
            .iter()
            .map(|t| (*t, units::number(t * 100.0)))
            .collect(),
    };
    files.extend(write_heatmap(
        dir,
        "map_contact_loss",
        "Time with no ball loaded (larger bearing)",
        m,
        &loss,
        &bar,
    )?);
    Ok(files)
}

/// Rectangles of one colour: runs of equal colour along a row merge.
fn runs(m: &RegimeMap, color: &dyn Fn(&MapCell) -> RGBColor) -> Vec<Rectangle<(f64, f64)>> {
    let (nx, ny) = (m.nx(), m.ny());
    let mut out = Vec::new();
    for j in 0..ny {
        let mut i = 0;
        while i < nx {
            let c = color(&m.cells[j * nx + i]);
            let start = i;
            while i < nx && color(&m.cells[j * nx + i]) == c {
                i += 1;
            }
            out.push(Rectangle::new(
                [
                    (start as f64 - 0.5, j as f64 - 0.5),
                    (i as f64 - 0.5, j as f64 + 0.5),
                ],
                c.filled(),
            ));
        }
    }
    out
}

/// Tick text of grid coordinate `v` on `axis`: the value of the nearest cell (cell i spans
/// [i − ½, i + ½], so integer ticks sit on cell centres; others are blank).
fn tick(axis: &MapAxis, v: f64) -> String {
    // Ticks between cell centres would repeat a neighbour's value: leave them blank.
    if (v - v.round()).abs() > 1e-6 {
        return String::new();
    }
    let i = (v.round().max(0.0) as usize).min(axis.values.len() - 1);
    units::number(axis.values[i] * axis.factor)
}

/// Width of the key beside a map, pixels: the key never covers a cell.
const KEY_WIDTH: u32 = 300;

/// The key beside a map: the classes present, or a continuous colour bar.
enum Key<'a> {
    Classes(Vec<(String, RGBColor)>),
    /// The bar runs over `range` of the colour scale's argument, `ticks` at some of them.
    Bar {
        title: String,
        range: (f64, f64),
        color: &'a dyn Fn(f64) -> RGBColor,
        ticks: Vec<(f64, String)>,
    },
}

/// Height of a colour bar and the steps it is drawn in, pixels.
const BAR_HEIGHT: i32 = 500;
const BAR_STEPS: i32 = 100;

fn write_heatmap(
    dir: &Path,
    stem: &str,
    what: &str,
    m: &RegimeMap,
    color: &dyn Fn(&MapCell) -> RGBColor,
    legend: &Key,
) -> Result<Vec<PathBuf>> {
    let err = |e: &dyn std::fmt::Debug| Error::Plot(format!("{e:?}"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100 + KEY_WIDTH, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (plot, key) = root.split_horizontally(1100);
        let mut chart = ChartBuilder::on(&plot)
            .caption(
                format!("{what} over {} × {}", m.x.title, m.y.title),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..m.nx() as f64 - 0.5, -0.5..m.ny() as f64 - 0.5)
            .map_err(|e| err(&e))?;
        let (fx, fy) = (|v: &f64| tick(&m.x, *v), |v: &f64| tick(&m.y, *v));
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(m.x.title.as_str())
            .y_desc(m.y.title.as_str())
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .draw()
            .map_err(|e| err(&e))?;
        chart.draw_series(runs(m, color)).map_err(|e| err(&e))?;
        match legend {
            Key::Classes(classes) => {
                for (k, (label, c)) in classes.iter().enumerate() {
                    let y = 50 + 24 * k as i32;
                    key.draw(&Rectangle::new([(8, y - 7), (22, y + 7)], c.filled()))
                        .map_err(|e| err(&e))?;
                    key.draw(&Text::new(label.clone(), (30, y - 7), ("sans-serif", 14)))
                        .map_err(|e| err(&e))?;
                }
            }
            Key::Bar {
                title,
                range: (lo, hi),
                color,
                ticks,
            } => {
                let top = 70;
                key.draw(&Text::new(title.clone(), (8, top - 35), ("sans-serif", 15)))
                    .map_err(|e| err(&e))?;
                // Top is the range's high end.
                let y_of = |t: f64| top + ((hi - t) / (hi - lo) * BAR_HEIGHT as f64) as i32;
                let step = BAR_HEIGHT / BAR_STEPS;
                for k in 0..BAR_STEPS {
                    let t = hi - (k as f64 + 0.5) / BAR_STEPS as f64 * (hi - lo);
                    let y = top + k * step;
                    key.draw(&Rectangle::new([(8, y), (38, y + step)], color(t).filled()))
                        .map_err(|e| err(&e))?;
                }
                key.draw(&Rectangle::new(
                    [(8, top), (38, top + BAR_HEIGHT)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
                for (t, label) in ticks {
                    let y = y_of(*t);
                    key.draw(&PathElement::new([(38, y), (44, y)], BLACK.stroke_width(1)))
                        .map_err(|e| err(&e))?;
                    key.draw(&Text::new(label.clone(), (48, y - 7), ("sans-serif", 14)))
                        .map_err(|e| err(&e))?;
                }
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    let png = svg_to_png(&svg)?;
    Ok(vec![
        write_bytes(dir, &format!("{stem}.svg"), svg.as_bytes())?,
        write_bytes(dir, &format!("{stem}.png"), &png)?,
    ])
}
