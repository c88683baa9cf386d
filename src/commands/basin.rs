//! `gpusweep basin`: a grid of initial conditions over two state coordinates at one speed,
//! integrated as one ensemble, each point labelled by the attractor it reaches; a map with a
//! legend, the label grid, and how fractal the boundary is.

use super::progress::Progress;
use super::spec::SweepSpec;
use crate::analysis::attractors::{boundary_fraction, uncertainty_exponent};
use crate::analysis::coexistence::{AttractorRow, attractor_rows, grouper};
use crate::analysis::summary::{AnalysisSettings, Summary, lyapunov_chunk, lyapunov_inputs, scaled, summarize_chunk};
use crate::engine::backend::{BackendInfo, Engine};
use crate::engine::select::select_engine;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Axis, Instance};
use crate::model::config::Config;
use crate::model::equations::{STATE_COLUMNS, State};
use crate::report::figures::{basin_svg, write_basin_map};
use crate::report::{atomic, csv};
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct BasinSpec {
    /// The sweep settings with a single speed; `ics` holds the base state only.
    pub sweep: SweepSpec,
    pub x: Axis,
    pub y: Axis,
}

impl BasinSpec {
    /// The basin of `sweep`'s single speed over the grid `x` × `y`.
    pub fn new(sweep: SweepSpec, x: Axis, y: Axis) -> Result<BasinSpec> {
        let omega = sweep.speeds.lo;
        if !(omega.is_finite() && omega > 0.0) {
            return Err(Error::arg("--speed", format!("must be a positive speed in rad/s, got {omega}")));
        }
        if x.coord == y.coord {
            return Err(Error::arg("--y", "must name a different coordinate than --x"));
        }
        Ok(BasinSpec { sweep, x, y })
    }

    /// Grid point `k` (row-major, x fastest) as an instance.
    fn instance(&self, cfg: &Config, k: usize) -> Instance {
        let mut s: State<f64> = self.sweep.ics[0];
        s[self.x.coord] = self.x.value(k % self.x.n);
        s[self.y.coord] = self.y.value(k / self.x.n);
        Instance::new(cfg, self.sweep.speeds.lo, k as u32, s)
    }
}

/// What a basin run found, written as basin.json.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BasinRecord {
    pub omega_rad_s: f64,
    pub x: String,
    pub y: String,
    pub nx: usize,
    pub ny: usize,
    pub backend: BackendInfo,
    pub attractors: Vec<AttractorRow>,
    /// Fraction of grid points with a differently labelled neighbour at spacings 1, 2, 4, 8.
    pub boundary_fractions: Vec<(usize, f64)>,
    /// Uncertainty exponent α (f ∝ ε^α); the boundary's dimension is 2 − α.
    pub uncertainty_exponent: Option<f64>,
    pub wall_time_s: f64,
    pub config: Config,
    #[serde(skip)]
    pub labels: Vec<usize>,
}

