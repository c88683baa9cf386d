//! One pass over a sweep's ensemble: instances built chunk by chunk (whole speeds per chunk),
//! integrated on the engine, results read back batch by batch, samples streamed to
//! poincare.csv, each chunk analysed as it arrives, then the tables, plots, run.json and the
//! report written.

use super::phases::{Phase, PhaseTime, Phases};
use super::progress::Progress;
use super::spec::{Cell, Direction, ParamSweep, SpeedGrid, SweepSpec};
use crate::analysis::classify::Motion;
use crate::analysis::coexistence::{AttractorRow, identify_attractors};
use crate::analysis::lyapunov::LyapunovEstimate;
use crate::analysis::regimes::{Regime, Transition, points_of, regimes};
use crate::analysis::summary::{
    self, AnalysisSettings, DENSE_LIMIT, DENSE_REVS, Line, MODEL_RANGE, Summary, WATERFALL_SPEEDS,
};
use crate::analysis::torus::ball_pass_phase;
use crate::engine::backend::{BackendInfo, Engine, Method};
use crate::error::{Error, Result};
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Status};
use crate::integrate::reference::Tolerances;
use crate::model::config::Config;
use crate::model::equations::{self as eq, State};
use crate::report::columnar::{self, Format, SamplesParquet};
use crate::report::figures::{
    DiagramPoint, SECTION_SAMPLES, SectionData, diagram_pieces, write_bifurcation,
    write_double_sections, write_waterfall_plot,
};
use crate::report::pages::{
    Report, config_differences, config_sentence, write_regimes_md, write_report,
};
use crate::report::parts::{Checkpoint, Header, Part, SamplesWriter, Shard};
use crate::report::{atomic, csv, samples::PoincareWriter};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

/// A failed instance, for run.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Failure {
    pub omega_rad_s: f64,
    pub ic: u32,
    #[serde(flatten)]
    pub status: Status,
}

/// Provenance and counts of one sweep (written as run.json).
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    pub program: &'static str,
    pub version: &'static str,
    pub git_commit: Option<&'static str>,
    pub command: Vec<String>,
    pub config: Config,
    pub method: Method,
    pub precision: Precision,
    pub backend: BackendInfo,
    pub schedule: Schedule,
    pub tolerances: Option<Tolerances>,
    pub speeds: SpeedGrid,
    /// Format of the sample and summary tables (csv or parquet).
    pub format: Format,
    /// Model parameters varied per instance (their values are columns of the CSV files).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parameters: Vec<ParamSweep>,
    pub initial_conditions: Vec<State<f64>>,
    pub instances: u64,
    pub instances_failed: u64,
    pub samples_written: u64,
    pub step_stats: StepStats,
    pub wall_time_s: f64,
    /// Wall and CPU seconds of each phase (commands::phases), summed over the chunks; a merge
    /// records its own assembly.
    pub phases: Vec<PhaseTime>,
    /// GPU with timestamp queries: the kernel's device time over the wall time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_busy_share: Option<f64>,
    pub failures: Vec<Failure>,
    pub analysis: Option<AnalysisSettings>,
    pub regimes: Vec<Regime>,
    pub bifurcations: Vec<Transition>,
    /// A merged run: the shards it was combined from.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub shards: Vec<ShardRecord>,
    /// A run whose parts were computed on more than one backend (resumed elsewhere, merged):
    /// how many instances each computed.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub computed_by: Vec<PartBackend>,
}

/// What a finished pass hands back to its caller.
pub struct SweepOutcome {
    pub record: RunRecord,
    pub files: Vec<PathBuf>,
    /// Per-instance analysis, in run order (empty with --no-analysis).
    pub summaries: Vec<Summary>,
    /// Bifurcation-diagram points (ω, coordinate in μm, label).
    pub diagram: Vec<DiagramPoint>,
    pub attractors: Vec<AttractorRow>,
    /// The run description at the head of the report.
    pub context: Option<String>,
    /// One shard of several: only its parts were written (merge writes the files).
    pub shard_only: bool,
}

/// The fixed facts of one pass.
pub struct Pass<'a> {
    cfg: &'a Config,
    spec: &'a SweepSpec,
    direction: Option<Direction>,
    precision: Precision,
    /// Csv or Parquet (auto resolved).
    pub format: Format,
    analysis: Option<AnalysisSettings>,
    /// The parameter cells, and their values as CSV columns.
    cells: Vec<Cell>,
    columns: csv::ParamColumns,
    n: u64,
    n_ic: u64,
    /// Instances per speed (cells × ICs): a chunk holds whole speeds.
    per_speed: u64,
    /// Every `thin`-th sample goes on the diagram (at most ~2e6 points in all).
    thin: usize,
    /// Every `stride`-th speed goes in the waterfall.
    stride: u64,
    /// Where the time goes (run.json's `phases`), and the phase the progress line names.
    pub phases: Arc<Phases>,
}

