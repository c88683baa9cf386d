//! `gpusweep --speeds …`: the speed sweep end to end, optionally with basin maps linked from its
//! report, or as a continuation (delegated to `continuation`).

use super::assemble::SweepOutcome;
use super::basin::{BasinSpec, run_basin};
use super::continuation::run_continuation;
use super::driver::run_pass;
use super::spec::{SpeedGrid, SweepSpec};
use crate::engine::backend::Engine;
use crate::engine::select::select_engines;
use crate::error::Result;
use crate::model::config::Config;
use crate::report::pages::{Report, config_differences, write_report};

/// Runs the sweep and writes its files into `spec.out`; with continuation, one complete set per
/// direction in `spec.out/up` and `spec.out/down`, and the jumps beside them.
pub fn run_sweep(cfg: &Config, spec: &SweepSpec, command: Vec<String>) -> Result<SweepOutcome> {
    spec.validate()?;
    // Every parameter value is checked before any file is touched.
    spec.cells(cfg)?;
    let mut engines = select_engines(&spec.engine)?;
    if let Some(c) = spec.continuation {
        return run_continuation(cfg, spec, c, command, engines[0].as_mut());
    }
    let mut refs: Vec<&mut dyn Engine> = engines
        .iter_mut()
        .map(|e| e.as_mut() as &mut dyn Engine)
        .collect();
    let out = run_pass(cfg, spec, command, None, &mut refs)?;
    drop(refs);
    if out.shard_only {
        return Ok(out);
    }
    if let (Some((x, y)), Some(_)) = (&spec.basins.axes, spec.lyapunov_revs) {
        drop(engines);
        let mut linked = Vec::new();
        for &w in &spec.basins.speeds {
            let folder = format!("basin-{w}");
            let sweep = SweepSpec {
                out: spec.out.join(&folder),
                ics: vec![spec.ics[0]],
                params: Vec::new(),
                speeds: SpeedGrid::single(w),
                resume: false,
                force: spec.force || spec.resume,
                ..spec.clone()
            };
            run_basin(cfg, &BasinSpec::new(sweep, x.clone(), y.clone())?)?;
            linked.push((w, folder));
        }
        let context = out.context.clone().unwrap_or_default();
        let r = out.record.clone();
        let command = super::resume::reproduce_command(&r.command, &r.shards);
        let config = config_differences(cfg);
        let speeds = crate::analysis::regimes::points_of(&out.summaries);
        let coord = crate::model::equations::STATE_COLUMNS[spec.diagram].trim_end_matches("_m");
        let report = Report {
            diagram: &out.diagram,
            diagram_coord: coord,
            speeds: &speeds,
            context: &context,
            command: &command,
            config: &config,
            regimes: &r.regimes,
            transitions: &r.bifurcations,
            attractors: &out.attractors,
            basins: &linked,
            files: &out.files,
        };
        write_report(&spec.out, &report)?;
    }
    Ok(out)
}
