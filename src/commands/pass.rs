//! One pass over a sweep's ensemble: instances built chunk by chunk (whole speeds per chunk),
//! integrated on the engine, results read back batch by batch, samples streamed to
//! poincare.csv, each chunk analysed as it arrives, then the tables, plots, run.json and the
//! report written.

use super::progress::Progress;
use super::spec::{Cell, Direction, ParamSweep, SpeedGrid, SweepSpec};
use crate::analysis::coexistence::{AttractorRow, identify_attractors};
use crate::analysis::regimes::{Regime, Transition, points_of, regimes};
use crate::analysis::lyapunov::LyapunovEstimate;
use crate::analysis::summary::{self, AnalysisSettings, DENSE_LIMIT, DENSE_REVS, Line, Summary, WATERFALL_SPEEDS};
use crate::engine::backend::{BackendInfo, Engine, Method};
use crate::error::Result;
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Status};
use crate::integrate::reference::Tolerances;
use crate::model::config::Config;
use crate::model::equations::{self as eq, State};
use crate::report::figures::{DiagramPoint, write_bifurcation, write_waterfall_plot};
use crate::report::pages::{Report, write_regimes_md, write_report};
use crate::report::{atomic, csv, samples::PoincareWriter};
use serde::Serialize;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

/// A failed instance, for run.json.
#[derive(Clone, Debug, Serialize)]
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
    /// Model parameters varied per instance (their values are columns of the CSV files).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parameters: Vec<ParamSweep>,
    pub initial_conditions: Vec<State<f64>>,
    pub instances: u64,
    pub instances_failed: u64,
    pub samples_written: u64,
    pub step_stats: StepStats,
    pub wall_time_s: f64,
    /// GPU with timestamp queries: the kernel's device time over the wall time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_busy_share: Option<f64>,
    pub failures: Vec<Failure>,
    pub analysis: Option<AnalysisSettings>,
    pub regimes: Vec<Regime>,
    pub bifurcations: Vec<Transition>,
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
}

/// What the analysis gathers chunk by chunk.
#[derive(Default)]
struct Gathered {
    summaries: Vec<Summary>,
    diagram: Vec<DiagramPoint>,
    attractors: Vec<AttractorRow>,
    /// Instances (with their final states) whose dense spectra make the waterfall.
    picks: Vec<(Instance, State<f64>)>,
    /// The picks' dense spectra, (ω, lines).
    waterfall: Vec<(f64, Vec<Line>)>,
    stats: StepStats,
    failures: Vec<Failure>,
}

/// The fixed facts of one pass.
struct Pass<'a> {
    cfg: &'a Config,
    spec: &'a SweepSpec,
    direction: Option<Direction>,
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
}

impl Pass<'_> {
    /// Instances [start, end) in the order this pass visits them (a down pass from the top).
    fn instances(&self, start: u64, end: u64) -> Vec<Instance> {
        let (n, m) = (self.n, self.per_speed);
        let at = |i: u64| self.spec.instance(self.cfg, &self.cells, i);
        match self.direction {
            Some(Direction::Down) => (start..end).map(|i| at((n - m - (i - i % m)) + i % m)).collect(),
            _ => (start..end).map(at).collect(),
        }
    }

    /// Each chain starts where it ended at the previous speed: the forcing phase is 0 at a whole
    /// revolution, and the cage phase is carried on. A failed chain restarts from its IC.
    fn carry(&self, insts: &mut [Instance], prev: &(Vec<Instance>, Vec<InstanceResult>)) {
        let ratio = self.cfg.cage_ratio();
        let revs = self.spec.engine.sched.total_revs();
        for ((inst, pi), pr) in insts.iter_mut().zip(&prev.0).zip(&prev.1) {
            if let (true, Some(last)) = (pr.status.is_ok(), pr.samples.last()) {
                inst.state0 = *last;
                inst.cage_phase0 = (pi.cage_phase0 + eq::cage_phase_at_rev(ratio, revs)).rem_euclid(std::f64::consts::TAU);
            }
        }
    }

    /// Analyses the batch `insts` (the `start`-th instance of the pass first), given the λ1 of
    /// each and its continued x_p, into `g`.
    #[allow(clippy::too_many_arguments)]
    fn analyze(&self, engine: &mut dyn Engine, set: &AnalysisSettings, insts: &[Instance], results: &[InstanceResult], lyap: &[Option<LyapunovEstimate>], more: &[Vec<f64>], start: u64, g: &mut Gathered) -> Result<()> {
        let sched = self.spec.engine.sched;
        let mut rows = summary::summarize_chunk(insts, results, lyap, more, set);
        if self.n <= DENSE_LIMIT && !self.spec.map {
            summary::add_dense_lines(engine, insts, results, &mut rows, sched.total_revs(), sched.steps_per_rev)?;
        }
        g.attractors.extend(identify_attractors(insts, results, &mut rows, self.n_ic as usize));
        for (k, (r, res)) in rows.iter().zip(results).enumerate() {
            let idx = start + k as u64;
            if idx % self.per_speed == 0 && (idx / self.per_speed) % self.stride == 0 && res.status.is_ok() {
                g.picks.push((insts[k].clone(), *res.samples.last().expect("ok has samples")));
            }
            let label = if self.n_ic > 1 { format!("A{} {}", r.attractor, r.motion.label()) } else { r.motion.label() };
            if !self.spec.map {
                g.diagram.extend(res.samples.iter().step_by(self.thin).map(|s| (r.omega, s[self.spec.diagram] * 1e6, label.clone())));
            }
        }
        g.summaries.extend(rows);
        Ok(())
    }
}