impl<'a> Pass<'a> {
    pub fn new(
        cfg: &'a Config,
        spec: &'a SweepSpec,
        direction: Option<Direction>,
        precision: Precision,
        format: Format,
    ) -> Result<Pass<'a>> {
        let sched = spec.engine.sched;
        let n = spec.instance_count();
        let cells = spec.cells(cfg)?;
        let columns = csv::ParamColumns {
            names: spec.params.iter().map(|p| p.column()).collect(),
            values: cells.iter().map(|c| c.values.clone()).collect(),
        };
        Ok(Pass {
            cfg,
            spec,
            direction,
            precision,
            format,
            analysis: spec.lyapunov_revs.map(|l| AnalysisSettings {
                max_revs: spec.lyapunov_max_revs,
                ..AnalysisSettings::for_precision(precision, l)
            }),
            cells,
            columns,
            n,
            n_ic: spec.ics.len() as u64,
            per_speed: spec.per_speed(),
            thin: ((n * sched.record_revs as u64) / 2_000_000).max(1) as usize,
            stride: spec.speeds.count.div_ceil(WATERFALL_SPEEDS).max(1) as u64,
            phases: Arc::default(),
        })
    }

    /// Instance-revolutions of one instance, for the progress bar.
    fn per_instance(&self) -> u64 {
        self.spec.engine.sched.total_revs().max(1) + 2 * self.spec.lyapunov_revs.unwrap_or(0) as u64
    }

    /// Integrates and analyses instances `range` on `engine`: samples into a part of `cp`, the
    /// rest returned. With a direction, `carried` holds the previous chunk's instances and
    /// results and is replaced by this chunk's.
    fn compute(
        &self,
        engine: &mut dyn Engine,
        range: Range<u64>,
        cp: &Checkpoint,
        progress: &AtomicU64,
        carried: &mut Option<(Vec<Instance>, Vec<InstanceResult>)>,
    ) -> Result<(PartData, SamplesWriter)> {
        let sched = self.spec.engine.sched;
        let mut insts = self.instances(range.start, range.end);
        if let Some(prev) = carried.as_ref() {
            self.carry(&mut insts, prev);
        }
        let mut samples = cp.samples_writer(&range)?;
        let mut d = PartData::default();
        let ph = &*self.phases;
        let mut pending = ph.time(Phase::Integration, || engine.integrate(&insts, progress))?;
        // Whole groups per batch (a batch is what is on the host at once: bounded memory).
        let group = if self.direction.is_some() {
            self.per_speed
        } else {
            self.n_ic
        } as usize;
        let batch = ((engine.batch_size() / group) * group).max(group);
        let batches: Vec<Range<usize>> = (0..insts.len())
            .step_by(batch)
            .map(|a| a..(a + batch).min(insts.len()))
            .collect();
        // First read: samples written, failures counted, what λ1 needs kept; the batch is dropped.
        let mut inputs = Vec::new();
        let mut kept = Vec::new();
        for r in &batches {
            let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
            for (inst, res) in insts[r.clone()].iter().zip(&results) {
                d.stats += res.stats;
                if !res.status.is_ok() {
                    d.failures.push(Failure {
                        omega_rad_s: inst.omega,
                        ic: inst.ic,
                        status: res.status,
                    });
                }
                if !self.spec.map {
                    ph.time(Phase::Checkpoint, || {
                        samples.write(inst.omega, inst.ic, inst.cell, &res.samples)
                    })?;
                    d.samples += res.samples.len() as u64;
                }
            }
            if let Some(set) = &self.analysis {
                ph.time(Phase::Lyapunov, || {
                    inputs.extend(summary::lyapunov_inputs(&insts[r.clone()], &results, set))
                });
            }
            if self.direction.is_some() {
                kept.extend(results);
            }
        }
        // λ1 for the whole chunk at once (on a GPU, rounds in the kernel), then a second read
        // of each batch for the classes.
        if let Some(set) = &self.analysis {
            let (lyap, more) = ph.time(Phase::Lyapunov, || {
                summary::lyapunov_chunk(engine, &insts, &inputs, sched.total_revs(), set, progress)
            })?;
            let mut picks = Vec::new();
            for r in &batches {
                let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
                ph.time(Phase::Analysis, || {
                    self.analyze(
                        engine,
                        set,
                        &insts[r.clone()],
                        &results,
                        &lyap[r.clone()],
                        &more[r.clone()],
                        range.start + r.start as u64,
                        &mut d,
                        &mut picks,
                    )
                })?;
            }
            if !self.spec.map {
                d.waterfall = ph.time(Phase::Dense, || {
                    summary::waterfall_spectra(
                        engine,
                        &picks,
                        sched.total_revs(),
                        DENSE_REVS,
                        sched.steps_per_rev,
                    )
                })?;
            }
        }
        if self.direction.is_some() {
            *carried = Some((insts, kept));
        }
        Ok((d, samples))
    }

    /// Instances [start, end) in the order this pass visits them (a down pass from the top).
    fn instances(&self, start: u64, end: u64) -> Vec<Instance> {
        let (n, m) = (self.n, self.per_speed);
        let at = |i: u64| self.spec.instance(self.cfg, &self.cells, i);
        match self.direction {
            Some(Direction::Down) => (start..end)
                .map(|i| at((n - m - (i - i % m)) + i % m))
                .collect(),
            _ => (start..end).map(at).collect(),
        }
    }

    /// Each chain starts where it ended at the previous speed: the forcing phase is 0 at a whole
    /// revolution, and the cage phase is carried on. A failed chain restarts from its IC.
    fn carry(&self, insts: &mut [Instance], prev: &(Vec<Instance>, Vec<InstanceResult>)) {
        let revs = self.spec.engine.sched.total_revs();
        for ((inst, pi), pr) in insts.iter_mut().zip(&prev.0).zip(&prev.1) {
            if let (true, Some(last)) = (pr.status.is_ok(), pr.samples.last()) {
                inst.state0 = *last;
                // The instance's own cage ratio: --param R_i or R_o changes it per cell.
                let turned = eq::cage_phase_at_rev(pi.params.cage_ratio, revs);
                inst.cage_phase0 = (pi.cage_phase0 + turned).rem_euclid(std::f64::consts::TAU);
            }
        }
    }

    /// Analyses the batch `insts` (the `start`-th instance of the pass first), given the λ1 of
    /// each and its continued x_p, into `g`.
    #[allow(
        clippy::too_many_arguments,
        reason = "one chunk's inputs (instances, results, λ1, continued x_p) and the two accumulators it adds to"
    )]
    fn analyze(
        &self,
        engine: &mut dyn Engine,
        set: &AnalysisSettings,
        insts: &[Instance],
        results: &[InstanceResult],
        lyap: &[Option<LyapunovEstimate>],
        more: &[Vec<f64>],
        start: u64,
        g: &mut PartData,
        picks: &mut Vec<(Instance, State<f64>)>,
    ) -> Result<()> {
        let sched = self.spec.engine.sched;
        let mut rows = summary::summarize_chunk(insts, results, lyap, more, set);
        if self.n <= DENSE_LIMIT && !self.spec.map {
            self.phases.time(Phase::Dense, || {
                summary::add_dense_lines(
                    engine,
                    insts,
                    results,
                    &mut rows,
                    sched.total_revs(),
                    sched.steps_per_rev,
                )
            })?;
        }
        g.attractors.extend(identify_attractors(
            insts,
            results,
            &mut rows,
            self.n_ic as usize,
        ));
        for (k, (r, res)) in rows.iter().zip(results).enumerate() {
            let idx = start + k as u64;
            let first_of_speed = idx.is_multiple_of(self.per_speed);
            let pick = first_of_speed && (idx / self.per_speed).is_multiple_of(self.stride);
            if pick && res.status.is_ok() {
                picks.push((
                    insts[k].clone(),
                    *res.samples.last().expect("ok has samples"),
                ));
            }
            // A double section where the class changes from the previous speed (a regime's
            // first) and at the waterfall's speeds (inside long regimes), so that every regime
            // wider than the stride has one near its middle.
            if first_of_speed && !self.spec.map {
                let changed = g.last_motion != Some(r.motion);
                g.last_motion = Some(r.motion);
                if (changed || pick) && res.status.is_ok() && !res.samples.is_empty() {
                    g.sections
                        .push(section_of(&insts[k], r, &res.samples, sched.transient_revs));
                }
            }
            let label = if self.n_ic > 1 {
                format!("A{} {}", r.attractor, r.motion.label())
            } else {
                r.motion.label()
            };
            if !self.spec.map {
                g.diagram.extend(diagram_points(
                    (r.omega, r.pieces),
                    &res.samples,
                    self.spec.diagram,
                    self.thin,
                    &label,
                ));
            }
        }
        g.summaries.extend(rows);
        Ok(())
    }
}

