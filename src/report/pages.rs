//! The pages a person reads: regimes.md (the regime table beside the paper's findings),
//! continuation.md, and index.html, which shows the plots and tables and links every data file.

use super::atomic::write_bytes;
use super::table::{coexisting_table, html_escape, paper_table, regime_table, transition_table};
use crate::analysis::coexistence::AttractorRow;
use crate::analysis::continuation::ChainJump;
use crate::analysis::regimes::{Regime, Transition};
use crate::error::Result;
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
    pub regimes: &'a [Regime],
    pub transitions: &'a [Transition],
    pub attractors: &'a [AttractorRow],
    /// Basin maps made with the sweep: (speed, sub-folder).
    pub basins: &'a [(f64, String)],
    /// The files beside the page: plots are shown when present, data files linked.
    pub files: &'a [PathBuf],
}

const HEAD: &str = concat!(
    "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">",
    "<title>gpusweep report</title>\n",
    "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}",
    "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}",
    "img{max-width:100%}</style></head><body>\n<h1>gpusweep report</h1>\n",
);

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
    h += &format!("<p>{}</p>\n", html_escape(r.context));
    for (stem, title) in [
        ("bifurcation", "Bifurcation diagram"),
        ("waterfall", "Waterfall"),
        ("double_sections", "Double sections, one speed per regime"),
    ] {
        if names.iter().any(|n| n == &format!("{stem}.png")) {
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

/// index.html of a regime map: the maps and the data files.
pub fn write_map_report(dir: &Path, context: &str, files: &[PathBuf]) -> Result<PathBuf> {
    let names: Vec<String> = files
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect();
    let mut h = String::from(HEAD).replace("gpusweep report</h1>", "gpusweep regime map</h1>");
    h += &format!("<p>{}</p>\n", html_escape(context));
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
