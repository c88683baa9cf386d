//! Coexisting attractors: the instances of one speed grouped by the attractor they reach, as
//! labelled summary rows and one row per attractor (attractors.csv, basin_attractors.csv).

use super::attractors::{Attractor, GroupTol, Grouper};
use super::summary::{Summary, scaled};
use crate::integrate::ensemble::{Instance, InstanceResult};

/// State components compared when grouping: the six displacements.
pub const COMPARED: usize = 6;

/// One attractor found at one speed among a set of initial conditions.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct AttractorRow {
    pub omega_rad_s: f64,
    /// Parameter cell (0 unless the ensemble varies model parameters).
    pub cell: u32,
    pub attractor: usize,
    pub motion: String,
    pub period: u32,
    pub x_p_mean_m: f64,
    pub x_p_extent_m: f64,
    /// λ1 of the first member, 1/s (NaN, null in JSON, when not computed).
    pub lyapunov_1_s: f64,
    /// Initial conditions (grid points of a basin) that reach it.
    pub ics: usize,
    /// `ics` over all initial conditions at this speed.
    pub share: f64,
}

/// The rows of grouped attractors `atts` whose members index `rows`, out of `total` ICs.
pub fn attractor_rows(rows: &[Summary], atts: &[Attractor], total: usize) -> Vec<AttractorRow> {
    atts.iter()
        .map(|a| {
            let first = &rows[a.members[0]];
            AttractorRow {
                omega_rad_s: first.omega,
                cell: first.cell,
                attractor: a.id,
                motion: a.motion.label(),
                period: a.motion.period(),
                x_p_mean_m: first.x_p().mean,
                x_p_extent_m: first.x_p().size(),
                lyapunov_1_s: first.lyapunov_per_second().0,
                ics: a.members.len(),
                share: a.members.len() as f64 / total as f64,
            }
        })
        .collect()
}

/// A grouper with the comparison every command uses.
pub fn grouper() -> Grouper {
    Grouper::new(COMPARED, GroupTol::default())
}

/// Groups the instances of each speed in `rows` (consecutive, speed-major, `n_ic` per speed)
/// into attractors, sets each row's label and returns the attractors.
pub fn identify_attractors(
    insts: &[Instance],
    results: &[InstanceResult],
    rows: &mut [Summary],
    n_ic: usize,
) -> Vec<AttractorRow> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < rows.len() {
        let end = (start + n_ic).min(rows.len());
        let mut g = grouper();
        for k in start..end {
            g.add(&scaled(&insts[k], &results[k].samples), rows[k].motion);
        }
        let (labels, atts) = g.finish();
        for (j, l) in labels.iter().enumerate() {
            rows[start + j].attractor = *l;
        }
        out.extend(attractor_rows(&rows[start..end], &atts, end - start));
        start = end;
    }
    out
}
