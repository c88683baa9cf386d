//! One chunk of a pass over a sweep's ensemble: its instances built (whole speeds per chunk),
//! integrated on the engine, the results read back batch by batch into a part of the
//! checkpoint (samples) and analysed as they arrive (classes, λ1, attractors, diagram points,
//! sections). commands::driver runs the chunks, commands::assemble writes the final files.

use super::phases::{Phase, Phases};
use super::record::Failure;
use super::settling::{self, Batch, Rule};
use super::spec::{Cell, Direction, SweepSpec};
use crate::analysis::classify::Motion;
use crate::analysis::coexistence::{AttractorRow, identify_attractors};
use crate::analysis::lyapunov::LyapunovEstimate;
use crate::analysis::settle::Settling;
use crate::analysis::summary::{
    self, AnalysisSettings, DENSE_LIMIT, DENSE_REVS, Line, Summary, WATERFALL_SPEEDS,
};
use crate::analysis::torus::ball_pass_phase;
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{
    DenseSpectrum, DenseWindow, Instance, InstanceResult, Precision, Tracking,
};
use crate::model::config::Config;
use crate::model::equations::{self as eq, State};
use crate::report::columnar::Format;
use crate::report::csv;
use crate::report::figures::{DiagramPoint, SECTION_SAMPLES, SectionData, diagram_pieces};
use crate::report::parts::{Checkpoint, SamplesWriter};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;

