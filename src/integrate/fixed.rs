//! Fixed-step RK4 over an ensemble on the CPU: integer steps per revolution so samples fall on
//! step boundaries, phases tabulated per half step and per revolution (never an accumulated
//! time), instances packed in SIMD lanes and spread over cores with rayon.
//!
//! The per-lane arithmetic is exactly the scalar arithmetic (see `real`), so this is also the
//! arithmetic twin of the WGSL kernel: same tables, same rotations, same RK4 sequence.

use super::dop853::StepStats;
use super::ensemble::{
    Instance, InstanceResult, Schedule, Status, Tail, Tracking, is_sane, scale, table_groups,
};
use super::loads::{LaneLoads, LoadTotals};
use super::pairs::{BLOCKS, PairEnd, Round, perturbed, renormalise};
use super::rk4::{RK4_C_HALF_STEPS, Rhs, rk4_step_rhs};
use crate::model::config::ModelParams;
use crate::model::equations::{self as eq, Balls, Consts, DIM, Phase, State};
use crate::model::real::{Lanes, Real, Scalar};
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::sync::atomic::{AtomicU64, Ordering};

/// Phase values at every half step of one revolution, q = 0 … 2N (q/2N of a revolution):
/// cos/sin of the forcing phase 2πq/2N and of the cage's advance within the revolution
/// ρ·2πq/2N (ρ = ω_c/ω). Both are independent of ω, so one table serves the whole ensemble.
#[derive(Clone, Debug)]
pub struct PhaseTable<E> {
    pub steps_per_rev: u32,
    pub force_cos: Vec<E>,
    pub force_sin: Vec<E>,
    pub cage_cos: Vec<E>,
    pub cage_sin: Vec<E>,
}

impl<E: Scalar> PhaseTable<E> {
    pub fn new(steps_per_rev: u32, cage_ratio: f64) -> Self {
        let m = 2 * steps_per_rev as usize;
        let ang = |q: usize| TAU * q as f64 / m as f64;
        PhaseTable {
            steps_per_rev,
            force_cos: (0..=m).map(|q| E::from_f64(ang(q).cos())).collect(),
            force_sin: (0..=m).map(|q| E::from_f64(ang(q).sin())).collect(),
            cage_cos: (0..=m)
                .map(|q| E::from_f64((cage_ratio * ang(q)).cos()))
                .collect(),
            cage_sin: (0..=m)
                .map(|q| E::from_f64((cage_ratio * ang(q)).sin()))
                .collect(),
        }
    }
}

/// cos/sin of the cage phase at the start of revolution `n`, for all instances (computed in f64
/// from the integer revolution count, then rounded).
pub fn rev_cage<E: Scalar>(cage_ratio: f64, n: u64) -> (E, E) {
    let (s, c) = eq::cage_phase_at_rev(cage_ratio, n).sin_cos();
    (E::from_f64(c), E::from_f64(s))
}

/// Rotation (c1, s1)·(c2, s2): cos/sin of the summed angle, in the kernel's operation order.
#[inline(always)]
pub fn rotate<T: Real>(c1: T, s1: T, c2: T, s2: T) -> (T, T) {
    (c1 * c2 - s1 * s2, s1 * c2 + c1 * s2)
}

/// What every block of lanes in one table group shares: the phase and ball tables, the cage
/// ratio and the schedule.
pub struct EnsembleSetup<'a, E> {
    pub table: &'a PhaseTable<E>,
    pub balls: Balls<E>,
    pub cage_ratio: f64,
    pub sched: Schedule,
    pub progress: &'a AtomicU64,
    /// What the run follows besides its samples (none for `advance`).
    pub track: Tracking<'a>,
}

/// One instance's inputs in kernel precision (the CPU side of the GPU's per-instance buffer):
/// constants, step size, cage orientation at t = 0, initial state.
pub struct KernelInputs<E> {
    pub consts: Consts<E>,
    pub h: E,
    pub cage0: (E, E),
    pub state0: State<E>,
}

impl<E: Scalar> KernelInputs<E> {
    pub fn new(inst: &Instance, steps_per_rev: u32) -> Self {
        let (s0, c0) = inst.cage_phase0.sin_cos();
        KernelInputs {
            consts: Consts::new(&inst.params, inst.omega),
            h: E::from_f64(TAU / (inst.omega * steps_per_rev as f64)),
            cage0: (E::from_f64(c0), E::from_f64(s0)),
            state0: inst.state0.map(E::from_f64),
        }
    }
}

/// The cage orientation (cos, sin) at half step `q` of a revolution that starts at (rc, rs).
#[inline(always)]
fn cage_at<T: Real>(table: &PhaseTable<T::Elem>, rc: T, rs: T, q: usize) -> (T, T) {
    rotate(
        rc,
        rs,
        T::splat(table.cage_cos[q]),
        T::splat(table.cage_sin[q]),
    )
}

