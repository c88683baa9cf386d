//! The pages a person reads: regimes.md (the regime table beside the paper's findings),
//! continuation.md, and index.html, which shows the plots and tables and links every data file.

use super::atomic::write_bytes;
use super::figures::{DiagramPoint, one_per_pixel, piece_color};
use super::maps::{MapAxis, MapCell, RegimeMap, map_label};
use super::palette::{class_color, sort_classes};
use super::table::{coexisting_table, html_escape, paper_table, regime_table, transition_table};
use super::units;
use crate::analysis::coexistence::AttractorRow;
use crate::analysis::continuation::ChainJump;
use crate::analysis::regimes::{Point, Regime, Transition};
use crate::error::Result;
use crate::model::config::Config;
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

/// regimes.md: the run's description, the regime and bifurcation tables and the paper's findings.
pub fn write_regimes_md(
    dir: &Path,
    context: &str,
    regimes: &[Regime],
    transitions: &[Transition],
    double_sections: bool,
) -> Result<PathBuf> {
    let mut md = String::from("# Regimes of x_p over speed\n\n");
    md += context;
    md += "\n\n";
    md += &regime_table(regimes, "extent of the x_p Poincaré set (μm)").markdown();
    md += "\n![Bifurcation diagram of x_p](bifurcation.png)\n\n![Waterfall of x_p \
        spectra](waterfall.png)\n";
    if double_sections {
        md += "\n![Double sections, one speed per regime](double_sections.png)\n";
    }
    md += "\n## Bifurcations (located between neighbouring grid speeds)\n\n";
    md += &transition_table(transitions).markdown();
    md += "\n## What the paper reports (section 3, e = 0.03 mm)\n\n";
    md += &paper_table().markdown();
    write_bytes(dir, "regimes.md", md.as_bytes())
}

/// continuation.md: the jumps of every chain, and the overlay plot.
pub fn write_continuation_md(dir: &Path, jumps: &[ChainJump]) -> Result<PathBuf> {
    let mut md = String::from(
        "# Continuation\n\nEach speed starts from the previous speed's final state (forcing phase \
            0 at a whole revolution, cage phase carried).\n\n| direction | chain | jump between \
            (rad/s) | x_p peak-to-peak before → after (μm) |\n|---|---|---|---|\n",
    );
    for c in jumps {
        let j = &c.jump;
        md += &format!(
            "| {} | {} | {}–{} | {:.3} → {:.3} |\n",
            c.direction,
            c.chain,
            j.from_param,
            j.to_param,
            j.from_amplitude * 1e6,
            j.to_amplitude * 1e6
        );
    }
    if jumps.is_empty() {
        md += "| – | – | no jump | – |\n";
    }
    md += "\n![up and down sweeps](continuation.png)\n";
    write_bytes(dir, "continuation.md", md.as_bytes())
}

/// What index.html shows.
pub struct Report<'a> {
    /// The run description at the head of the page.
    pub context: &'a str,
    /// The command line, as a shell reads it.
    pub command: &'a str,
    /// How the configuration differs from the embedded preset (`config_differences`).
    pub config: &'a [String],
    pub regimes: &'a [Regime],
    pub transitions: &'a [Transition],
    pub attractors: &'a [AttractorRow],
    /// Basin maps made with the sweep: (speed, sub-folder).
    pub basins: &'a [(f64, String)],
    /// The files beside the page: plots are shown when present, data files linked.
    pub files: &'a [PathBuf],
    /// The diagram's points (ω rad/s, coordinate μm, class) and its coordinate's name, for the
    /// interactive diagram (none: the static picture only).
    pub diagram: &'a [DiagramPoint],
    pub diagram_coord: &'a str,
    /// Each speed's class, λ1 and extent (IC 0, cell 0), for the diagram's hover.
    pub speeds: &'a [Point],
}

/// The interactive diagram's script (report/web/diagram.js, on the shared zoomable view of
/// web/view.js), inlined so the page stands alone.
const DIAGRAM_JS: &str = concat!(include_str!("web/view.js"), include_str!("web/diagram.js"));

/// Most points the interactive diagram carries: about 5 MB of JSON, which a browser parses and
/// draws in well under a second.
const MAX_INTERACTIVE: usize = 200_000;

/// The diagram's points for the page: one per cell of a 2200 × 1200 grid (twice the canvas's
/// resolution), then every n-th of them if that leaves more than MAX_INTERACTIVE.
fn interactive_points(diagram: &[DiagramPoint]) -> Vec<&DiagramPoint> {
    let binned = one_per_pixel(diagram, (2200.0, 1200.0));
    let every = binned.len().div_ceil(MAX_INTERACTIVE).max(1);
    binned.into_iter().step_by(every).collect()
}

