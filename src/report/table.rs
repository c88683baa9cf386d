//! One table model rendered two ways: a Markdown table for the .md reports and an HTML table for
//! index.html, from the same cells, so the two never disagree.

use crate::analysis::coexistence::AttractorRow;
use crate::analysis::regimes::{PAPER, Regime, Transition};

/// A header row and rows of cells, each cell plain text.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

pub fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `s` with its control characters (a newline, an escape sequence) written as Rust escapes: text
/// from a path, an argument or a driver reaches a page, a message or a terminal on one line and
/// inert.
pub fn visible(s: &str) -> String {
    s.chars()
        .map(|c| match c.is_control() {
            true => c.escape_debug().to_string(),
            false => c.to_string(),
        })
        .collect()
}

/// `s` as Markdown text that renders as itself: the characters that open emphasis, code, links,
/// HTML or a table cell are backslash-escaped, `&` is an entity, control characters are shown.
pub fn md_text(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in visible(s).chars() {
        match c {
            '&' => out += "&amp;",
            '\\' | '`' | '*' | '_' | '[' | ']' | '<' | '>' | '|' | '~' | '#' | '!' => {
                out.push('\\');
                out.push(c);
            }
            c => out.push(c),
        }
    }
    out
}

/// `s` as one Markdown code span: fenced by one backtick more than its longest run of them
/// (CommonMark), padded where it starts or ends with one, control characters shown.
pub fn md_code(s: &str) -> String {
    let s = visible(s);
    let longest = s.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest + 1);
    let pad = if s.starts_with('`') || s.ends_with('`') {
        " "
    } else {
        ""
    };
    format!("{fence}{pad}{s}{pad}{fence}")
}

impl Table {
    pub fn new(header: &[&str]) -> Table {
        Table {
            header: header.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn push(&mut self, row: Vec<String>) {
        debug_assert_eq!(row.len(), self.header.len());
        self.rows.push(row);
    }

    /// `| a | b |` rows under a `|---|---|` rule, each line ending in a newline.
    pub fn markdown(&self) -> String {
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| md_text(c)).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        let mut s = line(&self.header);
        s += &format!("|{}\n", "---|".repeat(self.header.len()));
        for r in &self.rows {
            s += &line(r);
        }
        s
    }

    /// A `<table>` with a header row; cells are escaped.
    pub fn html(&self) -> String {
        let line = |tag: &str, cells: &[String]| {
            let cells: String = cells
                .iter()
                .map(|c| format!("<{tag}>{}</{tag}>", html_escape(c)))
                .collect();
            format!("<tr>{cells}</tr>\n")
        };
        let mut s = format!("<table>{}", line("th", &self.header));
        for r in &self.rows {
            s += &line("td", r);
        }
        s + "</table>\n"
    }
}

/// The regime table: speed interval, class, grid points, x_p set extent, λ1 range.
pub fn regime_table(regimes: &[Regime], extent_header: &str) -> Table {
    let mut t = Table::new(&[
        "speeds (rad/s)",
        "motion",
        "k (pieces)",
        "grid points",
        extent_header,
        "λ1 (1/s)",
    ]);
    for r in regimes {
        t.push(vec![
            format!("{}–{}", r.start_rad_s, r.end_rad_s),
            r.motion.clone(),
            if r.period > 0 {
                r.period.to_string()
            } else {
                "–".to_string()
            },
            match r.unsettled {
                0 => r.speeds.to_string(),
                u => format!("{} ({u} unsettled)", r.speeds),
            },
            format!(
                "{:.4}–{:.4}",
                r.xp_extent_min_m * 1e6,
                r.xp_extent_max_m * 1e6
            ),
            format!("{:.1} to {:.1}", r.lyapunov_min_1_s, r.lyapunov_max_1_s),
        ]);
    }
    t
}

/// The bifurcations between neighbouring regimes.
pub fn transition_table(transitions: &[Transition]) -> Table {
    let mut t = Table::new(&["between (rad/s)", "from", "to", "kind"]);
    for tr in transitions {
        t.push(vec![
            format!("{}–{}", tr.below_rad_s, tr.above_rad_s),
            tr.from.clone(),
            tr.to.clone(),
            tr.kind.clone(),
        ]);
    }
    t
}

/// What the paper reports, for the side-by-side comparison.
pub fn paper_table() -> Table {
    let mut t = Table::new(&["speeds", "paper"]);
    for (w, d) in PAPER {
        t.push(vec![w.to_string(), d.to_string()]);
    }
    t
}

/// The attractors at speeds where more than one coexists.
pub fn coexisting_table(attractors: &[AttractorRow]) -> Table {
    let mut t = Table::new(&[
        "ω (rad/s)",
        "attractor",
        "motion",
        "x_p extent (μm)",
        "λ1 (1/s)",
        "share of ICs",
    ]);
    for a in attractors.iter().filter(|a| {
        attractors
            .iter()
            .filter(|b| b.omega_rad_s == a.omega_rad_s)
            .count()
            > 1
    }) {
        t.push(vec![
            a.omega_rad_s.to_string(),
            format!("A{}", a.attractor),
            a.motion.clone(),
            format!("{:.4}", a.x_p_extent_m * 1e6),
            format!("{:.2}", a.lyapunov_1_s),
            format!("{:.3}", a.share),
        ]);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_and_html_carry_the_same_cells() {
        let mut t = Table::new(&["a", "b<c"]);
        t.push(vec!["1".into(), "x & y".into()]);
        assert_eq!(
            t.markdown(),
            "| a | b\\<c |\n|---|---|\n| 1 | x &amp; y |\n"
        );
        assert_eq!(
            t.html(),
            "<table><tr><th>a</th><th>b&lt;c</th></tr>\n<tr><td>1</td><td>x &amp; \
                y</td></tr>\n</table>\n"
        );
    }
}
