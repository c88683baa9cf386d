//! Runs one pass of a sweep or map: the estimate and the output folder's claim, the checkpoint,
//! the chunks on the engines (commands::pass computes each), then the final files
//! (commands::assemble) and the checkpoint's removal.

use super::assemble::{SweepOutcome, assemble};
use super::checkpointed::Checkpointed;
use super::key::RunKey;
use super::pass::Pass;
use super::spec::{Direction, SweepSpec};
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::ensemble::{Instance, InstanceResult};
use crate::model::config::Config;
use crate::report::columnar::Format;
use crate::report::parts::Header;

/// Runs one pass of `spec` on `engine` and writes its files into `spec.out`. With a direction,
/// each speed starts from the previous speed's final state. Each completed chunk is a part of
/// the checkpoint in `spec.out` (report::parts); with `spec.resume` the parts already there are
/// kept, and with a shard of several only this shard's parts are computed (merge writes the
/// files). The final files are assembled from the parts, then the checkpoint is removed.
pub fn run_pass(
    cfg: &Config,
    spec: &SweepSpec,
    command: Vec<String>,
    direction: Option<Direction>,
    engines: &mut [&mut dyn Engine],
) -> Result<SweepOutcome> {
    let info = engines[0].info();
    let precision = engines[0].precision();
    let estimate = super::estimate::estimate(spec, &*engines[0]);
    if !spec.quiet {
        crate::error::say!("{}", estimate.line());
        crate::error::say!("gpusweep: backend {} ({})", info.describe(), info.reason);
    }
    estimate.check(&spec.out)?;
    let format = spec.format.resolve(estimate.output);
    if format != spec.format && format == Format::Parquet && !spec.quiet {
        crate::error::say!(
            "gpusweep: the samples would take {:.1} GB as CSV: writing Parquet (--format csv to \
                keep CSV)",
            estimate.output as f64 / 1e9
        );
    }
    let pass = Pass::new(cfg, spec, direction, precision, format)?;
    let (n, per_speed) = (pass.n, pass.per_speed);
    // A unit is never split: a speed's cell with all its ICs (attractor grouping), or a whole
    // speed when each speed continues from the last.
    let group = if direction.is_some() {
        per_speed
    } else {
        pass.n_ic
    };
    let kind = if spec.map { "map" } else { "sweep" };
    let key = serde_json::to_value(RunKey::of(cfg, spec, precision, pass.analysis))
        .expect("the key serialises");
    let header = Header {
        kind: kind.into(),
        key,
        instances: n,
        group,
        shard: spec.shard,
        command,
    };
    let units = n / group;
    let mine = spec.shard.map_or(0..units, |s| s.units(units));
    let mine = mine.start * group..mine.end * group;
    let run = Checkpointed::start(
        spec,
        header,
        mine.clone(),
        pass.per_instance(),
        "instances",
        pass.phases.clone(),
        engines,
    )?;
    // A chunk is what the engine integrates at once (on a GPU: sized to the device), and one
    // part of the checkpoint; one speed per chunk when each speed continues from the last.
    let whole = |k: u64| ((k / group) * group).max(group);
    let chunk =
        if direction.is_some() {
            per_speed
        } else {
            whole(spec.chunk.unwrap_or_else(|| {
                super::estimate::default_chunk(&*engines[0], mine.end - mine.start)
            }))
        };
    let (cp, progress) = (&run.cp, &*run.progress);
    if direction.is_some() {
        // Each speed continues from the last: in order, on one engine.
        let mut carried: Option<(Vec<Instance>, Vec<InstanceResult>)> = None;
        for r in run.todo(chunk) {
            run.chunk(0, r.clone(), || {
                pass.compute(&mut *engines[0], r, cp, progress, &mut carried)
            })?;
        }
    } else {
        run.run(engines, chunk, &|engine, _, r| {
            pass.compute(engine, r, cp, progress, &mut None)
        })?;
    }
    // Taken again at the end: a GPU's device-busy time has accumulated by now.
    let info = engines[0].info();
    if run.is_shard() {
        let (command, started) = (run.command.clone(), run.started);
        run.finish_shard(info.clone())?;
        return Ok(SweepOutcome {
            record: pass.record(info, command, started),
            files: Vec::new(),
            summaries: Vec::new(),
            diagram: Vec::new(),
            attractors: Vec::new(),
            context: None,
            shard_only: true,
            samples: None,
        });
    }
    // The progress line goes on while the files are written, naming what it writes.
    // A full disk (or any write error) while the files are written keeps every part: the
    // same command with --resume writes them again.
    let outcome = assemble(
        &pass,
        &[cp],
        info,
        run.command.clone(),
        Vec::new(),
        run.started,
    )
    .map_err(|e| run.stopped(e))?;
    run.done()?;
    Ok(outcome)
}
