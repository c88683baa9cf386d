//! The final files of a pass, assembled from the checkpoint's parts: poincare.csv (or
//! .parquet), the tables, the plots, run.json and the report.

use super::pass::{PartData, Pass};
use super::phases::Phase;
use super::record::{BackendTally, PartBackend, RunRecord, ShardRecord};
use super::resume::reproduce_command;
use super::spec::SweepSpec;
use crate::analysis::classify::Motion;
use crate::analysis::coexistence::AttractorRow;
use crate::analysis::regimes::{Regime, Transition, points_of, regimes};
use crate::analysis::summary::MODEL_RANGE;
use crate::analysis::summary::Summary;
use crate::engine::backend::{BackendInfo, Method};
use crate::error::{Error, Result};
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Precision, Schedule};
use crate::model::equations::{self as eq, State};
use crate::report::columnar::{self, Format, SamplesParquet};
use crate::report::figures::DiagramPoint;
use crate::report::figures::{write_bifurcation, write_double_sections, write_waterfall_plot};
use crate::report::pages::{
    Report, config_differences, config_sentence, write_regimes_md, write_report,
};
use crate::report::parts::{Checkpoint, InstanceSamples, Part};
use crate::report::samples::{PoincareWriter, SampleColumns};
use crate::report::table::{md_code, md_text};
use crate::report::{atomic, csv};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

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
    /// Every sample, in poincare.csv's order, where the spec asked to keep them
    /// (`SweepSpec::keep_samples`).
    pub samples: Option<SampleColumns>,
}

/// The sample table being assembled: poincare.csv or poincare.parquet.
enum SampleTable {
    Csv(PoincareWriter),
    // Boxed: the Parquet writer's column buffers make it several times the CSV writer's size.
    Parquet(Box<SamplesParquet>),
}

/// Sample rows read before they are formatted and written: instances are gathered until they
/// hold this many (an instance is never split across batches), so the text and samples held at
/// once stay near 1.6 MB whatever the shape (commands::estimate counts them).
pub const BATCH_ROWS: usize = 4096;
/// Rows formatted as one piece of work.
const PIECE_ROWS: usize = 512;

impl SampleTable {
    /// Writes the rows of `batch`, in its order: on CSV, BATCH_ROWS rows at a time formatted in
    /// pieces on every core.
    fn write_batch(&mut self, batch: &[InstanceSamples], sched: &Schedule) -> Result<()> {
        match self {
            SampleTable::Csv(w) => {
                let pieces: Vec<(&InstanceSamples, usize, usize)> = batch
                    .iter()
                    .flat_map(|s| {
                        let n = s.samples.len();
                        (0..n)
                            .step_by(PIECE_ROWS)
                            .map(move |a| (s, a, (a + PIECE_ROWS).min(n)))
                    })
                    .collect();
                for window in pieces.chunks(BATCH_ROWS / PIECE_ROWS) {
                    let texts: Vec<String> = window
                        .par_iter()
                        .map(|&(s, a, b)| {
                            w.rows_text(s.omega, s.ic, s.cell, a, &s.samples[a..b], sched)
                        })
                        .collect();
                    for (t, &(_, a, b)) in texts.iter().zip(window) {
                        w.write_rows(t, (b - a) as u64)?;
                    }
                }
                Ok(())
            }
            SampleTable::Parquet(w) => batch
                .iter()
                .try_for_each(|s| w.write_instance(s.omega, s.ic, s.cell, &s.samples, sched)),
        }
    }

    fn commit(self) -> Result<PathBuf> {
        match self {
            SampleTable::Csv(w) => w.commit(),
            SampleTable::Parquet(w) => (*w).commit(),
        }
    }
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
        .and_then(|(g, files, computed_by, kept)| {
            let mut out = finish_pass(pass, g, info, command, started, files, shards, computed_by)?;
            out.samples = kept;
            Ok(out)
        })
}

/// What `assemble_parts` gathers: the parts' data, the sample file, the backends that computed
/// the parts, and the samples themselves where the spec keeps them.
type Assembled = (
    PartData,
    Vec<PathBuf>,
    Vec<PartBackend>,
    Option<SampleColumns>,
);

/// Reads every part of `cps`: the samples into poincare.csv (or .parquet), the rest gathered.
fn assemble_parts(pass: &Pass, cps: &[&Checkpoint]) -> Result<Assembled> {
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
    let mut kept =
        (spec.keep_samples && !spec.map).then(|| SampleColumns::new(pass.columns.names.len()));
    let mut g = PartData::default();
    let mut backends = BackendTally::default();
    // run.json's counts are what is assembled here, each part held to its own record.
    let (mut instances, mut rows) = (0u64, 0u64);
    for cp in cps {
        for r in cp.done() {
            let (mut got, mut got_rows) = (0u64, 0u64);
            let (mut batch, mut held) = (Vec::new(), 0);
            let mut reader = cp.samples(&r)?.peekable();
            while let Some(s) = reader.next() {
                let s = s?;
                got += 1;
                got_rows += s.samples.len() as u64;
                if let Some(k) = &mut kept {
                    let params = pass.columns.cell_values(s.cell);
                    k.push_instance(s.omega, s.ic, params, &s.samples, &sched);
                }
                if let Some(w) = &mut writer {
                    held += s.samples.len();
                    batch.push(s);
                    if held >= BATCH_ROWS || reader.peek().is_none() {
                        w.write_batch(&batch, &sched)?;
                        (batch, held) = (Vec::new(), 0);
                    }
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
    Ok((g, files, backends.computed_by(), kept))
}

/// What settling did, for the report's first paragraph: how many instances continued past the
/// transient and how many had not settled by --max-transient-revs (empty where none continued).
fn settling_sentence(rows: &[Summary], transient: u64) -> String {
    let continued = rows
        .iter()
        .filter(|r| r.settling.is_some_and(|s| s.transient_revs > transient))
        .count();
    let unsettled = rows
        .iter()
        .filter(|r| r.settling.is_some_and(|s| !s.settled()))
        .count();
    let longest = rows
        .iter()
        .filter_map(|r| r.settling.map(|s| s.transient_revs))
        .max()
        .unwrap_or(transient);
    let mut c = String::new();
    if continued > 0 {
        c += &format!(
            " {continued} of {} instances had not settled after {transient} revolutions and \
                continued (up to {longest} before their records; transient_revs and settling in \
                summary.csv).",
            rows.len()
        );
    }
    if unsettled > 0 {
        c += &format!(
            " {unsettled} of {} instances had still not settled by --max-transient-revs: their \
                classes are flagged unsettled and open no regime or bifurcation.",
            rows.len()
        );
    }
    c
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
        c += &settling_sentence(&g.summaries, spec.engine.sched.transient_revs);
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
                "{}\n\nCommand: {}\n\nConfiguration: {}",
                md_text(c),
                md_code(&command_line),
                md_text(&config_sentence(&config))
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
        samples: None,
    })
}

impl Pass<'_> {
    /// run.json's provenance and settings, with no results yet.
    pub(super) fn record(
        &self,
        info: BackendInfo,
        command: Vec<String>,
        started: Instant,
    ) -> RunRecord {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::spec::{ParamSweep, SpeedGrid};
    use crate::integrate::reference::Tolerances;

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
            gpu_api: Default::default(),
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