/// The model's right-hand side within step `j` of a revolution that starts at cage (rc, rs):
/// a struct, not a closure, so that it inlines into the SIMD block (see rk4::Rhs).
struct ModelRhs<'a, T: Real> {
    c: &'a Consts<T>,
    balls: &'a Balls<T::Elem>,
    table: &'a PhaseTable<T::Elem>,
    rc: T,
    rs: T,
    j: usize,
}

impl<T: Real> ModelRhs<'_, T> {
    /// The forcing and cage phases at RK4 node `stage` of step j.
    #[inline(always)]
    fn phase(&self, stage: usize) -> Phase<T> {
        let q = 2 * self.j + RK4_C_HALF_STEPS[stage];
        let (cc, cs) = cage_at(self.table, self.rc, self.rs, q);
        Phase {
            fc: T::splat(self.table.force_cos[q]),
            fs: T::splat(self.table.force_sin[q]),
            cc,
            cs,
        }
    }
}

impl<T: Real> Rhs<T, DIM> for ModelRhs<'_, T> {
    #[inline(always)]
    fn eval(&mut self, stage: usize, y: &State<T>) -> State<T> {
        eq::deriv(self.c, self.balls, &self.phase(stage), y)
    }
}

/// `ModelRhs` that also adds the bearing loads at the start of every step but a revolution's
/// first. There the state and cage are those of the previous step's end, the instant the load
/// statistics take (module loads), so one `contacts` serves both; the revolution's last step end
/// is added after it (`integrate_rev_loads`). Same values, same order as evaluating the contacts
/// again at every step end, at one contact evaluation a revolution instead of one a step.
struct LoadsRhs<'a, T: Real> {
    m: ModelRhs<'a, T>,
    acc: &'a mut LaneLoads<T>,
}

impl<E: Scalar, const L: usize> Rhs<Lanes<E, L>, DIM> for LoadsRhs<'_, Lanes<E, L>> {
    #[inline(always)]
    fn eval(&mut self, stage: usize, y: &State<Lanes<E, L>>) -> State<Lanes<E, L>> {
        if stage != 0 || self.m.j == 0 {
            return self.m.eval(stage, y);
        }
        let (m, ph) = (&self.m, self.m.phase(0));
        let k = eq::contacts(m.c, m.balls, ph.cc, ph.cs, eq::journals(y));
        self.acc.add(&k);
        eq::deriv_with_forces(m.c, &ph, y, k.map(|k| (k.fx, k.fy)))
    }
}

/// `integrate_rev` adding the bearing loads at every step end to `acc` (`LoadsRhs`).
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "integrate_rev's inputs, the loads in place of its step hook"
)]
fn integrate_rev_loads<E: Scalar, const L: usize>(
    c: &Consts<Lanes<E, L>>,
    balls: &Balls<E>,
    table: &PhaseTable<E>,
    h: Lanes<E, L>,
    rc: Lanes<E, L>,
    rs: Lanes<E, L>,
    s: &mut State<Lanes<E, L>>,
    acc: &mut LaneLoads<Lanes<E, L>>,
) {
    let n = table.steps_per_rev as usize;
    let mut rhs = LoadsRhs {
        m: ModelRhs {
            c,
            balls,
            table,
            rc,
            rs,
            j: 0,
        },
        acc,
    };
    for j in 0..n {
        rhs.m.j = j;
        *s = rk4_step_rhs(h, s, &mut rhs);
    }
    LoadsAt { c, balls, acc }.step(s, cage_at(table, rc, rs, 2 * n));
}

/// What sees the end of every step of `integrate_rev`: the state then and the cage orientation
/// (cos, sin). Implemented on structs with an `#[inline(always)]` `step` for the reason of
/// rk4::Rhs; any closure is one through `FnStep`.
pub trait OnStep<T> {
    fn step(&mut self, s: &State<T>, cage: (T, T));
}

/// Nothing at the step ends.
pub struct NoStep;

impl<T> OnStep<T> for NoStep {
    #[inline(always)]
    fn step(&mut self, _: &State<T>, _: (T, T)) {}
}

/// A closure at the step ends.
pub struct FnStep<F>(pub F);

impl<T, F: FnMut(&State<T>, (T, T))> OnStep<T> for FnStep<F> {
    #[inline(always)]
    fn step(&mut self, s: &State<T>, cage: (T, T)) {
        (self.0)(s, cage)
    }
}

/// The bearing loads at every step end, added to lane totals.
struct LoadsAt<'a, T: Real> {
    c: &'a Consts<T>,
    balls: &'a Balls<T::Elem>,
    acc: &'a mut LaneLoads<T>,
}

