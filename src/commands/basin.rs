//! `gpusweep basin`: a grid of initial conditions over two state coordinates at one speed,
//! integrated as one ensemble, each point labelled by the attractor it reaches; a map with a
//! legend, the label grid, and how fractal the boundary is. Points stop early once they settle
//! on an attractor already confirmed at full length (commands::basin_points), unless the run asks
//! for full length everywhere.

use super::basin_points::{BasinPart, EarlyStop, Job, Settled, full_length, windowed};
use super::checkpointed::Checkpointed;
use super::key::RunKey;
use super::phases::{Phase, PhaseTime, Phases};
use super::record::{BackendTally, PartBackend, ShardRecord};
use super::spec::SweepSpec;
use crate::analysis::attractors::{boundary_fraction, uncertainty_exponent};
use crate::analysis::coexistence::{AttractorRow, attractor_rows, grouper};
use crate::analysis::summary::{AnalysisSettings, Summary};
use crate::engine::backend::{BackendInfo, Engine, EngineSpec};
use crate::engine::select::select_engines;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Axis, Instance};
use crate::model::config::Config;
use crate::model::equations::{STATE_COLUMNS, State};
use crate::report::figures::{basin_svg, write_basin_map};
use crate::report::parts::{Checkpoint, Header, Part};
use crate::report::{atomic, csv, parts};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct BasinSpec {
    /// The sweep settings with a single speed; `ics` holds the base state only.
    pub sweep: SweepSpec,
    pub x: Axis,
    pub y: Axis,
    /// Stop points early where they settle on a confirmed attractor (false: every point at
    /// full length, as `--full-length` asks).
    pub early_stop: bool,
}

impl BasinSpec {
    /// The basin of `sweep`'s single speed over the grid `x` × `y`, with early stopping.
    pub fn new(sweep: SweepSpec, x: Axis, y: Axis) -> Result<BasinSpec> {
        let omega = sweep.speeds.lo;
        super::spec::check_speed("--speed", omega)?;
        if x.coord == y.coord {
            return Err(Error::arg(
                "--y",
                "must name a different coordinate than --x",
            ));
        }
        Ok(BasinSpec {
            sweep,
            x,
            y,
            early_stop: true,
        })
    }