/// Runs one pass of `spec` on `engine` and writes its files into `spec.out`. With a direction,
/// each speed starts from the previous speed's final state.
pub fn run_pass(cfg: &Config, spec: &SweepSpec, command: Vec<String>, direction: Option<Direction>, engine: &mut dyn Engine) -> Result<SweepOutcome> {
    let info = engine.info();
    let precision = engine.precision();
    let estimate = super::estimate::estimate(spec, engine);
    if !spec.quiet {
        eprintln!("{}", estimate.line());
        eprintln!("gpusweep: backend {} ({})", info.describe(), info.reason);
    }
    estimate.check(&spec.out)?;
    atomic::prepare_dir(&spec.out, spec.force)?;
    let started = Instant::now();
    let sched = spec.engine.sched;
    let (n, n_ic, per_speed) = (spec.instance_count(), spec.ics.len() as u64, spec.per_speed());
    let cells = spec.cells(cfg)?;
    let columns = csv::ParamColumns { names: spec.params.iter().map(|p| p.column()).collect(), values: cells.iter().map(|c| c.values.clone()).collect() };
    let pass = Pass {
        cfg,
        spec,
        direction,
        analysis: spec.lyapunov_revs.map(|l| AnalysisSettings { max_revs: spec.lyapunov_max_revs, ..AnalysisSettings::for_precision(precision, l) }),
        cells,
        columns,
        n,
        n_ic,
        per_speed,
        thin: ((n * sched.record_revs as u64) / 2_000_000).max(1) as usize,
        stride: spec.speeds.count.div_ceil(WATERFALL_SPEEDS).max(1) as u64,
    };
    let mut writer = if spec.map { None } else { Some(PoincareWriter::create(&spec.out, precision, pass.columns.clone())?) };
    let progress = Arc::new(AtomicU64::new(0));
    let per_instance = sched.total_revs().max(1) + 2 * spec.lyapunov_revs.unwrap_or(0) as u64;
    let bar = Progress::start(n * per_instance, spec.quiet, progress.clone());
    // Whole speeds per chunk and per batch, so that a speed's initial conditions are grouped
    // together; one speed per chunk when each speed continues from the last. A chunk is what the
    // engine integrates at once (on a GPU: sized to the device); a batch is what is on the host
    // at once (bounded host memory whatever the chunk).
    let whole = |k: usize| ((k as u64 / per_speed) * per_speed).max(per_speed);
    let chunk = if direction.is_some() { per_speed } else { whole(engine.chunk_size()) };
    let batch = whole(engine.batch_size()).min(chunk) as usize;
    let mut g = Gathered::default();
    let mut carried: Option<(Vec<Instance>, Vec<InstanceResult>)> = None;
    let mut start = 0u64;
    while start < n {
        let end = (start + chunk).min(n);
        let mut insts = pass.instances(start, end);
        if let Some(prev) = &carried {
            pass.carry(&mut insts, prev);
        }
        let mut pending = engine.integrate(&insts, &progress)?;
        let batches: Vec<Range<usize>> = (0..insts.len()).step_by(batch).map(|a| a..(a + batch).min(insts.len())).collect();
        // First read: samples written, failures counted, what λ1 needs kept; the batch is dropped.
        let mut inputs = Vec::new();
        let mut kept = Vec::new();
        for r in &batches {
            let results = pending.take(r.clone())?;
            for (inst, res) in insts[r.clone()].iter().zip(&results) {
                g.stats += res.stats;
                if !res.status.is_ok() {
                    g.failures.push(Failure { omega_rad_s: inst.omega, ic: inst.ic, status: res.status });
                }
            }
            if let Some(w) = &mut writer {
                w.write_chunk(&insts[r.clone()], &results, &sched)?;
            }
            if let Some(set) = &pass.analysis {
                inputs.extend(summary::lyapunov_inputs(&insts[r.clone()], &results, set));
            }
            if direction.is_some() {
                kept.extend(results);
            }
        }
        // λ1 for the whole chunk at once (on a GPU, rounds in the kernel), then a second read
        // of each batch for the classes.
        if let Some(set) = &pass.analysis {
            let (lyap, more) = summary::lyapunov_chunk(engine, &insts, &inputs, sched.total_revs(), set, &progress)?;
            for r in &batches {
                let results = pending.take(r.clone())?;
                pass.analyze(engine, set, &insts[r.clone()], &results, &lyap[r.clone()], &more[r.clone()], start + r.start as u64, &mut g)?;
            }
        }
        if direction.is_some() {
            carried = Some((insts, kept));
        }
        start = end;
    }
    if pass.analysis.is_some() && !spec.map {
        g.waterfall = summary::waterfall_spectra(engine, &g.picks, sched.total_revs(), DENSE_REVS, sched.steps_per_rev)?;
    }
    bar.finish();
    // Taken again at the end: a GPU's device-busy time has accumulated by now.
    let info = engine.info();
    let samples_written = writer.as_ref().map_or(0, |w| w.rows);
    let files = match writer {
        Some(w) => vec![w.commit()?],
        None => Vec::new(),
    };
    finish_pass(&pass, g, info, precision, command, samples_written, started, files)
}