/// Integrates and analyses the grid chunk by chunk; returns the summary rows and every grid
/// point's attractor label with the attractors.
fn label_grid(cfg: &Config, spec: &BasinSpec, engine: &mut dyn Engine) -> Result<(Vec<Summary>, Vec<usize>, Vec<AttractorRow>)> {
    let sw = &spec.sweep;
    let total = spec.x.n * spec.y.n;
    let set = AnalysisSettings { max_revs: sw.lyapunov_max_revs, ..AnalysisSettings::for_precision(engine.precision(), sw.lyapunov_revs.unwrap_or(100)) };
    let progress = Arc::new(AtomicU64::new(0));
    let per = sw.engine.sched.total_revs().max(1) + 2 * set.lyapunov_revs as u64;
    let bar = Progress::start(total as u64 * per, sw.quiet, progress.clone());
    let mut g = grouper();
    let mut rows: Vec<Summary> = Vec::with_capacity(total);
    // Device-sized chunks, results on the host one batch at a time (see commands::pass).
    let (chunk, batch) = (engine.chunk_size().max(1), engine.batch_size().max(1));
    let next = sw.engine.sched.total_revs();
    for k0 in (0..total).step_by(chunk) {
        let insts: Vec<Instance> = (k0..(k0 + chunk).min(total)).map(|k| spec.instance(cfg, k)).collect();
        let mut pending = engine.integrate(&insts, &progress)?;
        let batches: Vec<Range<usize>> = (0..insts.len()).step_by(batch).map(|a| a..(a + batch).min(insts.len())).collect();
        let mut inputs = Vec::with_capacity(insts.len());
        for r in &batches {
            inputs.extend(lyapunov_inputs(&insts[r.clone()], &pending.take(r.clone())?, &set));
        }
        let (lyap, more) = lyapunov_chunk(engine, &insts, &inputs, next, &set, &progress)?;
        for r in batches {
            let results = pending.take(r.clone())?;
            let batch_rows = summarize_chunk(&insts[r.clone()], &results, &lyap[r.clone()], &more[r.clone()], &set);
            for ((inst, res), row) in insts[r].iter().zip(&results).zip(&batch_rows) {
                g.add(&scaled(inst, &res.samples), row.motion);
            }
            rows.extend(batch_rows);
        }
    }
    bar.finish();
    let (labels, atts) = g.finish();
    let attractors = attractor_rows(&rows, &atts, total);
    Ok((rows, labels, attractors))
}

/// Runs the grid and writes basin.csv, basin_attractors.csv, basin.{svg,png} and basin.json.
pub fn run_basin(cfg: &Config, spec: &BasinSpec) -> Result<BasinRecord> {
    let sw = &spec.sweep;
    sw.validate()?;
    let mut engine = select_engine(&sw.engine)?;
    let info = engine.info();
    let estimate = super::estimate::estimate_basin(sw, engine.as_ref(), (spec.x.n * spec.y.n) as u64);
    if !sw.quiet {
        eprintln!("{}", estimate.line());
        eprintln!("gpusweep: backend {} ({})", info.adapter.clone().unwrap_or_else(|| "cpu".into()), info.reason);
    }
    estimate.check(&sw.out)?;
    atomic::prepare_dir(&sw.out, sw.force)?;
    let started = Instant::now();
    let (omega, (nx, ny)) = (sw.speeds.lo, (spec.x.n, spec.y.n));
    let (_, labels, attractors) = label_grid(cfg, spec, engine.as_mut())?;
    let unc = uncertainty_exponent(&labels, nx, ny);
    let fractions = match &unc {
        Some((_, pts)) => pts.clone(),
        None => vec![(1, boundary_fraction(&labels, nx, ny, 1))],
    };
    let value = |k: usize| (spec.x.value(k % nx), spec.y.value(k / nx));
    let mut files = vec![csv::write_basin_grid(&sw.out, (spec.x.coord, spec.y.coord), &labels, nx, value)?];
    files.push(csv::write_basin_attractors(&sw.out, &attractors)?);
    let svg = basin_svg(&labels, &attractors, &spec.x, &spec.y, omega, unc.as_ref().map(|u| u.0))?;
    files.extend(write_basin_map(&sw.out, &svg)?);
    let record = BasinRecord {
        omega_rad_s: omega,
        x: STATE_COLUMNS[spec.x.coord].into(),
        y: STATE_COLUMNS[spec.y.coord].into(),
        nx,
        ny,
        backend: info,
        attractors,
        boundary_fractions: fractions,
        uncertainty_exponent: unc.map(|u| u.0),
        wall_time_s: started.elapsed().as_secs_f64(),
        config: cfg.clone(),
        labels,
    };
    atomic::write_json(&sw.out, "basin.json", &record)?;
    if !sw.quiet {
        for f in &files {
            eprintln!("  wrote {}", f.display());
        }
    }
    let stray = record.attractors.iter().filter(|a| a.share < 0.01).count();
    if stray > 2 {
        // Many tiny groups are almost always trajectories still in their transient.
        eprintln!("gpusweep: warning: {stray} attractors hold under 1 % of the grid each; they are probably unconverged transients: raise --transient-revs");
    }
    Ok(record)
}
