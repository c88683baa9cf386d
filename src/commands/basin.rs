//! `gpusweep basin`: a grid of initial conditions over two state coordinates at one speed,
//! integrated as one ensemble, each point labelled by the attractor it reaches; a map with a
//! legend, the label grid, and how fractal the boundary is.

use super::chunks::{chunks, run_chunks};
use super::key::RunKey;
use super::phases::{Phase, PhaseTime, Phases};
use super::progress::Progress;
use super::record::{BackendTally, PartBackend, ShardRecord, finish_shard, part_backends};
use super::resume::{checkpoint_boundary, claim_out, failed_mid_run};
use super::spec::SweepSpec;
use crate::analysis::attractors::{
    MARK_POINTS, Thinned, boundary_fraction, thinned, uncertainty_exponent,
};
use crate::analysis::classify::Motion;
use crate::analysis::coexistence::{AttractorRow, COMPARED, attractor_rows, grouper};
use crate::analysis::summary::{
    AnalysisSettings, Summary, lyapunov_chunk, lyapunov_inputs, scaled, summarize_chunk,
};
use crate::engine::backend::{BackendInfo, Engine};
use crate::engine::select::select_engines;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Axis, Instance};
use crate::model::config::Config;
use crate::model::equations::{STATE_COLUMNS, State};
use crate::report::figures::{basin_svg, write_basin_map};
use crate::report::parts::{Checkpoint, Header, Part};
use crate::report::{atomic, csv, parts};
use std::ops::Range;
use std::path::{Path, PathBuf};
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
            return Err(Error::arg(
                "--speed",
                format!("must be a positive speed in rad/s, got {omega}"),
            ));
        }
        if x.coord == y.coord {
            return Err(Error::arg(
                "--y",
                "must name a different coordinate than --x",
            ));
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
    /// Its standard error from the fit (none when it rests on two spacings).
    pub uncertainty_exponent_std_err: Option<f64>,
    /// Where each attractor is drawn on the map: the last returns of its first grid point, as
    /// (x, y) in SI units of the two coordinates (none from a checkpoint older than the marks).
    pub marks: Vec<AttractorMark>,
    pub wall_time_s: f64,
    /// Wall and CPU seconds of each phase (commands::phases).
    pub phases: Vec<PhaseTime>,
    pub config: Config,
    /// A merged basin: the shards it was combined from.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub shards: Vec<ShardRecord>,
    /// Grid points computed on each backend, when more than one computed the basin.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub computed_by: Vec<PartBackend>,
    #[serde(skip)]
    pub labels: Vec<usize>,
    /// One shard of several: only its parts were written (merge writes the files).
    #[serde(skip)]
    pub shard_only: bool,
}

/// One attractor's mark on the basin map.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AttractorMark {
    pub attractor: usize,
    pub points: Vec<[f64; 2]>,
}

/// Every setting that changes a basin's labels (see pass::RunKey).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct BasinKey {
    run: RunKey,
    x: Axis,
    y: Axis,
}

/// What one completed part of a basin keeps: the summary rows of its grid points, what the
/// grouping uses of each point's final set, and its last MARK_POINTS returns in the basin's two
/// coordinates (SI), from which the map marks each attractor where its first point ends.
#[derive(Default, serde::Serialize, serde::Deserialize)]
struct BasinPart {
    rows: Vec<Summary>,
    sets: Vec<(Motion, Thinned)>,
    /// Empty in a checkpoint written before the marks were kept: its map has none.
    #[serde(default)]
    ends: Vec<Vec<[f64; 2]>>,
}