    /// The early-stopping settings this basin runs with: none when it asks for full length or
    /// its schedule leaves no room (EarlyStop::for_schedule).
    pub fn early_settings(&self) -> Option<EarlyStop> {
        self.early_stop
            .then(|| EarlyStop::for_schedule(&self.sweep.engine.sched))
            .flatten()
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
    /// How many points stopped early, and where.
    pub early_stop: EarlyStopRecord,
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
    /// Each grid point's revolution of stopping early (None: it ran at full length).
    #[serde(skip)]
    pub stop_revs: Vec<Option<u64>>,
    /// One shard of several: only its parts were written (merge writes the files).
    #[serde(skip)]
    pub shard_only: bool,
}

/// What basin.json says of early stopping (commands::basin_points).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EarlyStopRecord {
    /// Whether points could stop early (false with --full-length or a schedule too short).
    pub enabled: bool,
    /// Revolutions per window and the returns in a neighbourhood that stop a point.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settings: Option<EarlyStop>,
    /// Points that stopped early, and the mean revolution at which they did (null: none).
    pub points_stopped: u64,
    pub mean_stop_rev: Option<f64>,
    /// Points that ran the full schedule and analysis; of them, those run to confirm an
    /// attractor not yet known (the rest reached the transient's end unsettled, or failed).
    pub points_full_length: u64,
    pub points_confirming: u64,
    /// Point-revolutions integrated: in windows, at full length (schedule and Benettin pair,
    /// with the rounds extended for an open verdict not counted), and what every point at full
    /// length would have taken.
    pub revs_in_windows: u64,
    pub revs_full_length: u64,
    pub revs_all_full_length: u64,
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
    /// Absent in a full-length basin's key (and in every key written before early stopping).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    early_stop: Option<EarlyStop>,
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
    let mine = sw.shard.map_or(0..total, |s| s.units(total));
    let chunk = sw
        .chunk
        .unwrap_or_else(|| match spec.early_settings() {
            Some(_) => super::basin_points::default_chunk(&*engines[0]),
            None => super::estimate::default_chunk(&*engines[0], mine.end - mine.start),
        })
        .max(1);
    // An early-stopping basin's default chunk is larger than the estimate's own default: the
    // estimate takes the chunk that runs. (Its time is that of every point at full length: an
    // upper bound when points stop early.)
    let estimate = match spec.early_settings() {
        Some(_) => {
            let sized = SweepSpec {
                chunk: Some(chunk),
                ..sw.clone()
            };
            super::estimate::estimate_basin(&sized, &*engines[0], total, true)
        }
        None => super::estimate::estimate_basin(sw, &*engines[0], total, false),
    };
    if !sw.quiet {
        crate::error::say!("{}", estimate.line());
        crate::error::say!(
            "gpusweep: backend {} ({})",
            info.adapter.clone().unwrap_or_else(|| "cpu".into()),
            info.reason
        );
    }
    estimate.check(&sw.out)?;
    let precision = engines[0].precision();
    let set = AnalysisSettings {
        max_revs: sw.lyapunov_max_revs,
        max_transient_revs: sw.max_transient_revs,
        ..AnalysisSettings::for_precision(precision, sw.lyapunov_revs.unwrap_or(100))
    };
    let key = BasinKey {
        run: RunKey::of(cfg, sw, precision, Some(set)),
        x: spec.x.clone(),
        y: spec.y.clone(),
        early_stop: spec.early_settings(),
    };
    let header = Header {
        kind: "basin".into(),
        key: serde_json::to_value(&key).expect("serialises"),
        instances: total,
        group: 1,
        shard: sw.shard,
        command: std::env::args().collect(),
    };
    let per = sw.engine.sched.total_revs().max(1) + 2 * set.lyapunov_revs as u64;
    let run = Checkpointed::start(
        sw,
        header,
        mine,
        per,
        "grid points",
        Arc::new(Phases::default()),
        &engines,
    )?;
    let phases = &*run.phases;
    // Early stopping integrates its windows on engines of their own (the same backend and
    // devices, the window's schedule), one beside each of the run's engines.
    let es = spec.early_settings();
    let windows: Vec<Mutex<Box<dyn Engine>>> = match es {
        Some(es) => select_engines(&EngineSpec {
            sched: es.window_schedule(&sw.engine.sched),
            ..sw.engine
        })?
        .into_iter()
        .map(Mutex::new)
        .collect(),
        None => Vec::new(),
    };
    let job = Job {
        sched: sw.engine.sched,
        set: &set,
        coords: (spec.x.coord, spec.y.coord),
        progress: &run.progress,
        phases,
    };
    run.run(&mut engines, chunk, &|engine, k, r| {
        let insts: Vec<Instance> = (r.start..r.end)
            .map(|p| spec.instance(cfg, p as usize))
            .collect();
        let part = match (es, windows.get(k)) {
            (Some(es), Some(w)) => {
                let mut w = w.lock().unwrap_or_else(|p| p.into_inner());
                windowed(engine, w.as_mut(), &insts, r.start, es, &job)
            }
            _ => full_length(engine, &insts, &job),
        }?;
        Ok((part, run.cp.samples_writer(&r)?))
    })?;
    let info = engines[0].info();
    if run.is_shard() {
        let phases = phases.record();
        let record = run.finish_shard(info.clone())?;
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
            early_stop: EarlyStopRecord::default(),
            wall_time_s: record.wall_time_s,
            phases,
            config: cfg.clone(),
            shards: Vec::new(),
            computed_by: Vec::new(),
            labels: Vec::new(),
            stop_revs: Vec::new(),
            shard_only: true,
        });
    }
    let record = finish(cfg, spec, &[&run.cp], info, Vec::new(), run.started, phases)
        .map_err(|e| run.stopped(e))?;
    run.done()?;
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
    // Each grid point's index among the full-length points, and the points that stopped early.
    let mut full: Vec<Option<usize>> = vec![None; total];
    let mut settled: Vec<Settled> = Vec::new();
    let mut early = EarlyStopRecord {
        enabled: spec.early_settings().is_some(),
        settings: spec.early_settings(),
        ..EarlyStopRecord::default()
    };
    let mut computed_by = BackendTally::default();
    let reading = phases.enter(Phase::Checkpoint);
    for cp in cps {
        for r in cp.done() {
            let part: Part<BasinPart> = cp.part(&r)?;
            let damaged = |what: String| {
                Error::arg(
                    cp.dir.join(parts::name(&r, "mp")).display().to_string(),
                    format!("damaged: {what} for instances {}..{}", r.start, r.end),
                )
            };
            let d = &part.data;
            // The basin's counts are what is assembled: each part holds one row per point
            // that ran at full length and one entry per point that stopped early.
            if (d.rows.len() + d.settled.len()) as u64 != r.end - r.start
                || d.sets.len() != d.rows.len()
                || r.end > total as u64
            {
                return Err(damaged(format!(
                    "it holds {} rows, {} sets and {} points stopped early",
                    d.rows.len(),
                    d.sets.len(),
                    d.settled.len()
                )));
            }
            let (mut stops, mut next) = (d.settled.iter().peekable(), rows.len());
            for p in r.clone() {
                if stops.next_if(|s| s.point == p).is_none() {
                    full[p as usize] = Some(next);
                    next += 1;
                }
            }
            // Every stopped point lies in the part, in order, and takes the label of one that
            // ran at full length there.
            if stops.next().is_some()
                || d.settled
                    .iter()
                    .any(|s| !(r.start..r.end).contains(&s.like) || full[s.like as usize].is_none())
            {
                return Err(damaged(
                    "its points stopped early are out of order or refer to points \
                    that did not run at full length"
                        .into(),
                ));
            }
            computed_by.add(&part);
            let data = part.data;
            for (m, t) in data.sets {
                g.add_thinned(t, m);
            }
            let n = data.rows.len();
            if data.ends.len() == n {
                ends.extend(data.ends);
            } else {
                ends.extend(std::iter::repeat_n(Vec::new(), n));
            }
            rows.extend(data.rows);
            early.points_confirming += data.scouts;
            early.revs_in_windows += data.window_revs;
            settled.extend(data.settled);
        }
    }
    if rows.len() + settled.len() != total {
        return Err(Error::arg(
            "checkpoint",
            format!(
                "the parts hold {} of the basin's {total} cells",
                rows.len() + settled.len()
            ),
        ));
    }
    drop(reading);
    let computed_by = computed_by.computed_by();
    let analysing = phases.enter(Phase::Analysis);
    let (full_labels, atts) = g.finish();
    // A point that stopped early has the label of the full-length point it settled beside.
    let label_of = |p: u64| full[p as usize].map(|f| full_labels[f]);
    let mut labels: Vec<usize> = (0..total as u64)
        .map(|p| label_of(p).unwrap_or(usize::MAX))
        .collect();
    let mut attractors = attractor_rows(&rows, &atts, total);
    let mut stop_revs = vec![None; total];
    for s in &settled {
        stop_revs[s.point as usize] = Some(s.rev);
        let l = label_of(s.like).unwrap_or(usize::MAX);
        labels[s.point as usize] = l;
        if let Some(a) = attractors.get_mut(l) {
            a.ics += 1;
        }
    }
    for a in &mut attractors {
        a.share = a.ics as f64 / total as f64;
    }
    let marks: Vec<&[[f64; 2]]> = atts.iter().map(|a| &ends[a.members[0]][..]).collect();
    let per = sw.engine.sched.total_revs().max(1) + 2 * sw.lyapunov_revs.unwrap_or(100) as u64;
    early.points_stopped = settled.len() as u64;
    early.mean_stop_rev = (!settled.is_empty())
        .then(|| settled.iter().map(|s| s.rev as f64).sum::<f64>() / settled.len() as f64);
    early.points_full_length = rows.len() as u64;
    early.revs_full_length = rows.len() as u64 * per;
    early.revs_all_full_length = total as u64 * per;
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
        early_stop: early,
        wall_time_s: started.elapsed().as_secs_f64(),
        phases: phases.record(),
        config: cfg.clone(),
        shards,
        computed_by,
        labels,
        stop_revs,
        shard_only: false,
    };
    files.push(atomic::write_json(&sw.out, "basin.json", &record)?);
    if !sw.quiet {
        for f in &files {
            crate::error::say!("  wrote {}", f.display());
        }
    }
    let stray = record.attractors.iter().filter(|a| a.share < 0.01).count();
    if stray > 2 {
        // Many tiny groups are almost always trajectories still in their transient.
        crate::error::say!(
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
    let spec = BasinSpec {
        early_stop: key.early_stop.is_some(),
        ..BasinSpec::new(sweep, key.x, key.y)?
    };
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