/// The fixed facts of one pass.
pub struct Pass<'a> {
    pub(super) cfg: &'a Config,
    pub(super) spec: &'a SweepSpec,
    pub(super) direction: Option<Direction>,
    pub(super) precision: Precision,
    /// Csv or Parquet (auto resolved).
    pub format: Format,
    pub(super) analysis: Option<AnalysisSettings>,
    /// The parameter cells, and their values as CSV columns.
    pub(super) cells: Vec<Cell>,
    pub(super) columns: csv::ParamColumns,
    pub(super) n: u64,
    pub(super) n_ic: u64,
    /// Instances per speed (cells × ICs): a chunk holds whole speeds.
    pub(super) per_speed: u64,
    /// Every `thin`-th sample goes on the diagram (at most ~2e6 points in all).
    pub(super) thin: usize,
    /// Every `stride`-th speed goes in the waterfall.
    pub(super) stride: u64,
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
                max_transient_revs: spec.max_transient_revs,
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
    pub(super) fn per_instance(&self) -> u64 {
        self.spec.engine.sched.total_revs().max(1) + 2 * self.spec.lyapunov_revs.unwrap_or(0) as u64
    }

    /// Integrates and analyses instances `range` on `engine`: samples into a part of `cp`, the
    /// rest returned. With a direction, `carried` holds the previous chunk's instances and
    /// results and is replaced by this chunk's.
    pub(super) fn compute(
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
        // λ1's partner and the dense window ride along the run itself where the engine can.
        let reduce = |inst: &Instance, xp: &[f64]| summary::dense_of(inst, xp, sched.steps_per_rev);
        let track = self.tracking(&reduce);
        let mut pending = ph.time(Phase::Integration, || {
            engine.integrate_tracking(&insts, &track, progress)
        })?;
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
        // With analysis, the first read keeps only what λ1 needs; the samples are written in the
        // second, once each instance has settled (commands::settling may replace its record).
        let mut inputs = Vec::new();
        let mut kept = Vec::new();
        for r in &batches {
            let results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
            if let Some(set) = &self.analysis {
                ph.time(Phase::Lyapunov, || {
                    inputs.extend(summary::lyapunov_inputs(&insts[r.clone()], &results, set))
                });
                continue;
            }
            self.write(&insts[r.clone()], &results, &mut d, &mut samples)?;
            if self.direction.is_some() {
                kept.extend(results);
            }
        }
        // λ1 for the whole chunk at once (on a GPU, rounds in the kernel), then a second read
        // of each batch: settled, written and classified.
        if let Some(set) = &self.analysis {
            // An engine that ran no tail may keep the dense window from the first round.
            let mut l = ph.time(Phase::Lyapunov, || {
                summary::lyapunov_chunk(
                    engine,
                    &insts,
                    &inputs,
                    sched.total_revs(),
                    set,
                    track.dense,
                    progress,
                )
            })?;
            let rule = Rule {
                sched,
                set,
                track: &track,
            };
            let mut picks = Vec::new();
            for r in &batches {
                let mut results = ph.time(Phase::Integration, || pending.take(r.clone()))?;
                let (settling, replaced) = ph.time(Phase::Settling, || {
                    settling::settle(
                        engine,
                        &rule,
                        Batch::of(&mut insts[r.clone()], &mut results, &mut l, r.clone()),
                        progress,
                    )
                })?;
                d.stats += replaced;
                self.write(&insts[r.clone()], &results, &mut d, &mut samples)?;
                ph.time(Phase::Analysis, || {
                    self.analyze(
                        engine,
                        set,
                        &insts[r.clone()],
                        &results,
                        (&l.est[r.clone()], &l.xp[r.clone()], &l.dense[r.clone()]),
                        &settling,
                        range.start + r.start as u64,
                        &mut d,
                        &mut picks,
                    )
                })?;
                if self.direction.is_some() {
                    kept.extend(results);
                }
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

    /// Counts `results`' steps and failures into `d` and writes their samples to the part.
    fn write(
        &self,
        insts: &[Instance],
        results: &[InstanceResult],
        d: &mut PartData,
        samples: &mut SamplesWriter,
    ) -> Result<()> {
        for (inst, res) in insts.iter().zip(results) {
            d.stats += res.stats;
            if !res.status.is_ok() {
                d.failures.push(Failure {
                    omega_rad_s: inst.omega,
                    ic: inst.ic,
                    status: res.status,
                });
            }
            if !self.spec.map {
                self.phases.time(Phase::Checkpoint, || {
                    samples.write(inst.omega, inst.ic, inst.cell, &res.samples)
                })?;
                d.samples += res.samples.len() as u64;
            }
        }
        Ok(())
    }

    /// The tail each run goes on with past its record (`Tracking`): λ1's first round of
    /// `lyapunov_revs` revolutions and the dense window of DENSE_REVS at its start, the same
    /// revolutions the analysis integrated after the record before, so that one integration
    /// per instance serves the whole analysis.
    fn tracking<'r>(
        &self,
        reduce: &'r (dyn Fn(&Instance, &[f64]) -> DenseSpectrum + Sync),
    ) -> Tracking<'r> {
        let Some(set) = &self.analysis else {
            return Tracking::default();
        };
        let (revs, dense) =
            summary::tail_plan(set.lyapunov_revs, self.n <= DENSE_LIMIT && !self.spec.map);
        Tracking {
            revs,
            pair_d0: (set.lyapunov_revs > 0).then_some(set.d0),
            dense: dense.then_some(DenseWindow {
                revs: DENSE_REVS as u32,
                reduce,
            }),
        }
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
                // The instance's own cage ratio: --param R_i or R_o changes it per cell.
                let c = pi.continued(*last, revs);
                (inst.state0, inst.cage_phase0) = (c.state0, c.cage_phase0);
            }
        }
    }

    /// Analyses the batch `insts` (the `start`-th instance of the pass first), given the λ1 of
    /// each, its continued x_p and the dense window its first Benettin round kept, and how each
    /// settled, into `g`.
    #[allow(
        clippy::too_many_arguments,
        reason = "one chunk's inputs (instances, results, λ1, continued x_p, kept dense windows) and the two accumulators it adds to"
    )]
    fn analyze(
        &self,
        engine: &mut dyn Engine,
        set: &AnalysisSettings,
        insts: &[Instance],
        results: &[InstanceResult],
        (lyap, more, kept): Lyap,
        settling: &[Settling],
        start: u64,
        g: &mut PartData,
        picks: &mut Vec<summary::Pick>,
    ) -> Result<()> {
        let sched = self.spec.engine.sched;
        let mut rows = summary::summarize_chunk(insts, results, lyap, more, set);
        for (row, s) in rows.iter_mut().zip(settling) {
            row.settling = Some(*s);
        }
        if self.n <= DENSE_LIMIT && !self.spec.map {
            self.phases.time(Phase::Dense, || {
                summary::add_dense_lines(
                    engine,
                    insts,
                    results,
                    kept,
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
                    summary::dense_of_result(res)
                        .or(kept[k].as_ref())
                        .map(|d| d.low.clone()),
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

/// λ1 of each instance of a batch, its continued x_p and the dense window its first Benettin
/// round kept.
type Lyap<'l> = (
    &'l [Option<LyapunovEstimate>],
    &'l [Vec<f64>],
    &'l [Option<DenseSpectrum>],
);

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
    pub(super) summaries: Vec<Summary>,
    pub(super) diagram: Vec<DiagramPoint>,
    pub(super) attractors: Vec<AttractorRow>,
    /// The dense spectra of this part's waterfall picks, (ω, lines).
    pub(super) waterfall: Vec<(f64, Vec<Line>)>,
    pub(super) stats: StepStats,
    pub(super) failures: Vec<Failure>,
    pub(super) samples: u64,
    /// Double sections of instance 0 at some speeds, for the report (`Pass::analyze` says
    /// which); empty in a checkpoint written before they were kept.
    #[serde(default)]
    pub(super) sections: Vec<SectionData>,
    /// The class of the last speed analysed (not saved: each part starts afresh).
    #[serde(skip)]
    pub(super) last_motion: Option<Motion>,
}

impl PartData {
    /// Appends the next part's (in instance order).
    pub(super) fn extend(&mut self, d: PartData) {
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

/// The double section of `inst`'s record `samples` (the first at revolution `first_rev`).
fn section_of(inst: &Instance, r: &Summary, samples: &[State<f64>], first_rev: u64) -> SectionData {
    let skip = samples.len().saturating_sub(SECTION_SAMPLES);
    SectionData {
        omega: r.omega,
        motion: r.motion.label(),
        pieces: r.pieces,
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
}