/// Integrates and analyses grid points `range` on `engine` (device-sized chunks, results on
/// the host one batch at a time, as in commands::pass).
fn compute(
    cfg: &Config,
    spec: &BasinSpec,
    engine: &mut dyn Engine,
    set: &AnalysisSettings,
    range: Range<u64>,
    progress: &AtomicU64,
    ph: &Phases,
) -> Result<BasinPart> {
    let insts: Vec<Instance> = (range.start..range.end)
        .map(|k| spec.instance(cfg, k as usize))
        .collect();
    let next = spec.sweep.engine.sched.total_revs();
    let batch = engine.batch_size().max(1);
    let mut pending = ph.time(Phase::Integration, || engine.integrate(&insts, progress))?;
    let batches: Vec<Range<usize>> = (0..insts.len())
        .step_by(batch)
        .map(|a| a..(a + batch).min(insts.len()))
        .collect();
    let mut inputs = Vec::with_capacity(insts.len());
    for r in &batches {
        let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
        ph.time(Phase::Lyapunov, || {
            inputs.extend(lyapunov_inputs(&insts[r.clone()], &results, set))
        });
    }
    let (lyap, more) = ph.time(Phase::Lyapunov, || {
        lyapunov_chunk(engine, &insts, &inputs, next, set, progress)
    })?;
    let mut part = BasinPart::default();
    for r in batches {
        let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
        let _analysis = ph.enter(Phase::Analysis);
        let batch_rows = summarize_chunk(
            &insts[r.clone()],
            &results,
            &lyap[r.clone()],
            &more[r.clone()],
            set,
        );
        for ((inst, res), row) in insts[r].iter().zip(&results).zip(&batch_rows) {
            part.sets
                .push((row.motion, thinned(&scaled(inst, &res.samples), COMPARED)));
            let last = &res.samples[res.samples.len().saturating_sub(MARK_POINTS)..];
            part.ends.push(
                last.iter()
                    .map(|s| [s[spec.x.coord], s[spec.y.coord]])
                    .collect(),
            );
        }
        part.rows.extend(batch_rows);
    }
    Ok(part)
}