/// The diagram's points of one instance: its last 1/`thin` samples, consecutive so that every
/// piece of a k-piece set keeps its samples (a stride that k divides would leave one piece),
/// each with its piece (`diagram_pieces`, over the whole record).
fn diagram_points(
    (omega, pieces): (f64, u32),
    samples: &[State<f64>],
    coord: usize,
    thin: usize,
    label: &str,
) -> Vec<DiagramPoint> {
    let values: Vec<f64> = samples.iter().map(|s| s[coord] * 1e6).collect();
    let of = pieces.min(u8::MAX as u32) as u8;
    let pieces = diagram_pieces(&values, pieces);
    let from = values.len() - values.len().div_ceil(thin.max(1));
    values[from..]
        .iter()
        .zip(&pieces[from..])
        .map(|(&value, &piece)| DiagramPoint {
            omega,
            value,
            label: label.to_string(),
            piece,
            of,
        })
        .collect()
}

/// What one completed part of a pass keeps for the final files (its samples are beside it),
/// and what the assembly gathers from all of them.
#[derive(Default, Serialize, Deserialize)]
pub struct PartData {
    summaries: Vec<Summary>,
    diagram: Vec<DiagramPoint>,
    attractors: Vec<AttractorRow>,
    /// The dense spectra of this part's waterfall picks, (ω, lines).
    waterfall: Vec<(f64, Vec<Line>)>,
    stats: StepStats,
    failures: Vec<Failure>,
    samples: u64,
    /// Double sections of instance 0 at some speeds, for the report (`Pass::analyze` says
    /// which); empty in a checkpoint written before they were kept.
    #[serde(default)]
    sections: Vec<SectionData>,
    /// The class of the last speed analysed (not saved: each part starts afresh).
    #[serde(skip)]
    last_motion: Option<Motion>,
}

impl PartData {
    /// Appends the next part's (in instance order).
    fn extend(&mut self, d: PartData) {
        self.summaries.extend(d.summaries);
        self.diagram.extend(d.diagram);
        self.attractors.extend(d.attractors);
        self.waterfall.extend(d.waterfall);
        self.stats += d.stats;
        self.failures.extend(d.failures);
        self.samples += d.samples;
        self.sections.extend(d.sections);
    }
}

/// Every setting that changes a pass's results: what a checkpoint and a shard belong to, so
/// that resume and merge refuse another run's parts, naming the field that differs. The
/// backend is not in it: parts computed on different backends may be combined (and are listed
/// in run.json's `computed_by`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunKey {
    pub config: Config,
    pub method: Method,
    pub precision: Precision,
    pub schedule: Schedule,
    pub tolerances: Option<Tolerances>,
    pub speeds: SpeedGrid,
    pub parameters: Vec<ParamSweep>,
    pub initial_conditions: Vec<State<f64>>,
    pub analysis: Option<AnalysisSettings>,
    pub diagram: usize,
    pub map: bool,
}

impl RunKey {
    pub fn of(
        cfg: &Config,
        spec: &SweepSpec,
        precision: Precision,
        analysis: Option<AnalysisSettings>,
    ) -> RunKey {
        RunKey {
            config: cfg.clone(),
            method: spec.engine.method,
            precision,
            schedule: spec.engine.sched,
            tolerances: (spec.engine.method == Method::Adaptive).then_some(spec.engine.tol),
            speeds: spec.speeds.clone(),
            parameters: spec.params.clone(),
            initial_conditions: spec.ics.clone(),
            analysis,
            diagram: spec.diagram,
            map: spec.map,
        }
    }