impl<E: Scalar, const L: usize> OnStep<Lanes<E, L>> for LoadsAt<'_, Lanes<E, L>> {
    #[inline(always)]
    fn step(&mut self, s: &State<Lanes<E, L>>, (cc, cs): (Lanes<E, L>, Lanes<E, L>)) {
        self.acc
            .add(&eq::contacts(self.c, self.balls, cc, cs, eq::journals(s)));
    }
}

/// One revolution of `steps_per_rev` RK4 steps from the cage orientation (rc, rs) at its start;
/// `on_step` sees the state at the end of each step with the cage orientation (cos, sin) then.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the hot loop's inputs by value and reference; a struct would cost a copy per rev"
)]
pub fn integrate_rev<T: Real>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    table: &PhaseTable<T::Elem>,
    h: T,
    rc: T,
    rs: T,
    s: &mut State<T>,
    on_step: &mut impl OnStep<T>,
) {
    let mut rhs = ModelRhs {
        c,
        balls,
        table,
        rc,
        rs,
        j: 0,
    };
    for j in 0..table.steps_per_rev as usize {
        rhs.j = j;
        *s = rk4_step_rhs(h, s, &mut rhs);
        on_step.step(s, cage_at(table, rc, rs, 2 * j + 2));
    }
}

/// Up to L instances packed side by side, one per lane: constants, step, cage orientation at
/// t = 0 and state, in kernel precision.
struct LaneBlock<E: Scalar, const L: usize> {
    c: Consts<Lanes<E, L>>,
    h: Lanes<E, L>,
    c0: Lanes<E, L>,
    s0: Lanes<E, L>,
    s: State<Lanes<E, L>>,
}

/// Lane `l` of a lane state, in f64.
#[inline(always)]
fn lane<E: Scalar, const L: usize>(s: &State<Lanes<E, L>>, l: usize) -> State<f64> {
    std::array::from_fn(|i| s[i].0[l].to_f64())
}

/// Sets lane `l` of a lane state (rounded to the kernel's precision).
#[inline(always)]
fn set_lane<E: Scalar, const L: usize>(s: &mut State<Lanes<E, L>>, l: usize, v: &State<f64>) {
    for i in 0..DIM {
        s[i].0[l] = E::from_f64(v[i]);
    }
}

/// Packs up to L instances (unused lanes repeat the last) starting from `start` states.
#[inline(always)]
fn load_block<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    start: &[State<f64>],
) -> LaneBlock<E, L> {
    let n = insts.len();
    debug_assert!(n >= 1 && n <= L && start.len() == n);
    let prep: Vec<KernelInputs<E>> = insts
        .iter()
        .map(|i| KernelInputs::new(i, sh.sched.steps_per_rev))
        .collect();
    let mut b = LaneBlock {
        c: Consts::<Lanes<E, L>>::splat_from(&prep[0].consts),
        h: Lanes::splat(prep[0].h),
        c0: Lanes::splat(E::zero()),
        s0: Lanes::splat(E::zero()),
        s: [Lanes::splat(E::zero()); DIM],
    };
    for l in 0..L {
        let (p, st) = (&prep[l.min(n - 1)], &start[l.min(n - 1)]);
        b.c.set_lane(l, &p.consts);
        b.h.0[l] = p.h;
        b.c0.0[l] = p.cage0.0;
        b.s0.0[l] = p.cage0.1;
        set_lane(&mut b.s, l, st);
    }
    b
}

impl<E: Scalar, const L: usize> LaneBlock<E, L> {
    /// Integrates revolution `rev` (cage phase from the revolution count) from `s` with this
    /// block's constants; `on_step` sees every step end's state and cage orientation.
    #[inline(always)]
    fn rev_of(
        &self,
        sh: &EnsembleSetup<E>,
        rev: u64,
        s: &mut State<Lanes<E, L>>,
        on_step: &mut impl OnStep<Lanes<E, L>>,
    ) {
        let (rc, rs) = self.rev_start(sh, rev);
        integrate_rev(&self.c, &sh.balls, sh.table, self.h, rc, rs, s, on_step);
    }

    /// The cage orientation (cos, sin) of each lane at the start of revolution `rev`.
    #[inline(always)]
    fn rev_start(&self, sh: &EnsembleSetup<E>, rev: u64) -> (Lanes<E, L>, Lanes<E, L>) {
        let (pc, ps) = rev_cage::<E>(sh.cage_ratio, rev);
        rotate(self.c0, self.s0, Lanes::splat(pc), Lanes::splat(ps))
    }