/// Runs the grid and writes basin.csv, basin_attractors.csv, basin.{svg,png} and basin.json;
/// each chunk is a part of the checkpoint (see commands::pass), so a basin resumes, and splits
/// into shards, as a sweep does.
pub fn run_basin(cfg: &Config, spec: &BasinSpec) -> Result<BasinRecord> {
    let sw = &spec.sweep;
    sw.validate()?;
    let mut engines = select_engines(&sw.engine)?;
    let mut engines: Vec<&mut dyn Engine> = engines
        .iter_mut()
        .map(|e| e.as_mut() as &mut dyn Engine)
        .collect();
    let info = engines[0].info();
    let total = (spec.x.n * spec.y.n) as u64;
    let estimate = super::estimate::estimate_basin(sw, &*engines[0], total);
    if !sw.quiet {
        eprintln!("{}", estimate.line());
        eprintln!(
            "gpusweep: backend {} ({})",
            info.adapter.clone().unwrap_or_else(|| "cpu".into()),
            info.reason
        );
    }
    estimate.check(&sw.out)?;
    claim_out(sw)?;
    let started = Instant::now();
    let precision = engines[0].precision();
    let set = AnalysisSettings {
        max_revs: sw.lyapunov_max_revs,
        ..AnalysisSettings::for_precision(precision, sw.lyapunov_revs.unwrap_or(100))
    };
    let key = BasinKey {
        run: RunKey::of(cfg, sw, precision, Some(set)),
        x: spec.x.clone(),
        y: spec.y.clone(),
    };
    let command: Vec<String> = std::env::args().collect();
    let header = Header {
        kind: "basin".into(),
        key: serde_json::to_value(&key).expect("serialises"),
        instances: total,
        group: 1,
        shard: sw.shard,
        command: command.clone(),
    };
    let cp = Checkpoint::open(&sw.out, header, sw.resume)?;
    let mine = sw.shard.map_or(0..total, |s| s.units(total));
    let already = cp.done_in(&mine);
    if already > 0 && !sw.quiet {
        eprintln!(
            "gpusweep: resuming: {already} of {} grid points are in the checkpoint",
            mine.end - mine.start
        );
    }
    let per = sw.engine.sched.total_revs().max(1) + 2 * set.lyapunov_revs as u64;
    let progress = Arc::new(AtomicU64::new(already * per));
    let phases = Arc::new(Phases::default());
    let bar = Progress::start(
        (mine.end - mine.start) * per,
        sw.quiet,
        progress.clone(),
        phases.clone(),
    );
    let chunk = sw
        .chunk
        .unwrap_or_else(|| super::estimate::default_chunk(&*engines[0], mine.end - mine.start))
        .max(1);
    let backends = part_backends(&engines);
    run_chunks(
        &mut engines,
        chunks(cp.missing(mine.clone()), chunk),
        &|engine, k, r| {
            checkpoint_boundary(&cp, &mine, &command)?;
            let part = compute(cfg, spec, engine, &set, r.clone(), &progress, &phases)
                .map_err(|e| failed_mid_run(e, &info, &cp, &mine, &command))?;
            let _commit = phases.enter(Phase::Checkpoint);
            cp.commit(r.clone(), &backends[k], &part, cp.samples_writer(&r)?)
        },
    )?;
    let info = engines[0].info();
    if let Some(s) = sw.shard.filter(|s| s.count > 1) {
        bar.finish();
        let record = finish_shard(
            &cp,
            s,
            sw,
            command,
            info.clone(),
            started,
            mine.end - mine.start,
        )?;
        let omega = sw.speeds.lo;
        let (x, y) = (
            STATE_COLUMNS[spec.x.coord].into(),
            STATE_COLUMNS[spec.y.coord].into(),
        );
        let (nx, ny) = (spec.x.n, spec.y.n);
        let blank = Vec::new();
        return Ok(BasinRecord {
            omega_rad_s: omega,
            x,
            y,
            nx,
            ny,
            backend: info,
            attractors: blank,
            boundary_fractions: Vec::new(),
            uncertainty_exponent: None,
            uncertainty_exponent_std_err: None,
            marks: Vec::new(),
            wall_time_s: record.wall_time_s,
            phases: phases.record(),
            config: cfg.clone(),
            shards: Vec::new(),
            computed_by: Vec::new(),
            labels: Vec::new(),
            shard_only: true,
        });
    }
    let record = finish(cfg, spec, &[&cp], info, Vec::new(), started, &phases)?;
    bar.finish();
    cp.remove()?;
    Ok(record)
}