/// The interactive bifurcation diagram: a canvas, its data as JSON and the script.
fn interactive_diagram(r: &Report) -> String {
    let points = interactive_points(r.diagram);
    let mut labels: Vec<&str> = points.iter().map(|p| p.label.as_str()).collect();
    labels.sort();
    labels.dedup();
    sort_classes(&mut labels, |l| l);
    let classes: Vec<serde_json::Value> = labels
        .iter()
        .map(|l| {
            let hex = |c: RGBColor| format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2);
            let c = class_color(l);
            serde_json::json!({"label": l, "color": hex(c), "dark": hex(piece_color(c, 1))})
        })
        .collect();
    let round = |v: f64, d: i32| {
        let f = 10f64.powi(d);
        (v * f).round() / f
    };
    let pts: Vec<serde_json::Value> = points
        .iter()
        .map(|p| {
            let k = labels.iter().position(|l| *l == p.label).expect("listed");
            serde_json::json!([p.omega, round(p.value, 4), k, p.piece, p.of])
        })
        .collect();
    let speeds: Vec<serde_json::Value> = r
        .speeds
        .iter()
        .map(|s| {
            let l = s.lyapunov.is_finite().then_some(round(s.lyapunov, 3));
            serde_json::json!([
                s.omega,
                s.motion.label(),
                s.motion.period(),
                l,
                round(s.xp_extent * 1e6, 6)
            ])
        })
        .collect();
    let data = serde_json::json!({
        "x_label": "ω (rad/s)",
        "y_label": format!("{} (μm)", r.diagram_coord),
        "classes": classes,
        "points": pts,
        "speeds": speeds,
    });
    let legend: String = labels
        .iter()
        .map(|l| {
            let c = class_color(l);
            format!(
                "<span style=\"color:#{:02x}{:02x}{:02x}\">&#9632;</span> {} ",
                c.0,
                c.1,
                c.2,
                html_escape(l)
            )
        })
        .collect();
    format!(
        "<h2>Bifurcation diagram</h2>\n<p>{legend}</p>\n<canvas id=\"diagram\" width=\"1100\" \
            height=\"600\" style=\"max-width:100%;border:1px solid #ddd\"></canvas>\n<p \
            id=\"diagram-tip\" style=\"min-height:1.5em;font-family:monospace\"></p>\n<p>Wheel: \
            zoom; drag: pan; double click: the whole diagram; hover a point for its speed, class, k, \
            λ1 and set extent, and which of a set's pieces it lies on (the pieces alternate light and \
            dark). It draws one sample per cell of a 2200 × 1200 grid, at most \
            200 000; every sample is in poincare.csv (or .parquet). Static: <a href=\"bifurcation.svg\">SVG</a>, <a \
            href=\"bifurcation.png\">PNG</a>.</p>\n<script id=\"diagram-data\" \
            type=\"application/json\">{}</script>\n<script>{DIAGRAM_JS}</script>\n",
        data.to_string().replace("</", "<\\/")
    )
}

const HEAD: &str = concat!(
    "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">",
    "<title>gpusweep report</title>\n",
    "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}",
    "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}",
    "img{max-width:100%}</style></head><body>\n<h1>gpusweep report</h1>\n",
);

/// How `cfg` differs from the embedded preset, one phrase per value ("radial clearance γ =
/// 10 μm (preset 5 μm)"), in display units (report::units).
pub fn config_differences(cfg: &Config) -> Vec<String> {
    let (a, b) = (
        serde_json::to_value(cfg).expect("a config serialises"),
        serde_json::to_value(Config::preset()).expect("the preset serialises"),
    );
    let mut out = Vec::new();
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
        return out;
    };
    for (section, fields) in a {
        let (Some(fields), Some(preset)) = (
            fields.as_object(),
            b.get(section).and_then(|v| v.as_object()),
        ) else {
            continue;
        };
        for (name, v) in fields {
            let p = preset.get(name);
            if p == Some(v) {
                continue;
            }
            let path = format!("{section}.{name}");
            let (v, p) = (v.as_f64(), p.and_then(|p| p.as_f64()));
            out.push(match (units::display(&path), v, p) {
                (Some(d), Some(v), Some(p)) => {
                    format!("{} = {} (preset {})", d.name, d.value(v), d.value(p))
                }
                _ => format!("{path} = {v:?} (preset {p:?})"),
            });
        }
    }
    out
}

/// The configuration as one sentence: the preset's name, or what differs from it.
pub fn config_sentence(differences: &[String]) -> String {
    if differences.is_empty() {
        "the embedded preset (configs/jis6306.toml), unchanged.".into()
    } else {
        format!(
            "the embedded preset (configs/jis6306.toml) with {}.",
            differences.join(", ")
        )
    }
}