    /// Integrates revolution `rev` of the block's own state, adding the bearing loads at every
    /// step end to `loads` when given.
    #[inline(always)]
    fn rev(&mut self, sh: &EnsembleSetup<E>, rev: u64, loads: Option<&mut LaneLoads<Lanes<E, L>>>) {
        let mut s = self.s;
        match loads {
            None => self.rev_of(sh, rev, &mut s, &mut NoStep),
            Some(acc) => {
                let (rc, rs) = self.rev_start(sh, rev);
                integrate_rev_loads(&self.c, &sh.balls, sh.table, self.h, rc, rs, &mut s, acc);
            }
        }
        self.s = s;
    }
}

/// The tail of one block (`Tracking`): where it begins, the partner lanes with their Benettin
/// ends, the reference's x_p once a revolution and the dense window's x_p, per lane.
struct Tracked<E: Scalar, const L: usize> {
    /// The record's last revolution (the tail's first) and the tail's end.
    from: u64,
    to: u64,
    partner: Option<State<Lanes<E, L>>>,
    ends: Vec<PairEnd>,
    /// Per lane: false once its reference left the sane range in the tail.
    ok: Vec<bool>,
    xp: Vec<Vec<f64>>,
    dense_to: u64,
    dense: Vec<Vec<f64>>,
}

/// `n` empty buffers of capacity `cap`.
fn lanes_of(n: usize, cap: usize) -> Vec<Vec<f64>> {
    (0..n).map(|_| Vec::with_capacity(cap)).collect()
}

impl<E: Scalar, const L: usize> Tracked<E, L> {
    fn new(sh: &EnsembleSetup<E>, n: usize) -> Self {
        let t = &sh.track;
        let from = sh.sched.total_revs();
        let to = from + t.revs as u64;
        let dense_to = from + t.dense.map_or(0, |d| d.revs.min(t.revs)) as u64;
        let len = ((dense_to - from) * sh.sched.steps_per_rev as u64) as usize + 1;
        let paired = if t.pair_d0.is_some() { n } else { 0 };
        Tracked {
            from,
            to,
            partner: None,
            ends: vec![
                PairEnd {
                    partner: [0.0; DIM],
                    blocks: [0.0; BLOCKS],
                    ok: true,
                    periods: t.revs,
                };
                paired
            ],
            ok: vec![true; n],
            // Each lane's buffer made with its capacity: vec![v; n] clones, and a clone of an
            // empty Vec keeps none, so the dense window would reallocate as it fills.
            xp: lanes_of(if to > from { n } else { 0 }, t.revs as usize),
            dense_to,
            dense: lanes_of(if dense_to > from { n } else { 0 }, len),
        }
    }

    fn dense_on(&self, rev: u64) -> bool {
        (self.from..self.dense_to).contains(&rev)
    }

    /// At the tail's start (`b` at t_N): starts the partner and the dense window.
    fn begin(&mut self, sh: &EnsembleSetup<E>, insts: &[Instance], b: &LaneBlock<E, L>) {
        if let Some(d0) = sh.track.pair_d0 {
            let mut p = b.s;
            for (l, inst) in insts.iter().enumerate() {
                set_lane(&mut p, l, &perturbed(&lane(&b.s, l), &scale(inst), d0));
            }
            self.partner = Some(p);
        }
        for (l, v) in self.dense.iter_mut().enumerate() {
            v.push(b.s[eq::XP].0[l].to_f64());
        }
    }

    /// After tail revolution `rev` of the reference `b`: marks lanes whose reference failed,
    /// keeps x_p, advances the partner through the same revolution and renormalises it against
    /// the reference (in f64, as `Pairs` does on the host). Inlined into the `#[target_feature]`
    /// block like the reference's revolutions: out of line, the partner's revolution was
    /// compiled for the baseline (SSE2, objdump) and took 24 % of the main job's CPU (perf).
    #[inline(always)]
    fn end_rev(
        &mut self,
        sh: &EnsembleSetup<E>,
        insts: &[Instance],
        b: &LaneBlock<E, L>,
        rev: u64,
        recorded: impl Fn(usize) -> bool,
    ) {
        for (l, (ok, xp)) in self.ok.iter_mut().zip(&mut self.xp).enumerate() {
            *ok = *ok && recorded(l) && is_sane(lane(&b.s, l));
            if *ok {
                xp.push(b.s[eq::XP].0[l].to_f64());
            }
        }
        let (Some(p), Some(d0)) = (self.partner.as_mut(), sh.track.pair_d0) else {
            return;
        };
        b.rev_of(sh, rev, p, &mut NoStep);
        let block = Round::whole(sh.track.revs).block((rev - self.from) as u32);
        for (l, (e, inst)) in self.ends.iter_mut().zip(insts).enumerate() {
            if !self.ok[l] {
                e.ok = false;
            }
            if !e.ok {
                continue;
            }
            let mut q = lane(p, l);
            match renormalise(&lane(&b.s, l), &mut q, &scale(inst), d0) {
                Some(ln) => {
                    e.blocks[block] += ln;
                    set_lane(p, l, &q);
                }
                None => e.ok = false,
            }
        }
    }