/// Writes a basin's files from the parts of `cps` (one checkpoint, or every shard's in order).
fn finish(
    cfg: &Config,
    spec: &BasinSpec,
    cps: &[&Checkpoint],
    info: BackendInfo,
    shards: Vec<ShardRecord>,
    started: Instant,
    phases: &Phases,
) -> Result<BasinRecord> {
    let sw = &spec.sweep;
    let (omega, (nx, ny)) = (sw.speeds.lo, (spec.x.n, spec.y.n));
    let total = nx * ny;
    let mut g = grouper();
    let mut rows: Vec<Summary> = Vec::with_capacity(total);
    let mut ends: Vec<Vec<[f64; 2]>> = Vec::with_capacity(total);
    let mut computed_by = BackendTally::default();
    let reading = phases.enter(Phase::Checkpoint);
    for cp in cps {
        for r in cp.done() {
            let part: Part<BasinPart> = cp.part(&r)?;
            // The basin's counts are what is assembled: each part holds one row per instance.
            if part.data.rows.len() as u64 != r.end - r.start {
                return Err(Error::arg(
                    cp.dir.join(parts::name(&r, "mp")).display().to_string(),
                    format!(
                        "damaged: it holds {} rows for instances {}..{}",
                        part.data.rows.len(),
                        r.start,
                        r.end
                    ),
                ));
            }
            computed_by.add(&part);
            for (m, t) in part.data.sets {
                g.add_thinned(t, m);
            }
            let n = part.data.rows.len();
            if part.data.ends.len() == n {
                ends.extend(part.data.ends);
            } else {
                ends.extend(std::iter::repeat_n(Vec::new(), n));
            }
            rows.extend(part.data.rows);
        }
    }
    if rows.len() != total {
        return Err(Error::arg(
            "checkpoint",
            format!("the parts hold {} of the basin's {total} cells", rows.len()),
        ));
    }
    drop(reading);
    let computed_by = computed_by.computed_by();
    let analysing = phases.enter(Phase::Analysis);
    let (labels, atts) = g.finish();
    let attractors = attractor_rows(&rows, &atts, total);
    let marks: Vec<&[[f64; 2]]> = atts.iter().map(|a| &ends[a.members[0]][..]).collect();
    let unc = uncertainty_exponent(&labels, nx, ny);
    let fractions = match &unc {
        Some(u) => u.points.clone(),
        None => vec![(1, boundary_fraction(&labels, nx, ny, 1))],
    };
    drop(analysing);
    let value = |k: usize| (spec.x.value(k % nx), spec.y.value(k / nx));
    let writing = phases.enter(Phase::Samples);
    let mut files = vec![csv::write_basin_grid(
        &sw.out,
        (spec.x.coord, spec.y.coord),
        &labels,
        nx,
        value,
    )?];
    files.push(csv::write_basin_attractors(&sw.out, &attractors)?);
    drop(writing);
    let plotting = phases.enter(Phase::Plots);
    let svg = basin_svg(
        &labels,
        &attractors,
        &marks,
        &spec.x,
        &spec.y,
        omega,
        unc.as_ref(),
    )?;
    files.extend(write_basin_map(&sw.out, &svg)?);
    drop(plotting);
    let record = BasinRecord {
        omega_rad_s: omega,
        x: STATE_COLUMNS[spec.x.coord].into(),
        y: STATE_COLUMNS[spec.y.coord].into(),
        nx,
        ny,
        backend: info,
        attractors,
        boundary_fractions: fractions,
        uncertainty_exponent: unc.as_ref().map(|u| u.alpha),
        uncertainty_exponent_std_err: unc.as_ref().and_then(|u| u.std_err),
        marks: atts
            .iter()
            .zip(&marks)
            .filter(|(_, m)| !m.is_empty())
            .map(|(a, m)| AttractorMark {
                attractor: a.id,
                points: m.to_vec(),
            })
            .collect(),
        wall_time_s: started.elapsed().as_secs_f64(),
        phases: phases.record(),
        config: cfg.clone(),
        shards,
        computed_by,
        labels,
        shard_only: false,
    };
    files.push(atomic::write_json(&sw.out, "basin.json", &record)?);
    if !sw.quiet {
        for f in &files {
            eprintln!("  wrote {}", f.display());
        }
    }
    let stray = record.attractors.iter().filter(|a| a.share < 0.01).count();
    if stray > 2 {
        // Many tiny groups are almost always trajectories still in their transient.
        eprintln!(
            "gpusweep: warning: {stray} attractors hold under 1 % of the grid each; they are \
                probably unconverged transients: raise --transient-revs"
        );
    }
    Ok(record)
}

/// Merges a basin's shards (merge has checked them) into `out`.
#[allow(
    clippy::too_many_arguments,
    reason = "a merge is a basin run's assembly plus what run.json records of the shards"
)]
pub fn merge(
    key: &serde_json::Value,
    cps: &[&Checkpoint],
    out: &Path,
    force: bool,
    quiet: bool,
    info: BackendInfo,
    shards: Vec<ShardRecord>,
    started: Instant,
) -> Result<Vec<PathBuf>> {
    let key: BasinKey = serde_json::from_value(key.clone())
        .map_err(|e| Error::arg("merge", format!("unreadable basin key: {e}")))?;
    let sweep = key.run.spec(out.to_path_buf(), force, quiet);
    let spec = BasinSpec::new(sweep, key.x, key.y)?;
    finish(
        &key.run.config,
        &spec,
        cps,
        info,
        shards,
        started,
        &Phases::default(),
    )?;
    Ok(vec![out.join("basin.json")])
}
