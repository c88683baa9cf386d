//! Runs one pass of a sweep or map: the estimate and the output folder's claim, the checkpoint,
//! the chunks on the engines (commands::pass computes each), then the final files
//! (commands::assemble) and the checkpoint's removal.

use super::assemble::{SweepOutcome, assemble};
use super::chunks::{chunks, run_chunks};
use super::key::RunKey;
use super::pass::Pass;
use super::phases::Phase;
use super::progress::Progress;
use super::record::{finish_shard, part_backends};
use super::resume::{checkpoint_boundary, claim_out, failed_mid_run, stopped};
use super::spec::{Direction, SweepSpec};
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::ensemble::{Instance, InstanceResult};
use crate::model::config::Config;
use crate::report::columnar::Format;
use crate::report::parts::{Checkpoint, Header};
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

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
        eprintln!("{}", estimate.line());
        eprintln!("gpusweep: backend {} ({})", info.describe(), info.reason);
    }
    estimate.check(&spec.out)?;
    claim_out(spec)?;
    let started = Instant::now();
    let format = spec.format.resolve(estimate.output);
    if format != spec.format && format == Format::Parquet && !spec.quiet {
        eprintln!(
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
        command: command.clone(),
    };
    let cp = Checkpoint::open(&spec.out, header, spec.resume)?;
    let units = n / group;
    let mine = spec.shard.map_or(0..units, |s| s.units(units));
    let mine = mine.start * group..mine.end * group;
    let already = cp.done_in(&mine);
    if already > 0 && !spec.quiet {
        eprintln!(
            "gpusweep: resuming: {already} of {} instances are in the checkpoint",
            mine.end - mine.start
        );
    }
    let progress = Arc::new(AtomicU64::new(already * pass.per_instance()));
    let bar = Progress::start(
        (mine.end - mine.start) * pass.per_instance(),
        spec.quiet,
        progress.clone(),
        pass.phases.clone(),
    );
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
    let todo = chunks(cp.missing(mine.clone()), chunk);
    let backends = part_backends(engines);
    if direction.is_some() {
        // Each speed continues from the last: in order, on one engine.
        let mut carried: Option<(Vec<Instance>, Vec<InstanceResult>)> = None;
        for r in todo {
            checkpoint_boundary(&cp, &mine, &command)?;
            let (data, samples) = pass
                .compute(&mut *engines[0], r.clone(), &cp, &progress, &mut carried)
                .map_err(|e| failed_mid_run(e, &info, &cp, &mine, &command))?;
            pass.phases
                .time(Phase::Checkpoint, || {
                    cp.commit(r, &backends[0], &data, samples)
                })
                .map_err(|e| stopped(e.to_string(), &cp, &mine, &command))?;
        }
    } else {
        run_chunks(engines, todo, &|engine, k, r| {
            checkpoint_boundary(&cp, &mine, &command)?;
            let (data, samples) = pass
                .compute(engine, r.clone(), &cp, &progress, &mut None)
                .map_err(|e| failed_mid_run(e, &info, &cp, &mine, &command))?;
            pass.phases
                .time(Phase::Checkpoint, || {
                    cp.commit(r, &backends[k], &data, samples)
                })
                .map_err(|e| stopped(e.to_string(), &cp, &mine, &command))
        })?;
    }
    // Taken again at the end: a GPU's device-busy time has accumulated by now.
    let info = engines[0].info();
    if let Some(s) = spec.shard.filter(|s| s.count > 1) {
        bar.finish();
        finish_shard(
            &cp,
            s,
            spec,
            command.clone(),
            info.clone(),
            started,
            mine.end - mine.start,
        )?;
        return Ok(SweepOutcome {
            record: pass.record(info, command, started),
            files: Vec::new(),
            summaries: Vec::new(),
            diagram: Vec::new(),
            attractors: Vec::new(),
            context: None,
            shard_only: true,
        });
    }
    // The progress line goes on while the files are written, naming what it writes.
    // A full disk (or any write error) while the files are written keeps every part: the
    // same command with --resume writes them again.
    let outcome = assemble(&pass, &[&cp], info, command.clone(), Vec::new(), started)
        .map_err(|e| stopped(e.to_string(), &cp, &mine, &command))?;
    bar.finish();
    cp.remove()?;
    Ok(outcome)
}