    /// Hands each ok result its tail.
    fn finish(
        self,
        sh: &EnsembleSetup<E>,
        insts: &[Instance],
        b: &LaneBlock<E, L>,
        out: &mut [InstanceResult],
    ) {
        if self.to == self.from {
            return;
        }
        let steps = ((self.dense_to - self.from) * sh.sched.steps_per_rev as u64) as usize;
        let mut xp = self.xp.into_iter();
        for (l, o) in out.iter_mut().enumerate() {
            let xp = xp.next().expect("a tail per lane");
            if !o.status.is_ok() {
                continue;
            }
            let pair = self.ends.get(l).map(|e| PairEnd {
                partner: self.partner.as_ref().map_or([0.0; DIM], |p| lane(p, l)),
                ..*e
            });
            let dense = match (self.dense.get(l), sh.track.dense) {
                (Some(v), Some(d)) if self.ok[l] => Some((d.reduce)(&insts[l], &v[..steps])),
                _ => None,
            };
            o.tail = Some(Box::new(Tail {
                xp,
                state: lane(&b.s, l),
                pair,
                dense,
            }));
        }
    }
}

#[inline(always)]
fn integrate_block<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    out: &mut [InstanceResult],
) {
    let n = insts.len();
    let start: Vec<State<f64>> = insts.iter().map(|i| i.state0).collect();
    let mut b = load_block::<E, L>(sh, insts, &start);
    for o in out.iter_mut() {
        *o = InstanceResult::recording(sh.sched.record_revs);
    }
    let mut acc = LaneLoads::<Lanes<E, L>>::new();
    let mut totals = vec![LoadTotals::default(); n];
    let mut tr = Tracked::<E, L>::new(sh, n);
    let total = sh.sched.total_revs();
    for rev in 0..=tr.to {
        // A stop asked for mid-chunk: the block's results are dropped with the chunk.
        if super::cancel::requested() {
            return;
        }
        if (sh.sched.transient_revs..=total).contains(&rev) {
            for (l, o) in out.iter_mut().enumerate() {
                if o.status.is_ok() {
                    o.samples.push(lane(&b.s, l));
                }
            }
        }
        if rev == tr.to {
            break;
        }
        if rev == total {
            tr.begin(sh, insts, &b);
        }
        let recording = (sh.sched.transient_revs..total).contains(&rev);
        if tr.dense_on(rev) {
            let mut s = b.s;
            let dense = &mut tr.dense;
            let mut keep = FnStep(|s: &State<Lanes<E, L>>, _| {
                for (l, v) in dense.iter_mut().enumerate() {
                    v.push(s[eq::XP].0[l].to_f64());
                }
            });
            b.rev_of(sh, rev, &mut s, &mut keep);
            b.s = s;
        } else {
            b.rev(sh, rev, recording.then_some(&mut acc));
        }
        if recording {
            acc.flush(&mut totals);
        }
        if rev < total {
            for (l, o) in out.iter_mut().enumerate() {
                if o.status.is_ok() && !is_sane(lane(&b.s, l)) {
                    *o = InstanceResult::failed(Status::Diverged { rev }, StepStats::default());
                }
            }
        } else {
            tr.end_rev(sh, insts, &b, rev, |l| out[l].status.is_ok());
            if tr.partner.is_some() {
                sh.progress.fetch_add(n as u64, Ordering::Relaxed);
            }
        }
        sh.progress.fetch_add(n as u64, Ordering::Relaxed);
    }
    let steps = total * sh.sched.steps_per_rev as u64;
    for (o, t) in out.iter_mut().zip(&totals) {
        o.stats = StepStats {
            accepted: steps,
            rejected: 0,
            evaluations: 4 * steps,
        };
        if o.status.is_ok() {
            o.loads = t.finish();
        }
    }
    tr.finish(sh, insts, &b, out);
}

/// What a block of lanes does: integrate the whole schedule, or advance given states by one
/// revolution (the Benettin pairs).
enum BlockJob<'a> {
    Run(&'a mut [InstanceResult]),
    Advance {
        states: &'a mut [State<f64>],
        rev: u64,
    },
}

#[inline(always)]
fn do_block<E: Scalar, const L: usize>(sh: &EnsembleSetup<E>, insts: &[Instance], job: BlockJob) {
    match job {
        BlockJob::Run(out) => integrate_block::<E, L>(sh, insts, out),
        BlockJob::Advance { states, rev } => advance_block::<E, L>(sh, insts, states, rev),
    }
}

