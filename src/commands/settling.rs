//! Settling as a step of its own: each instance of a batch is judged (analysis::settle), and
//! those that have not settled continue from the end of their records, round after round on
//! the run's own engine, until they settle or their next record would start past
//! `--max-transient-revs`. Only the instances that need it keep running.

use crate::analysis::lyapunov::LyapunovEstimate;
use crate::analysis::settle::{self, Evidence, Settling};
use crate::analysis::summary::{self, AnalysisSettings, scaled};
use crate::analysis::torus::ball_pass_rotation;
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{
    DenseSpectrum, Instance, InstanceResult, Schedule, Tracking, scale,
};
use crate::model::equations::State;
use std::sync::atomic::AtomicU64;

/// One batch's instances, results and what λ1 left, which settling may replace instance by
/// instance (with the continued instance, its new record and its new λ1).
pub struct Batch<'a> {
    pub insts: &'a mut [Instance],
    pub results: &'a mut [InstanceResult],
    pub est: &'a mut [Option<LyapunovEstimate>],
    pub xp: &'a mut [Vec<f64>],
    pub dense: &'a mut [Option<DenseSpectrum>],
}

impl<'a> Batch<'a> {
    /// Instances `r` of a chunk: their instances and results (the batch's own) and their rows
    /// of the chunk's λ1.
    pub fn of(
        insts: &'a mut [Instance],
        results: &'a mut [InstanceResult],
        l: &'a mut summary::Lyapunovs,
        r: std::ops::Range<usize>,
    ) -> Batch<'a> {
        Batch {
            insts,
            results,
            est: &mut l.est[r.clone()],
            xp: &mut l.xp[r.clone()],
            dense: &mut l.dense[r],
        }
    }
}

/// The rule's inputs besides the batch.
pub struct Rule<'a> {
    pub sched: Schedule,
    pub set: &'a AnalysisSettings,
    /// The run's tail (λ1's first round and the dense window ride along each round).
    pub track: &'a Tracking<'a>,
}

/// The evidence of one instance on its current record.
fn judge(
    inst: &Instance,
    res: &InstanceResult,
    start: &State<f64>,
    est: Option<LyapunovEstimate>,
    record_start: u64,
    previous_drift: Option<f64>,
    set: &AnalysisSettings,
) -> Evidence {
    let th = &set.thresholds;
    let h = res
        .status
        .is_ok()
        .then(|| {
            let rho = ball_pass_rotation(inst.params.cage_ratio, inst.params.n_b);
            settle::halves(&scaled(inst, &res.samples), Some(rho), th)
        })
        .flatten();
    let lambda = est.map(|l| settle::Contraction {
        per_rev: l.per_rev,
        std_err: l.std_err,
    });
    let sc = scale(inst);
    let start: State<f64> = std::array::from_fn(|c| start[c] / sc[c]);
    settle::judge(h.as_ref(), &start, lambda, record_start, previous_drift, th)
}

/// Settles `b`: judges every instance and continues the unsettled ones (see the module's
/// text). Returns each instance's settling and the step counts of the records it replaced.
pub fn settle(
    engine: &mut dyn Engine,
    rule: &Rule,
    b: Batch,
    progress: &AtomicU64,
) -> Result<(Vec<Settling>, StepStats)> {
    let (sched, set) = (rule.sched, rule.set);
    let total = sched.total_revs();
    let starts: Vec<State<f64>> = b.insts.iter().map(|i| i.state0).collect();
    let mut out: Vec<Settling> = (0..b.insts.len())
        .map(|i| {
            let evidence = judge(
                &b.insts[i],
                &b.results[i],
                &starts[i],
                b.est[i],
                sched.transient_revs,
                None,
                set,
            );
            Settling::of(&b.insts[i], sched.transient_revs, evidence)
        })
        .collect();
    let mut replaced = StepStats::default();
    loop {
        let todo: Vec<usize> = (0..out.len())
            .filter(|&i| {
                !out[i].settled()
                    && b.results[i].status.is_ok()
                    && out[i].transient_revs + total <= set.max_transient_revs
            })
            .collect();
        if todo.is_empty() {
            break;
        }
        let cont: Vec<Instance> = todo
            .iter()
            .map(|&i| {
                let last = *b.results[i]
                    .samples
                    .last()
                    .expect("an ok record has samples");
                b.insts[i].continued(last, total)
            })
            .collect();
        let mut pending = engine.integrate_tracking(&cont, rule.track, progress)?;
        let res = pending.take(0..cont.len())?;
        drop(pending);
        let inputs = summary::lyapunov_inputs(&cont, &res, set);
        let l = summary::lyapunov_chunk(
            engine,
            &cont,
            &inputs,
            total,
            set,
            rule.track.dense,
            progress,
        )?;
        let rounds = cont.into_iter().zip(res).zip(l.est).zip(l.xp).zip(l.dense);
        for (&i, ((((inst, res), est), xp), dense)) in todo.iter().zip(rounds) {
            replaced += b.results[i].stats;
            let record_start = out[i].transient_revs + total;
            let before = Some(out[i].evidence.drift).filter(|d| d.is_finite());
            let evidence = judge(&inst, &res, &starts[i], est, record_start, before, set);
            out[i] = Settling::of(&inst, record_start, evidence);
            (b.insts[i], b.results[i], b.est[i], b.xp[i], b.dense[i]) = (inst, res, est, xp, dense);
        }
    }
    Ok((out, replaced))
}