/// index.html: self-contained apart from the files it names, which sit beside it.
pub fn write_report(dir: &Path, r: &Report) -> Result<PathBuf> {
    let names: Vec<String> = r
        .files
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect();
    let mut h = String::from(HEAD);
    h += &format!("<script>{SELFTEST_JS}</script>\n");
    h += &format!("<p>{}</p>\n", html_escape(r.context));
    h += &format!(
        "<p>Command: <code>{}</code></p>\n<p>Configuration: {}</p>\n",
        html_escape(r.command),
        html_escape(&config_sentence(r.config))
    );
    if !r.diagram.is_empty() {
        h += &interactive_diagram(r);
    }
    for (stem, title) in [
        ("bifurcation", "Bifurcation diagram"),
        ("waterfall", "Waterfall"),
        ("double_sections", "Double sections, one speed per regime"),
    ] {
        // The interactive diagram replaces the static one (which it links).
        let interactive = stem == "bifurcation" && !r.diagram.is_empty();
        if !interactive && names.iter().any(|n| n == &format!("{stem}.png")) {
            h += &format!(
                "<h2>{title}</h2>\n<p><a href=\"{stem}.svg\"><img src=\"{stem}.png\" \
                    alt=\"{title}\"></a></p>\n"
            );
        }
    }
    h += "<h2>Regimes</h2>\n";
    h += &regime_table(r.regimes, "x_p set extent (μm)").html();
    h += "<h2>Bifurcations</h2>\n";
    h += &transition_table(r.transitions).html();
    h += "<h2>What the paper reports (section 3, e = 0.03 mm)</h2>\n";
    h += &paper_table().html();
    let coexisting = coexisting_table(r.attractors);
    if !coexisting.rows.is_empty() {
        h += "<h2>Coexisting attractors</h2>\n";
        h += &coexisting.html();
    }
    for (w, folder) in r.basins {
        h += &format!(
            "<h2>Basins at {w} rad/s</h2>\n<p><a href=\"{folder}/basin.svg\"><img \
                src=\"{folder}/basin.png\" alt=\"basins at {w} rad/s\"></a> <a \
                href=\"{folder}/basin.csv\">label grid</a>, <a \
                href=\"{folder}/basin_attractors.csv\">attractors</a></p>\n"
        );
    }
    h += "<h2>Data</h2>\n<ul>\n";
    for n in names
        .iter()
        .filter(|n| n.ends_with(".csv") || n.ends_with(".md") || n.ends_with(".json"))
    {
        h += &format!("<li><a href=\"{n}\">{n}</a></li>\n");
    }
    h += "</ul>\n</body></html>\n";
    write_bytes(dir, "index.html", h.as_bytes())
}

/// The page's self-test (report/web/selftest.js), first in the body so that it sees every
/// later script's errors.
const SELFTEST_JS: &str = include_str!("web/selftest.js");

/// The interactive motion map's script (report/web/map.js, on web/view.js).
const MAP_JS: &str = concat!(include_str!("web/view.js"), include_str!("web/map.js"));

/// What a map's hover shows of one cell: speed and parameters in display units, class, k,
/// λ1, amplitude and peak ball load.
fn cell_text(m: &RegimeMap, c: &MapCell) -> String {
    let mut parts = vec![format!("ω = {} rad/s", units::number(c.omega))];
    for (name, v) in m.param_columns.iter().zip(&c.params) {
        let path = crate::model::config::PARAMS
            .iter()
            .find(|p| p.2 == *name)
            .map(|p| format!("{}.{}", p.1, p.0));
        parts.push(match path.as_deref().and_then(units::display) {
            Some(d) => format!("{} = {}", d.name, d.value(*v)),
            None => format!("{name} = {v:e}"),
        });
    }
    let k = c.motion.period();
    parts.push(if k > 0 {
        format!("{} (k = {k})", map_label(c))
    } else {
        map_label(c)
    });
    parts.push(if c.lyapunov.0.is_finite() {
        format!("λ1 = {:.1} ± {:.1} 1/s", c.lyapunov.0, c.lyapunov.1)
    } else {
        "λ1 n/a".into()
    });
    parts.push(format!(
        "x_p set extent {} μm",
        units::significant(c.xp_extent * 1e6, 4)
    ));
    if c.peak_ball_n.is_finite() {
        parts.push(format!(
            "peak ball load {} N",
            units::significant(c.peak_ball_n, 4)
        ));
    }
    parts.join(" · ")
}