#[cfg(all(target_arch = "x86_64", not(test)))]
#[target_feature(enable = "avx512f,avx2,fma")]
#[allow(unsafe_code, reason = "a target_feature function is unsafe to call")]
unsafe fn block_avx512<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    job: BlockJob,
) {
    do_block::<E, L>(sh, insts, job)
}

#[cfg(all(target_arch = "x86_64", not(test)))]
#[target_feature(enable = "avx2,fma")]
#[allow(unsafe_code, reason = "a target_feature function is unsafe to call")]
unsafe fn block_avx2<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    job: BlockJob,
) {
    do_block::<E, L>(sh, insts, job)
}

/// Runs a block with the widest instruction set this machine has.
///
/// The library's own unit-test build compiles the baseline block only: each instruction set is
/// the same IEEE sequence (bit for bit, see below), the integration tests, benches and Python
/// module link the library with all three, and the two wide blocks were most of the unit-test
/// build's time.
#[cfg_attr(
    not(test),
    allow(
        unsafe_code,
        reason = "calls the target_feature blocks after run-time detection"
    )
)]
fn dispatch_block<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    job: BlockJob,
) {
    #[cfg(all(target_arch = "x86_64", not(test)))]
    {
        // SAFETY: the features were detected at run time. Enabling them changes no result: Rust
        // never contracts a*b+c into an FMA, so every lane still does the scalar IEEE sequence.
        match simd_level() {
            "avx512f" => return unsafe { block_avx512::<E, L>(sh, insts, job) },
            "avx2" => return unsafe { block_avx2::<E, L>(sh, insts, job) },
            _ => {}
        }
    }
    do_block::<E, L>(sh, insts, job)
}

/// Which instruction set the lane loops were compiled for on this machine.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return "avx2";
        }
    }
    "baseline"
}

#[inline(always)]
fn advance_block<E: Scalar, const L: usize>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    states: &mut [State<f64>],
    rev: u64,
) {
    let mut b = load_block::<E, L>(sh, insts, states);
    b.rev(sh, rev, None);
    for (l, st) in states.iter_mut().enumerate() {
        *st = std::array::from_fn(|i| b.s[i].0[l].to_f64());
    }
}

/// Lanes per block: one AVX-512 register (64 bytes) of the precision, 8 of f64 or 16 of f32.
pub const fn lanes<E>() -> usize {
    64 / size_of::<E>()
}

/// Splits `insts` and their per-instance slots `per` into blocks of L lanes and runs `job` on
/// each block in parallel.
fn for_each_block<E: Scalar, const L: usize, T: Send>(
    sh: &EnsembleSetup<E>,
    insts: &[Instance],
    per: &mut [T],
    job: &(impl for<'b> Fn(&'b mut [T]) -> BlockJob<'b> + Sync),
) {
    per.par_chunks_mut(L)
        .zip(insts.par_chunks(L))
        .for_each(|(p, i)| dispatch_block::<E, L>(sh, i, job(p)));
}

impl<'a, E: Scalar> EnsembleSetup<'a, E> {
    /// For instances with the tables of `p` (ModelParams::table_key).
    fn new(
        p: &ModelParams,
        table: &'a PhaseTable<E>,
        sched: Schedule,
        progress: &'a AtomicU64,
        track: Tracking<'a>,
    ) -> Self {
        EnsembleSetup {
            table,
            balls: Balls::new(p.n_b),
            cage_ratio: p.cage_ratio,
            sched,
            progress,
            track,
        }
    }
}

/// Runs `job` over every table group of `insts` (with its slots `per`), tables built per group.
fn for_each_group<E: Scalar, const L: usize, T: Send>(
    insts: &[Instance],
    per: &mut [T],
    sched: Schedule,
    progress: &AtomicU64,
    track: Tracking,
    job: impl for<'b> Fn(&'b mut [T]) -> BlockJob<'b> + Sync,
) {
    for g in table_groups(insts) {
        let p = &insts[g.start].params;
        let table = PhaseTable::<E>::new(sched.steps_per_rev, p.cage_ratio);
        let sh = EnsembleSetup::new(p, &table, sched, progress, track);
        for_each_block::<E, L, T>(&sh, &insts[g.clone()], &mut per[g], &job);
    }
}

fn advance_in<E: Scalar, const L: usize>(
    instances: &[Instance],
    states: &mut [State<f64>],
    rev: u64,
    steps_per_rev: u32,
) {
    let progress = AtomicU64::new(0);
    let sched = Schedule {
        steps_per_rev,
        transient_revs: 0,
        record_revs: 1,
    };
    let none = Tracking::default();
    for_each_group::<E, L, _>(instances, states, sched, &progress, none, |s| {
        BlockJob::Advance { states: s, rev }
    });
}