/// The run description at the head of regimes.md and index.html.
fn context_line(spec: &SweepSpec, info: &BackendInfo, precision: Precision) -> String {
    let (s, e) = (&spec.speeds, &spec.engine);
    format!(
        "gpusweep {} on {}: speeds {}:{}:{} rad/s, initial condition 0, method {:?}, precision {:?}, {} steps/rev, {} transient + {} recorded revolutions, λ1 from {} revolutions.",
        env!("CARGO_PKG_VERSION"),
        info.describe(),
        s.lo,
        s.hi,
        s.step,
        e.method,
        precision,
        e.sched.steps_per_rev,
        e.sched.transient_revs,
        e.sched.record_revs,
        spec.lyapunov_revs.unwrap_or(0)
    )
}

/// Writes the analysis outputs of a pass: summary, attractors, regimes, diagram, waterfall.
fn write_analysis(pass: &Pass, g: &Gathered, context: &str, files: &mut Vec<PathBuf>) -> Result<(Vec<Regime>, Vec<Transition>)> {
    let (cfg, out) = (pass.cfg, &pass.spec.out);
    files.push(csv::write_summary(out, &g.summaries, &pass.columns)?);
    files.push(csv::write_attractors(out, &g.attractors, &pass.columns)?);
    let (reg, tr) = regimes(&points_of(&g.summaries));
    files.push(csv::write_regimes(out, &reg)?);
    files.push(write_regimes_md(out, context, &reg, &tr)?);
    files.extend(write_bifurcation(out, &g.diagram, pass.spec.diagram)?);
    files.push(csv::write_waterfall(out, &g.waterfall)?);
    files.extend(write_waterfall_plot(out, &g.waterfall, cfg.bearing.n_b as f64 * cfg.cage_ratio())?);
    Ok((reg, tr))
}

#[allow(clippy::too_many_arguments)]
fn finish_pass(
    pass: &Pass,
    g: Gathered,
    info: BackendInfo,
    precision: Precision,
    command: Vec<String>,
    samples_written: u64,
    started: Instant,
    mut files: Vec<PathBuf>,
) -> Result<SweepOutcome> {
    let spec = pass.spec;
    let context = pass.analysis.map(|_| context_line(spec, &info, precision));
    let (regimes, bifurcations) = match context.as_ref().filter(|_| !spec.map) {
        Some(c) => write_analysis(pass, &g, c, &mut files)?,
        None => (Vec::new(), Vec::new()),
    };
    let wall_time_s = started.elapsed().as_secs_f64();
    let device_busy_share = info.device_busy_s.map(|b| b / wall_time_s);
    let record = RunRecord {
        program: "gpusweep",
        version: env!("CARGO_PKG_VERSION"),
        git_commit: Some(env!("GPUSWEEP_GIT_COMMIT")).filter(|s| !s.is_empty()),
        command,
        config: pass.cfg.clone(),
        method: spec.engine.method,
        precision,
        backend: info,
        schedule: spec.engine.sched,
        tolerances: (spec.engine.method == Method::Adaptive).then_some(spec.engine.tol),
        speeds: spec.speeds.clone(),
        parameters: spec.params.clone(),
        initial_conditions: spec.ics.clone(),
        instances: pass.n,
        instances_failed: g.failures.len() as u64,
        samples_written,
        step_stats: g.stats,
        wall_time_s,
        device_busy_share,
        failures: g.failures,
        analysis: pass.analysis,
        regimes,
        bifurcations,
    };
    files.push(atomic::write_json(&spec.out, "run.json", &record)?);
    if let Some(context) = context.as_ref().filter(|_| !spec.map) {
        let report = Report { context, regimes: &record.regimes, transitions: &record.bifurcations, attractors: &g.attractors, basins: &[], files: &files };
        files.push(write_report(&spec.out, &report)?);
    }
    Ok(SweepOutcome { record, files, summaries: g.summaries, diagram: g.diagram, attractors: g.attractors, context })
}