    /// The run as a spec (for merge): its engine settings are the key's, its output `out`.
    pub fn spec(&self, out: PathBuf, force: bool, quiet: bool) -> SweepSpec {
        let engine = crate::engine::backend::EngineSpec {
            backend: crate::engine::backend::BackendChoice::Cpu,
            method: self.method,
            precision: Some(self.precision),
            sched: self.schedule,
            tol: self.tolerances.unwrap_or(Tolerances::DEFAULT),
            dispatch_steps: None,
            devices: None,
        };
        let lyap = self
            .analysis
            .map_or((0, 0), |a| (a.lyapunov_revs, a.max_revs));
        let mut spec = SweepSpec::analysed(
            self.speeds.clone(),
            self.initial_conditions.clone(),
            self.parameters.clone(),
            engine,
            lyap,
            out,
            quiet,
        );
        spec.lyapunov_revs = self.analysis.map(|a| a.lyapunov_revs);
        spec.diagram = self.diagram;
        spec.map = self.map;
        spec.force = force;
        spec
    }
}

/// One shard of a merged run, for run.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShardRecord {
    pub shard: Shard,
    pub folder: PathBuf,
    pub command: Vec<String>,
    pub backend: BackendInfo,
    pub wall_time_s: f64,
}

/// Instances computed on one backend, for run.json when more than one computed the run.
#[derive(Clone, Debug, Serialize)]
pub struct PartBackend {
    pub backend: String,
    pub instances: u64,
}

/// What each backend computed of a run, from its parts in turn.
#[derive(Default)]
pub struct BackendTally(Vec<PartBackend>);

impl BackendTally {
    pub fn add<T>(&mut self, part: &Part<T>) {
        let n = part.end - part.start;
        match self.0.iter_mut().find(|b| b.backend == part.backend) {
            Some(b) => b.instances += n,
            None => self.0.push(PartBackend {
                backend: part.backend.clone(),
                instances: n,
            }),
        }
    }

    /// run.json's `computed_by`: empty when one backend computed everything.
    pub fn computed_by(self) -> Vec<PartBackend> {
        if self.0.len() < 2 { Vec::new() } else { self.0 }
    }
}

/// Claims `spec.out` for this run: a resumed run's folder as it is, any other as prepare_dir
/// does (refusing another run's files unless --force).
pub fn claim_out(spec: &SweepSpec) -> Result<()> {
    if spec.resume {
        atomic::prepare_dir_resume(&spec.out)
    } else {
        atomic::prepare_dir(&spec.out, spec.force)
    }
}

/// What a shard leaves beside its parts for merge: how it ran.
const SHARD_RECORD: &str = "shard.json";

/// The command line as a shell would read it back, with --resume added.
fn resume_command(command: &[String]) -> String {
    let mut words = command.to_vec();
    if !command.iter().any(|a| a == "--resume") {
        words.push("--resume".into());
    }
    shell_words(&words)
}

/// Options that say only where or how a run ran, not what it computes: the pages' command
/// leaves them out, so that a resumed, re-chunked, sharded or Parquet run writes the pages of the
/// plain run. The first group takes a value.
const HOW_IT_RAN: [&[&str]; 2] = [
    &[
        "--out",
        "--shard",
        "--chunk",
        "--format",
        "--devices",
        "--dispatch-steps",
    ],
    &["--resume", "--force", "--quiet"],
];

/// The command that reproduces the run's results, for the pages: the user's command (a shard's,
/// for merged shards) as `gpusweep …` without the options of HOW_IT_RAN.
pub fn reproduce_command(command: &[String], shards: &[ShardRecord]) -> String {
    let command = shards.first().map_or(command, |s| &s.command[..]);
    let mut words = vec!["gpusweep".to_string()];
    let mut args = command.iter().skip(1);
    while let Some(a) = args.next() {
        let name = a.split('=').next().unwrap_or(a);
        if HOW_IT_RAN[0].contains(&name) {
            if !a.contains('=') {
                args.next();
            }
        } else if !HOW_IT_RAN[1].contains(&a.as_str()) {
            words.push(a.clone());
        }
    }
    shell_words(&words)
}

/// The command line as a shell would read it back.
pub fn shell_words(command: &[String]) -> String {
    let quote = |a: &String| {
        if a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_=:.,/+@".contains(c))
        {
            a.clone()
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        }
    };
    command.iter().map(quote).collect::<Vec<_>>().join(" ")
}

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

/// What each engine's parts record as their backend (with several devices, which device).
pub fn part_backends(engines: &[&mut dyn Engine]) -> Vec<String> {
    let several = engines.len() > 1;
    engines
        .iter()
        .enumerate()
        .map(|(k, e)| {
            if several {
                format!("{} [device {k}]", e.info().describe())
            } else {
                e.info().describe()
            }
        })
        .collect()
}

/// What is done with one chunk: (the engine, its index, the chunk's instances).
pub type ChunkWork<'a> = dyn Fn(&mut dyn Engine, usize, Range<u64>) -> Result<()> + Sync + 'a;