fn run_tracking_in<E: Scalar, const L: usize>(
    instances: &[Instance],
    sched: Schedule,
    track: Tracking,
    progress: &AtomicU64,
) -> Vec<InstanceResult> {
    let mut out = vec![InstanceResult::failed(Status::Ok, StepStats::default()); instances.len()];
    for_each_group::<E, L, _>(instances, &mut out, sched, progress, track, |o| {
        BlockJob::Run(o)
    });
    out
}

fn run_scalar_in<E: Scalar>(inst: &Instance, sched: Schedule) -> InstanceResult {
    let progress = AtomicU64::new(0);
    let table = PhaseTable::<E>::new(sched.steps_per_rev, inst.params.cage_ratio);
    let sh = EnsembleSetup::new(&inst.params, &table, sched, &progress, Tracking::default());
    let mut out = [InstanceResult::failed(Status::Ok, StepStats::default())];
    integrate_block::<E, 1>(&sh, std::slice::from_ref(inst), &mut out);
    let [o] = out;
    o
}

/// The precisions the kernel is built for, f64 and f32, each with the one lane count of
/// `lanes` (a 64-byte block: 8 f64, 16 f32).
///
/// The methods are the kernel's entry points, compiled once, in this crate, for each precision
/// (at three instruction sets). The generic functions below only call them, so a crate that
/// calls `run::<f64>` (a test, a bench, the Python module) links this crate's kernel instead of
/// compiling copies of its own. Measured on two cores: the lane count chosen at run time had
/// every precision compiled at both counts (the library took 182 s alone, 134 s now), and each
/// test file that called `run` compiled them all again (tests/gpu.rs 153 s, now 7.5 s).
pub trait Kernel: Scalar + sealed::Sealed {
    /// `run_tracking` in this precision.
    fn run_tracking(
        instances: &[Instance],
        sched: Schedule,
        track: Tracking,
        progress: &AtomicU64,
    ) -> Vec<InstanceResult>;
    /// `advance` in this precision.
    fn advance(instances: &[Instance], states: &mut [State<f64>], rev: u64, steps_per_rev: u32);
    /// `run_scalar` in this precision.
    fn run_scalar(inst: &Instance, sched: Schedule) -> InstanceResult;
}

mod sealed {
    /// Only f64 and f32 have a kernel.
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for f32 {}
}

macro_rules! impl_kernel {
    ($t:ty, $lanes:literal) => {
        const _: () = assert!(lanes::<$t>() == $lanes);
        impl Kernel for $t {
            fn run_tracking(
                instances: &[Instance],
                sched: Schedule,
                track: Tracking,
                progress: &AtomicU64,
            ) -> Vec<InstanceResult> {
                run_tracking_in::<$t, $lanes>(instances, sched, track, progress)
            }
            fn advance(
                instances: &[Instance],
                states: &mut [State<f64>],
                rev: u64,
                steps_per_rev: u32,
            ) {
                advance_in::<$t, $lanes>(instances, states, rev, steps_per_rev)
            }
            fn run_scalar(inst: &Instance, sched: Schedule) -> InstanceResult {
                run_scalar_in::<$t>(inst, sched)
            }
        }
    };
}
impl_kernel!(f64, 8);
impl_kernel!(f32, 16);

/// Advances `states` (one per instance, at the start of revolution `rev`) by one revolution.
pub fn advance<E: Kernel>(
    instances: &[Instance],
    states: &mut [State<f64>],
    rev: u64,
    steps_per_rev: u32,
) {
    E::advance(instances, states, rev, steps_per_rev)
}

/// Integrates every instance with fixed-step RK4 in precision E, in parallel.
pub fn run<E: Kernel>(
    instances: &[Instance],
    sched: Schedule,
    progress: &AtomicU64,
) -> Vec<InstanceResult> {
    E::run_tracking(instances, sched, Tracking::default(), progress)
}

/// `run`, with the tail `track` in the same integration: each lane's reference goes on past the
/// record with its Benettin partner beside it, its dense window reduced in the worker that
/// integrated it (each result's `tail`).
pub fn run_tracking<E: Kernel>(
    instances: &[Instance],
    sched: Schedule,
    track: Tracking,
    progress: &AtomicU64,
) -> Vec<InstanceResult> {
    E::run_tracking(instances, sched, track, progress)
}

/// Every step's state (f64) over `revs` revolutions from `start` at the beginning of revolution
/// `rev0`, the start included: a densely sampled window for orbits, time histories and spectra.
pub fn dense(
    inst: &Instance,
    start: State<f64>,
    rev0: u64,
    revs: u64,
    steps_per_rev: u32,
) -> Vec<State<f64>> {
    let mut out = Vec::with_capacity((revs * steps_per_rev as u64 + 1) as usize);
    out.push(start);
    dense_with(inst, start, rev0, revs, steps_per_rev, |s, _| out.push(*s));
    out
}

