//! `gpusweep map`: a regime map over speed × one parameter, or parameter × parameter at one
//! speed: one pass over the whole ensemble (no samples written), then map.csv, the motion,
//! Lyapunov, amplitude, bearing-load and contact-loss maps and an index.html.

use super::assemble::SweepOutcome;
use super::driver::run_pass;
use super::spec::SweepSpec;
use crate::engine::backend::Engine;
use crate::engine::select::select_engines;
use crate::error::{Error, Result};
use crate::integrate::loads::BearingLoad;
use crate::model::config::Config;
use crate::report::maps::{MapAxis, MapCell, RegimeMap, write_map_csv, write_map_plots};
use crate::report::pages::{config_differences, write_map_report};
use crate::report::units;
use std::collections::HashMap;
use std::path::PathBuf;

/// What `map` wrote.
pub struct MapOutcome {
    pub cells: usize,
    pub files: Vec<PathBuf>,
    pub wall_time_s: f64,
}

/// The two axes and, for grid point (i, j), the index of its (speed, parameter cell).
fn axes(spec: &SweepSpec) -> Result<(MapAxis, MapAxis)> {
    let param_axis = |k: usize| {
        let p = &spec.params[k];
        let shown = units::display(&p.path());
        MapAxis {
            title: shown.map_or(p.column().to_string(), |d| d.axis_title()),
            column: p.column(),
            values: p.values.clone(),
            factor: shown.map_or(1.0, |d| d.factor),
        }
    };
    match (spec.speeds.count, spec.params.len()) {
        (n, 1) if n > 1 => {
            let speeds = (0..n).map(|i| spec.speeds.speed(i)).collect();
            Ok((
                MapAxis {
                    title: "ω (rad/s)".into(),
                    column: "omega_rad_s",
                    values: speeds,
                    factor: 1.0,
                },
                param_axis(0),
            ))
        }
        (1, 2) => Ok((param_axis(0), param_axis(1))),
        _ => Err(Error::arg(
            "--param",
            "a map needs a speed grid and one --param, or a single speed (LO:LO:1) and two \
                --params",
        )),
    }
}

/// The map's cells from the pass: the first initial condition's row of each (speed, cell), and
/// the number of attractors among its ICs.
fn cells(spec: &SweepSpec, out: &SweepOutcome, nx: usize, ny: usize) -> Vec<MapCell> {
    let (n_ic, n_cells) = (spec.ics.len(), spec.cell_count() as usize);
    let mut attractors: HashMap<(u64, u32), usize> = HashMap::new();
    for a in &out.attractors {
        *attractors
            .entry((a.omega_rad_s.to_bits(), a.cell))
            .or_default() += 1;
    }
    let at = |speed: usize, cell: usize| {
        let r = &out.summaries[(speed * n_cells + cell) * n_ic];
        let larger = |f: fn(&BearingLoad) -> f64| {
            r.loads
                .map_or(f64::NAN, |l| f(&l.bearings[0]).max(f(&l.bearings[1])))
        };
        MapCell {
            omega: r.omega,
            params: spec.cells_values(cell),
            motion: r.motion,
            pieces: r.pieces,
            lyapunov: r.lyapunov_per_second(),
            xp_extent: r.x_p().size(),
            attractors: (n_ic > 1).then(|| {
                attractors
                    .get(&(r.omega.to_bits(), r.cell))
                    .copied()
                    .unwrap_or(0)
            }),
            peak_force_n: larger(|b| b.peak_force_n),
            peak_ball_n: larger(|b| b.peak_ball_n),
            contact_loss: larger(|b| b.contact_loss),
            transient_revs: r
                .settling
                .map_or(spec.engine.sched.transient_revs, |s| s.transient_revs),
            settled: r.settling.is_none_or(|s| s.settled()),
        }
    };
    let speed_map = spec.speeds.count > 1;
    (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| {
            if speed_map {
                at(i, j)
            } else {
                at(0, i * ny + j)
            }
        })
        .collect()
}

/// Runs the map and writes its files into `spec.out` (`spec.map` must be set).
pub fn run_map(cfg: &Config, spec: &SweepSpec, command: Vec<String>) -> Result<MapOutcome> {
    debug_assert!(spec.map);
    spec.validate()?;
    if spec.lyapunov_revs.is_none() || spec.continuation.is_some() {
        return Err(Error::arg(
            "map",
            "needs the analysis (no --no-analysis) and no --continuation",
        ));
    }
    axes(spec)?;
    spec.cells(cfg)?;
    let mut engines = select_engines(&spec.engine)?;
    let mut refs: Vec<&mut dyn Engine> = engines
        .iter_mut()
        .map(|e| e.as_mut() as &mut dyn Engine)
        .collect();
    let out = run_pass(cfg, spec, command, None, &mut refs)?;
    if out.shard_only {
        return Ok(MapOutcome {
            cells: 0,
            files: Vec::new(),
            wall_time_s: out.record.wall_time_s,
        });
    }
    finish_map(spec, &out)
}

/// The map's own files from a finished pass (a run's or a merge's): map.csv, the maps and
/// index.html.
pub fn finish_map(spec: &SweepSpec, out: &SweepOutcome) -> Result<MapOutcome> {
    let (x, y) = axes(spec)?;
    let (nx, ny) = (x.values.len(), y.values.len());
    let map = RegimeMap {
        cells: cells(spec, out, nx, ny),
        x,
        y,
        param_columns: spec.params.iter().map(|p| p.column()).collect(),
    };
    let mut files = out.files.clone();
    files.push(write_map_csv(&spec.out, &map, out.record.format)?);
    files.extend(write_map_plots(&spec.out, &map)?);
    let context = format!(
        "{} ({nx} × {ny} cells, {} initial condition(s) each)",
        out.context.clone().unwrap_or_default(),
        spec.ics.len()
    );
    let command = super::resume::reproduce_command(&out.record.command, &out.record.shards);
    let config = config_differences(&out.record.config);
    files.push(write_map_report(
        &spec.out, &context, &command, &config, &map, &files,
    )?);
    Ok(MapOutcome {
        cells: nx * ny,
        files,
        wall_time_s: out.record.wall_time_s,
    })
}