/// The interactive motion map: a canvas, its cells as JSON and the script.
fn interactive_map(m: &RegimeMap) -> String {
    let ticks = |a: &MapAxis| -> Vec<String> {
        a.values
            .iter()
            .map(|v| units::number(v * a.factor))
            .collect()
    };
    let cells: Vec<serde_json::Value> = m
        .cells
        .iter()
        .map(|c| {
            let col = class_color(&map_label(c));
            serde_json::json!([
                format!("#{:02x}{:02x}{:02x}", col.0, col.1, col.2),
                cell_text(m, c)
            ])
        })
        .collect();
    let data = serde_json::json!({
        "nx": m.x.values.len(),
        "ny": m.y.values.len(),
        "x_title": m.x.title,
        "y_title": m.y.title,
        "x_ticks": ticks(&m.x),
        "y_ticks": ticks(&m.y),
        "cells": cells,
    });
    format!(
        "<h2>Motion (interactive)</h2>\n<canvas id=\"map\" width=\"1100\" height=\"700\" \
            style=\"max-width:100%;border:1px solid #ddd\"></canvas>\n<p id=\"map-tip\" \
            style=\"min-height:1.5em;font-family:monospace\"></p>\n<p>Wheel: zoom; drag: pan; \
            double click: the whole map; hover a cell for its values. The classes' key: \
            map_motion.png below.</p>\n<script id=\"map-data\" \
            type=\"application/json\">{}</script>\n<script>{MAP_JS}</script>\n",
        data.to_string().replace("</", "<\\/")
    )
}

/// index.html of a regime map: how it was made, the interactive motion map, the maps and the
/// data files.
pub fn write_map_report(
    dir: &Path,
    context: &str,
    command: &str,
    config: &[String],
    m: &RegimeMap,
    files: &[PathBuf],
) -> Result<PathBuf> {
    let names: Vec<String> = files
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect();
    let mut h = String::from(HEAD).replace("gpusweep report</h1>", "gpusweep regime map</h1>");
    h += &format!("<script>{SELFTEST_JS}</script>\n");
    h += &format!("<p>{}</p>\n", html_escape(context));
    h += &format!(
        "<p>Command: <code>{}</code></p>\n<p>Configuration: {}</p>\n",
        html_escape(command),
        html_escape(&config_sentence(config))
    );
    h += &interactive_map(m);
    for (stem, title) in [
        ("map_motion", "Motion"),
        ("map_lyapunov", "Largest Lyapunov exponent"),
        ("map_amplitude", "Amplitude (x_p set extent)"),
        ("map_load", "Peak ball load"),
        ("map_contact_loss", "Contact loss"),
    ] {
        if names.iter().any(|n| n == &format!("{stem}.png")) {
            h += &format!(
                "<h2>{title}</h2>\n<p><a href=\"{stem}.svg\"><img src=\"{stem}.png\" \
                    alt=\"{title}\"></a></p>\n"
            );
        }
    }
    h += "<h2>Data</h2>\n<ul>\n";
    for n in names
        .iter()
        .filter(|n| n.ends_with(".csv") || n.ends_with(".json"))
    {
        h += &format!("<li><a href=\"{n}\">{n}</a></li>\n");
    }
    h += "</ul>\n</body></html>\n";
    write_bytes(dir, "index.html", h.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interactive_diagram_stays_within_its_point_budget() {
        // 600 × 1000 points in distinct grid cells: thinned to at most MAX_INTERACTIVE, evenly.
        let pts: Vec<DiagramPoint> = (0..600)
            .flat_map(|i| (0..1000).map(move |j| DiagramPoint::new(i as f64, j as f64, "chaotic")))
            .collect();
        let shown = interactive_points(&pts);
        assert!(
            shown.len() <= MAX_INTERACTIVE && shown.len() > MAX_INTERACTIVE / 2,
            "{}",
            shown.len()
        );
        let few = &pts[..1000];
        assert_eq!(
            interactive_points(few).len(),
            1000,
            "a small diagram is kept whole"
        );
    }

    #[test]
    fn the_configuration_is_told_as_its_differences_from_the_preset() {
        assert!(config_differences(&Config::preset()).is_empty());
        assert_eq!(
            config_sentence(&[]),
            "the embedded preset (configs/jis6306.toml), unchanged."
        );
        let cfg = Config::from_overrides(
            "test",
            "[bearing]\ngamma = 1e-5\n[rotor]\nc_b = 459.2\ne = 5e-5\n",
        )
        .unwrap();
        let d = config_differences(&cfg);
        let p = Config::preset();
        assert_eq!(
            d,
            [
                format!(
                    "radial clearance γ = 10 μm (preset {} μm)",
                    units::number(p.bearing.gamma * 1e6)
                ),
                format!(
                    "bearing damping c_b = 459.2 N·s/m (preset {} N·s/m)",
                    units::number(p.rotor.c_b)
                ),
                format!(
                    "mass eccentricity e = 0.05 mm (preset {} mm)",
                    units::number(p.rotor.e * 1e3)
                ),
            ]
        );
    }
}