/// Bearing contacts (R, L) at every step end of the same window as `dense` (its start excluded).
pub fn dense_contacts(
    inst: &Instance,
    start: State<f64>,
    rev0: u64,
    revs: u64,
    steps_per_rev: u32,
) -> Vec<[eq::Contact<f64>; 2]> {
    let c = Consts::<f64>::new(&inst.params, inst.omega);
    let balls = Balls::<f64>::new(inst.params.n_b);
    let mut out = Vec::with_capacity((revs * steps_per_rev as u64) as usize);
    dense_with(inst, start, rev0, revs, steps_per_rev, |s, (cc, cs)| {
        out.push(eq::contacts(&c, &balls, cc, cs, eq::journals(s)))
    });
    out
}

/// f64 RK4 from `start` at revolution `rev0` for `revs` revolutions; `on_step` sees every step
/// end's state and cage orientation (cos, sin).
fn dense_with(
    inst: &Instance,
    start: State<f64>,
    rev0: u64,
    revs: u64,
    steps_per_rev: u32,
    mut on_step: impl FnMut(&State<f64>, (f64, f64)),
) {
    let cage_ratio = inst.params.cage_ratio;
    let table = PhaseTable::<f64>::new(steps_per_rev, cage_ratio);
    let balls = Balls::<f64>::new(inst.params.n_b);
    let p = KernelInputs::<f64>::new(inst, steps_per_rev);
    let mut s = start;
    for rev in rev0..rev0 + revs {
        let (pc, ps) = rev_cage::<f64>(cage_ratio, rev);
        let (rc, rs) = rotate(p.cage0.0, p.cage0.1, pc, ps);
        integrate_rev(
            &p.consts,
            &balls,
            &table,
            p.h,
            rc,
            rs,
            &mut s,
            &mut FnStep(&mut on_step),
        );
    }
}

/// The scalar reference of the same arithmetic, one instance at a time (tests, GPU twin).
pub fn run_scalar<E: Kernel>(inst: &Instance, sched: Schedule) -> InstanceResult {
    E::run_scalar(inst, sched)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::Config;

    #[test]
    fn loads_from_each_steps_first_stage_equal_loads_evaluated_at_every_step_end_bit_for_bit() {
        const L: usize = 8;
        type T = Lanes<f64, L>;
        let cfg = Config::preset();
        let p = cfg.params();
        let table = PhaseTable::<f64>::new(64, cfg.cage_ratio());
        let balls = Balls::<f64>::new(p.n_b);
        let omegas: [f64; L] = std::array::from_fn(|l| 1700.0 + 100.0 * l as f64);
        let mut c = Consts::<T>::splat_from(&Consts::new(&p, omegas[0]));
        let mut h = T::splat(0.0);
        for (l, &w) in omegas.iter().enumerate() {
            c.set_lane(l, &Consts::new(&p, w));
            h.0[l] = TAU / (w * 64.0);
        }
        let cage = |rev: u64| {
            let (pc, ps) = rev_cage::<f64>(cfg.cage_ratio(), rev);
            (T::splat(pc), T::splat(ps))
        };
        // From rest the rotor falls into its clearance and rides on the balls.
        let mut s: State<T> = [T::splat(0.0); DIM];
        for rev in 0..30 {
            let (rc, rs) = cage(rev);
            integrate_rev(&c, &balls, &table, h, rc, rs, &mut s, &mut NoStep);
        }
        let (mut once, mut every) = (
            vec![LoadTotals::default(); L],
            vec![LoadTotals::default(); L],
        );
        let (mut s_once, mut s_every) = (s, s);
        for rev in 30..33 {
            let (rc, rs) = cage(rev);
            let mut acc = LaneLoads::<T>::new();
            integrate_rev_loads(&c, &balls, &table, h, rc, rs, &mut s_once, &mut acc);
            acc.flush(&mut once);
            let mut acc = LaneLoads::<T>::new();
            let mut at = LoadsAt {
                c: &c,
                balls: &balls,
                acc: &mut acc,
            };
            integrate_rev(&c, &balls, &table, h, rc, rs, &mut s_every, &mut at);
            acc.flush(&mut every);
        }
        assert_eq!(once, every);
        for i in 0..DIM {
            assert_eq!(
                s_once[i].0.map(f64::to_bits),
                s_every[i].0.map(f64::to_bits)
            );
        }
        for t in &once {
            assert_eq!(t.instants, 3 * 64);
            assert!(t.loaded[0] > 0.0 && t.loaded[1] > 0.0, "{t:?}");
        }
    }
}