/// Runs `work(engine, k, chunk)` over the chunks `todo`: in order on one engine, or on a
/// thread per engine, each taking the next chunk from a shared queue (--devices); the first
/// error stops every engine before its next chunk and is returned.
pub fn run_chunks(
    engines: &mut [&mut dyn Engine],
    todo: Vec<Range<u64>>,
    work: &ChunkWork,
) -> Result<()> {
    if let [engine] = engines {
        return todo.into_iter().try_for_each(|r| work(&mut **engine, 0, r));
    }
    let queue = std::sync::Mutex::new(todo.into_iter());
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|sc| {
        let handles: Vec<_> = engines
            .iter_mut()
            .enumerate()
            .map(|(k, engine)| {
                let (queue, failed) = (&queue, &failed);
                sc.spawn(move || -> Result<()> {
                    while !failed.load(std::sync::atomic::Ordering::Relaxed) {
                        let Some(r) = queue.lock().unwrap().next() else {
                            break;
                        };
                        if let Err(e) = work(&mut **engine, k, r) {
                            failed.store(true, std::sync::atomic::Ordering::Relaxed);
                            return Err(e);
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        let mut first = Ok(());
        for h in handles {
            let r = h.join().expect("a device's worker thread panicked");
            if first.is_ok() {
                first = r;
            }
        }
        first
    })
}

/// `missing` cut into chunks of at most `chunk` instances (a multiple of the unit).
pub fn chunks(missing: Vec<Range<u64>>, chunk: u64) -> Vec<Range<u64>> {
    missing
        .into_iter()
        .flat_map(|r| {
            (r.start..r.end)
                .step_by(chunk as usize)
                .map(move |a| a..(a + chunk).min(r.end))
        })
        .collect()
}

/// The error of a run that stops with `cp` kept: why, how much is kept, how to resume.
fn stopped(why: String, cp: &Checkpoint, mine: &Range<u64>, command: &[String]) -> Error {
    let done = cp.done_in(mine);
    Error::Stopped(format!(
        "{why}\n  {done} of {} instances are kept in the checkpoint {}; finish the run with:\n  {}",
        mine.end - mine.start,
        cp.dir.display(),
        resume_command(command)
    ))
}

/// Between chunks: a SIGINT or SIGTERM stops the run here, with every completed part kept.
pub fn checkpoint_boundary(cp: &Checkpoint, mine: &Range<u64>, command: &[String]) -> Result<()> {
    match super::stop::requested() {
        Some(signal) => Err(stopped(
            format!("stopped by {signal} at a chunk boundary"),
            cp,
            mine,
            command,
        )),
        None => Ok(()),
    }
}

/// A chunk that failed (a device lost, a map error): the error, with the checkpoint kept.
pub fn failed_mid_run(
    e: Error,
    info: &BackendInfo,
    cp: &Checkpoint,
    mine: &Range<u64>,
    command: &[String],
) -> Error {
    if let Some(signal) = super::stop::requested() {
        return stopped(
            format!(
                "stopped by {signal} inside a chunk (its instances are computed again on resume)"
            ),
            cp,
            mine,
            command,
        );
    }
    let hint = if info.kind == "gpu" {
        " (add --backend cpu to finish on the CPU)"
    } else {
        ""
    };
    stopped(format!("{e}{hint}"), cp, mine, command)
}

/// Records a finished shard beside its parts (what merge reads) and says how to merge.
pub fn finish_shard(
    cp: &Checkpoint,
    s: Shard,
    spec: &SweepSpec,
    command: Vec<String>,
    backend: BackendInfo,
    started: Instant,
    instances: u64,
) -> Result<ShardRecord> {
    let record = ShardRecord {
        shard: s,
        folder: spec.out.clone(),
        command,
        backend,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let text = serde_json::to_string_pretty(&record).expect("serialises") + "\n";
    let mut f = atomic::AtomicFile::create(&cp.dir, SHARD_RECORD)?;
    f.write_str(&text)?;
    f.commit_unlisted()?;
    if !spec.quiet {
        eprintln!(
            "gpusweep: shard {} done ({instances} instances); combine the shards with: gpusweep \
                merge SHARD_FOLDERS… --out DIR",
            s.label()
        );
    }
    Ok(record)
}

/// The sample table being assembled: poincare.csv or poincare.parquet.
enum SampleTable {
    Csv(PoincareWriter),
    // Boxed: the Parquet writer's column buffers make it several times the CSV writer's size.
    Parquet(Box<SamplesParquet>),
}

impl SampleTable {
    fn write_instance(
        &mut self,
        omega: f64,
        ic: u32,
        cell: u32,
        samples: &[State<f64>],
        sched: &Schedule,
    ) -> Result<()> {
        match self {
            SampleTable::Csv(w) => w.write_instance(omega, ic, cell, samples, sched),
            SampleTable::Parquet(w) => w.write_instance(omega, ic, cell, samples, sched),
        }
    }

    fn commit(self) -> Result<PathBuf> {
        match self {
            SampleTable::Csv(w) => w.commit(),
            SampleTable::Parquet(w) => (*w).commit(),
        }
    }
}

/// Reads a shard's record (merge).
pub fn read_shard_record(cp: &Checkpoint) -> Result<ShardRecord> {
    let path = cp.dir.join(SHARD_RECORD);
    let text = std::fs::read_to_string(&path).map_err(|_| {
        Error::arg(
            "merge",
            format!(
                "{} is not a finished shard (no {SHARD_RECORD}): finish it \
            with its command and --resume",
                cp.dir.parent().unwrap_or(&cp.dir).display()
            ),
        )
    })?;
    serde_json::from_str(&text)
        .map_err(|e| Error::arg(path.display().to_string(), format!("unreadable: {e}")))
}

/// Writes the final files of a pass from the parts of `cps` (one checkpoint, or every shard's
/// in shard order), which together cover every instance.
pub fn assemble(
    pass: &Pass,
    cps: &[&Checkpoint],
    info: BackendInfo,
    command: Vec<String>,
    shards: Vec<ShardRecord>,
    started: Instant,
) -> Result<SweepOutcome> {
    pass.phases
        .time(Phase::Samples, || assemble_parts(pass, cps))
        .and_then(|(g, files, computed_by)| {
            finish_pass(pass, g, info, command, started, files, shards, computed_by)
        })
}

/// Reads every part of `cps`: the samples into poincare.csv (or .parquet), the rest gathered.
fn assemble_parts(
    pass: &Pass,
    cps: &[&Checkpoint],
) -> Result<(PartData, Vec<PathBuf>, Vec<PartBackend>)> {
    let spec = pass.spec;
    let sched = spec.engine.sched;
    let mut writer =
        match (spec.map, pass.format) {
            (true, _) => None,
            (false, Format::Parquet) => Some(SampleTable::Parquet(Box::new(
                SamplesParquet::create(&spec.out, pass.precision, pass.columns.clone())?,
            ))),
            (false, _) => Some(SampleTable::Csv(PoincareWriter::create(
                &spec.out,
                pass.precision,
                pass.columns.clone(),
            )?)),
        };
    let mut g = PartData::default();
    let mut backends = BackendTally::default();
    // run.json's counts are what is assembled here, each part held to its own record.
    let (mut instances, mut rows) = (0u64, 0u64);
    for cp in cps {
        for r in cp.done() {
            let (mut got, mut got_rows) = (0u64, 0u64);
            for s in cp.samples(&r)? {
                let s = s?;
                got += 1;
                got_rows += s.samples.len() as u64;
                if let Some(w) = &mut writer {
                    w.write_instance(s.omega, s.ic, s.cell, &s.samples, &sched)?;
                }
            }
            let part: Part<PartData> = cp.part(&r)?;
            // A map keeps no samples; an analysed pass keeps one summary row per instance.
            let want = r.end - r.start;
            let held = match (spec.map, pass.analysis.is_some()) {
                (false, _) => got,
                (true, true) => part.data.summaries.len() as u64,
                (true, false) => want,
            };
            if held != want || got_rows != part.data.samples {
                return Err(Error::arg(
                    cp.dir
                        .join(crate::report::parts::name(&r, "samples"))
                        .display()
                        .to_string(),
                    format!(
                        "damaged: it holds {held} instances and {got_rows} samples, its part \
                            records {want} and {}",
                        part.data.samples
                    ),
                ));
            }
            instances += held;
            rows += got_rows;
            backends.add(&part);
            g.extend(part.data);
        }
    }
    if instances != pass.n {
        return Err(Error::arg(
            "checkpoint",
            format!(
                "the parts hold {instances} of the run's {} instances",
                pass.n
            ),
        ));
    }
    g.samples = rows;
    let files = match writer {
        Some(w) => vec![w.commit()?],
        None => Vec::new(),
    };
    Ok((g, files, backends.computed_by()))
}

/// The run description at the head of regimes.md and index.html. The regime table follows the
/// first initial condition of the first parameter cell, so the line says which those are.
fn context_line(spec: &SweepSpec, info: &BackendInfo, precision: Precision) -> String {
    let (s, e) = (&spec.speeds, &spec.engine);
    let lower = |v: &dyn std::fmt::Debug| format!("{v:?}").to_lowercase();
    format!(
        "gpusweep {} on {}: speeds {}:{}:{} rad/s, {}{}, method {}, precision {}, {} steps/rev, \
            {} transient + {} recorded revolutions, λ1 from {} revolutions.",
        env!("CARGO_PKG_VERSION"),
        info.describe(),
        s.lo,
        s.hi,
        s.step,
        ic_description(&spec.ics),
        cell_description(spec),
        lower(&e.method),
        lower(&precision),
        e.sched.steps_per_rev,
        e.sched.transient_revs,
        e.sched.record_revs,
        spec.lyapunov_revs.unwrap_or(0)
    )
}

/// "initial condition: rest", or for several, which one the regime table follows and its
/// non-zero coordinates (SI).
fn ic_description(ics: &[State<f64>]) -> String {
    let state = |s: &State<f64>| {
        let set: Vec<String> = s
            .iter()
            .zip(eq::STATE_COLUMNS)
            .enumerate()
            .filter(|(_, (v, _))| **v != 0.0)
            .map(|(i, (v, c))| {
                // Displacements in μm, velocities in mm/s (the names without their SI suffix).
                let (name, f, unit) = if i < 6 {
                    (c.trim_end_matches("_m"), 1e6, "μm")
                } else {
                    (c.trim_end_matches("_m_s"), 1e3, "mm/s")
                };
                format!("{name} = {} {unit}", crate::report::units::number(v * f))
            })
            .collect();
        if set.is_empty() {
            "rest".to_string()
        } else {
            set.join(", ")
        }
    };
    match ics {
        [one] => format!("initial condition: {}", state(one)),
        _ => format!(
            "{} initial conditions; the regime table follows the first ({}), attractors.csv \
                lists what each reaches",
            ics.len(),
            state(&ics[0])
        ),
    }
}

/// Empty without --param; else which parameter cell the regime table follows.
fn cell_description(spec: &SweepSpec) -> String {
    if spec.params.is_empty() {
        return String::new();
    }
    let values: Vec<String> = spec
        .params
        .iter()
        .zip(spec.cells_values(0))
        .map(|(p, v)| format!("{} = {v:e}", p.column()))
        .collect();
    format!(
        ", parameter cell 0 of {} ({})",
        spec.cell_count(),
        values.join(", ")
    )
}

/// Writes the analysis outputs of a pass: summary, attractors, regimes, diagram, waterfall.
fn write_analysis(
    pass: &Pass,
    g: &PartData,
    context: &str,
    files: &mut Vec<PathBuf>,
) -> Result<(Vec<Regime>, Vec<Transition>)> {
    let (cfg, out, ph) = (pass.cfg, &pass.spec.out, &*pass.phases);
    let (reg, tr) = ph.time(Phase::Samples, || -> Result<_> {
        let (header, rows) = csv::summary_table(&g.summaries, &pass.columns);
        files.push(columnar::write_as(
            out,
            "summary",
            pass.format,
            &header,
            rows,
        )?);
        files.push(csv::write_attractors(out, &g.attractors, &pass.columns)?);
        let (reg, tr) = regimes(&points_of(&g.summaries));
        files.push(csv::write_regimes(out, &reg)?);
        files.push(csv::write_waterfall(out, &g.waterfall)?);
        Ok((reg, tr))
    })?;
    let sections = ph.time(Phase::Plots, || {
        write_double_sections(out, &reg, &g.sections)
    })?;
    files.push(ph.time(Phase::Pages, || {
        write_regimes_md(out, context, &reg, &tr, !sections.is_empty())
    })?);
    files.extend(sections);
    ph.time(Phase::Plots, || -> Result<()> {
        files.extend(write_bifurcation(out, &g.diagram, pass.spec.diagram)?);
        files.extend(write_waterfall_plot(
            out,
            &g.waterfall,
            cfg.bearing.n_b as f64 * cfg.cage_ratio(),
            (pass.stride, pass.spec.speeds.count as u64),
        )?);
        Ok(())
    })?;
    Ok((reg, tr))
}

#[allow(
    clippy::too_many_arguments,
    reason = "the pass and everything run.json records of how it ran (backend, command, start, shards, backends)"
)]
fn finish_pass(
    pass: &Pass,
    mut g: PartData,
    info: BackendInfo,
    command: Vec<String>,
    started: Instant,
    mut files: Vec<PathBuf>,
    shards: Vec<ShardRecord>,
    computed_by: Vec<PartBackend>,
) -> Result<SweepOutcome> {
    let spec = pass.spec;
    let out_of_range = g
        .summaries
        .iter()
        .filter(|r| r.motion == Motion::OutOfRange)
        .count();
    let context = pass.analysis.map(|_| {
        let mut c = context_line(spec, &info, pass.precision);
        if out_of_range > 0 {
            c += &format!(
                " {out_of_range} of {} instances left the model's range (a peak ball deflection \
                    above {} % of the ball radius, where the Hertz law no longer holds, or a \
                    displacement above {} mm): they are reported as outside-model-range, not \
                    classified.",
                g.summaries.len(),
                MODEL_RANGE.deflection_per_radius * 100.0,
                MODEL_RANGE.displacement_m * 1e3
            );
        }
        let mut why: Vec<(&'static str, usize)> = Vec::new();
        for r in g
            .summaries
            .iter()
            .filter(|r| r.motion == Motion::Undetermined)
        {
            let l = r.decided_by.label();
            match why.iter_mut().find(|(k, _)| *k == l) {
                Some((_, n)) => *n += 1,
                None => why.push((l, 1)),
            }
        }
        if !why.is_empty() {
            let total: usize = why.iter().map(|w| w.1).sum();
            let list: Vec<String> = why.iter().map(|(k, n)| format!("{n} {k}")).collect();
            c += &format!(
                " {total} of {} instances are undetermined: their tests disagree or stay within \
                    their errors after the longest run ({}; decided_by in summary.csv).",
                g.summaries.len(),
                list.join(", ")
            );
        }
        c
    });
    let command_line = reproduce_command(&command, &shards);
    let config = config_differences(pass.cfg);
    let (regimes, bifurcations) = match context.as_ref().filter(|_| !spec.map) {
        Some(c) => {
            let md = format!(
                "{c}\n\nCommand: `{command_line}`\n\nConfiguration: {}",
                config_sentence(&config)
            );
            write_analysis(pass, &g, &md, &mut files)?
        }
        None => (Vec::new(), Vec::new()),
    };
    let mut record = pass.record(info, command, started);
    record.instances_failed = g.failures.len() as u64;
    record.samples_written = g.samples;
    record.step_stats = g.stats;
    record.failures = std::mem::take(&mut g.failures);
    (
        record.regimes,
        record.bifurcations,
        record.shards,
        record.computed_by,
    ) = (regimes, bifurcations, shards, computed_by);
    // run.json goes last, with every phase's time; the report links it.
    let run_json = spec.out.join("run.json");
    files.push(run_json.clone());
    if let Some(context) = context.as_ref().filter(|_| !spec.map) {
        let speeds = points_of(&g.summaries);
        let coord = eq::STATE_COLUMNS[spec.diagram].trim_end_matches("_m");
        let report = Report {
            diagram: &g.diagram,
            diagram_coord: coord,
            speeds: &speeds,
            context,
            command: &command_line,
            config: &config,
            regimes: &record.regimes,
            transitions: &record.bifurcations,
            attractors: &g.attractors,
            basins: &[],
            files: &files,
        };
        let page = pass
            .phases
            .time(Phase::Pages, || write_report(&spec.out, &report))?;
        files.push(page);
    }
    record.phases = pass.phases.record();
    // The wall time includes the pages, as the phases do.
    record.wall_time_s = started.elapsed().as_secs_f64();
    record.device_busy_share = record.backend.device_busy_s.map(|b| b / record.wall_time_s);
    let written = atomic::write_json(&spec.out, "run.json", &record)?;
    debug_assert_eq!(written, run_json);
    Ok(SweepOutcome {
        record,
        files,
        summaries: g.summaries,
        diagram: g.diagram,
        attractors: g.attractors,
        context,
        shard_only: false,
    })
}

impl Pass<'_> {
    /// run.json's provenance and settings, with no results yet.
    fn record(&self, info: BackendInfo, command: Vec<String>, started: Instant) -> RunRecord {
        let spec = self.spec;
        let wall_time_s = started.elapsed().as_secs_f64();
        RunRecord {
            program: "gpusweep",
            version: env!("CARGO_PKG_VERSION"),
            git_commit: Some(env!("GPUSWEEP_GIT_COMMIT")).filter(|s| !s.is_empty()),
            command,
            config: self.cfg.clone(),
            method: spec.engine.method,
            precision: self.precision,
            device_busy_share: info.device_busy_s.map(|b| b / wall_time_s),
            backend: info,
            schedule: spec.engine.sched,
            tolerances: (spec.engine.method == Method::Adaptive).then_some(spec.engine.tol),
            speeds: spec.speeds.clone(),
            format: self.format,
            parameters: spec.params.clone(),
            initial_conditions: spec.ics.clone(),
            instances: self.n,
            instances_failed: 0,
            samples_written: 0,
            step_stats: StepStats::default(),
            wall_time_s,
            phases: Vec::new(),
            failures: Vec::new(),
            analysis: self.analysis,
            regimes: Vec::new(),
            bifurcations: Vec::new(),
            shards: Vec::new(),
            computed_by: Vec::new(),
        }
    }
}

/// The double section of `inst`'s record `samples` (the first at revolution `first_rev`).
fn section_of(inst: &Instance, r: &Summary, samples: &[State<f64>], first_rev: u64) -> SectionData {
    let skip = samples.len().saturating_sub(SECTION_SAMPLES);
    SectionData {
        omega: r.omega,
        motion: r.motion.label(),
        period: r.motion.period(),
        points: samples
            .iter()
            .enumerate()
            .skip(skip)
            .map(|(n, s)| {
                let psi = ball_pass_phase(inst, first_rev + n as u64) / std::f64::consts::TAU;
                (psi as f32, (s[eq::XP] * 1e6) as f32)
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thinned_diagram_keeps_every_piece_of_a_set() {
        // Period-2 samples, 101 of them: a stride of 2 would keep one of the two pieces.
        let samples: Vec<State<f64>> = (0..101)
            .map(|n| {
                let mut s = [0.0; eq::DIM];
                s[eq::XP] = if n % 2 == 0 { 3e-6 } else { -3e-6 } + 1e-9 * n as f64;
                s
            })
            .collect();
        let pts = diagram_points((2050.0, 2), &samples, eq::XP, 2, "period-2");
        assert_eq!(pts.len(), 51, "the last half");
        assert!(pts.iter().all(|p| p.of == 2 && p.omega == 2050.0));
        for p in &pts {
            assert_eq!(p.piece, u8::from(p.value > 0.0), "{p:?}");
        }
        let on = |piece| pts.iter().filter(|p| p.piece == piece).count();
        assert_eq!((on(0), on(1)), (25, 26), "both pieces, in turn");
        assert!(
            (pts.last().unwrap().value - 3.1).abs() < 1e-9,
            "the newest sample last"
        );
    }

    #[test]
    fn the_pages_command_leaves_out_how_the_run_ran() {
        let argv = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let whole = argv("./target/release/gpusweep --speeds 1:2:1 --out o --quiet --chunk 4");
        let cut = argv("gpusweep --resume --speeds 1:2:1 --out=p --format parquet --force");
        let want = "gpusweep --speeds 1:2:1";
        assert_eq!(reproduce_command(&whole, &[]), want);
        assert_eq!(reproduce_command(&cut, &[]), want);
        // Merged shards: a shard's command, without its --shard.
        let shard = ShardRecord {
            shard: Shard { index: 1, count: 3 },
            folder: "s1".into(),
            command: argv(
                "gpusweep --speeds 1:2:1 --shard 1/3 --out s1 --ic 0,0,1e-6,0,0,0,0,0,0,0,0,0",
            ),
            backend: BackendInfo::cpu("avx2", "test"),
            wall_time_s: 1.0,
        };
        assert_eq!(
            reproduce_command(&argv("gpusweep merge s0 s1 s2 --out m"), &[shard]),
            "gpusweep --speeds 1:2:1 --ic 0,0,1e-6,0,0,0,0,0,0,0,0,0"
        );
        // A value with spaces is quoted as a shell reads it back.
        assert_eq!(
            reproduce_command(&["g".into(), "--config".into(), "my cfg.toml".into()], &[]),
            "gpusweep --config 'my cfg.toml'"
        );
    }

    #[test]
    fn the_report_names_the_initial_condition_and_cell_its_regimes_follow() {
        assert_eq!(ic_description(&[[0.0; eq::DIM]]), "initial condition: rest");
        let mut a = [0.0; eq::DIM];
        a[eq::XP] = -8e-5;
        a[eq::YP] = 4e-5;
        let b = [1e-6; eq::DIM];
        a[8] = 2e-3;
        assert_eq!(
            ic_description(&[a, b, b]),
            "3 initial conditions; the regime table follows the first (x_p = -80 μm, y_p = 40 \
                μm, vx_p = 2 mm/s), attractors.csv lists what each reaches"
        );
        assert_eq!(
            ic_description(&[a]),
            "initial condition: x_p = -80 μm, y_p = 40 μm, vx_p = 2 mm/s"
        );
        let engine = crate::engine::backend::EngineSpec {
            backend: crate::engine::backend::BackendChoice::Cpu,
            method: Method::Rk4,
            precision: None,
            sched: Schedule {
                steps_per_rev: 256,
                transient_revs: 10,
                record_revs: 10,
            },
            tol: Tolerances::DEFAULT,
            dispatch_steps: None,
            devices: None,
        };
        let sweep = |params| {
            SweepSpec::analysed(
                SpeedGrid::single(2000.0),
                vec![a],
                params,
                engine,
                (20, 20),
                PathBuf::from("out"),
                true,
            )
        };
        assert_eq!(cell_description(&sweep(Vec::new())), "");
        let params = vec![
            ParamSweep {
                key: "gamma".into(),
                values: vec![1e-5, 2e-5],
            },
            ParamSweep {
                key: "e".into(),
                values: vec![3e-5, 5e-5, 7e-5],
            },
        ];
        assert_eq!(
            cell_description(&sweep(params)),
            ", parameter cell 0 of 6 (gamma_m = 1e-5, e_m = 3e-5)"
        );
    }
}
