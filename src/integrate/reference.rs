//! The adaptive CPU reference: DOP853 on each instance, one revolution at a time in local time
//! τ ∈ [0, 2π/ω] so every stroboscopic sample is a step landing, never an interpolation.

use super::dop853::{AdaptiveFailure, DenseStep, Dop853, StepStats};
use super::ensemble::{Instance, InstanceResult, Schedule, Status, is_sane};
use super::loads::LoadTotals;
use crate::model::equations::{self as eq, Balls, Consts, DIM, State};
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::sync::atomic::{AtomicU64, Ordering};

/// Tolerances and limits of the reference integrator.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Tolerances {
    pub rtol: f64,
    pub atol: f64,
    /// Largest number of steps in one revolution.
    pub max_steps_per_rev: u64,
}

impl Tolerances {
    /// The defaults of every command. Tight on purpose: MODEL.md measured that an ode45-style
    /// rtol 1e-3 smears the Poincaré set by about 0.3 μm.
    pub const DEFAULT: Tolerances = Tolerances {
        rtol: 1e-10,
        atol: 1e-15,
        max_steps_per_rev: 200_000,
    };

    /// Refuses tolerances the integrator cannot meet or that mean nothing: rtol in
    /// [1e-15, 1) (below 1e-15 a step is lost in f64 rounding), atol finite and >= 0.
    pub fn check(&self) -> crate::error::Result<()> {
        use crate::error::Error;
        if !(1e-15..1.0).contains(&self.rtol) {
            return Err(Error::arg(
                "--rtol",
                format!("must be in 1e-15..1 (a relative error), got {}", self.rtol),
            ));
        }
        if !(self.atol.is_finite() && self.atol >= 0.0) {
            return Err(Error::arg(
                "--atol",
                format!(
                    "must be a finite absolute error >= 0 (SI), got {}",
                    self.atol
                ),
            ));
        }
        Ok(())
    }

    fn dop853(&self) -> Dop853 {
        Dop853 {
            rtol: self.rtol,
            atol: self.atol,
            max_steps: self.max_steps_per_rev,
        }
    }
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances::DEFAULT
    }
}

/// What one instance needs to be integrated revolution by revolution.
struct RevolutionMap<'a> {
    inst: &'a Instance,
    consts: Consts<f64>,
    balls: Balls<f64>,
    cage_ratio: f64,
    dop: Dop853,
}

impl<'a> RevolutionMap<'a> {
    fn new(inst: &'a Instance, tol: Tolerances) -> Self {
        let (p, consts) = (&inst.params, Consts::<f64>::new(&inst.params, inst.omega));
        RevolutionMap {
            inst,
            consts,
            balls: Balls::new(p.n_b),
            cage_ratio: p.cage_ratio,
            dop: tol.dop853(),
        }
    }

    /// Integrates revolution `rev` from `y`; `h` is the first trial step (0: automatic). Returns
    /// the state at the revolution's end and the step to try next. With `loads`, the bearing
    /// loads at the `n` instants j·T/n, j = 1 … n, of the revolution (period T) are added from
    /// the dense output: the same instants as the fixed-step paths with n steps per revolution.
    fn step(
        &self,
        rev: u64,
        y: State<f64>,
        h: f64,
        stats: &mut StepStats,
        loads: Option<(&mut LoadTotals, u32)>,
    ) -> Result<(State<f64>, f64), AdaptiveFailure> {
        let (omega, ratio) = (self.inst.omega, self.cage_ratio);
        let cage0 = self.inst.cage_phase0 + eq::cage_phase_at_rev(ratio, rev);
        let f = |tau: f64, s: &State<f64>| {
            eq::deriv(
                &self.consts,
                &self.balls,
                &eq::phase_at(omega, ratio, cage0, tau),
                s,
            )
        };
        let period = TAU / omega;
        let Some((totals, n)) = loads else {
            return self.dop.integrate(f, 0.0, y, period, h, stats, None);
        };
        let mut add = |tau: f64, s: &State<f64>| {
            let ph = eq::phase_at(omega, ratio, cage0, tau);
            totals.add(&eq::contacts(
                &self.consts,
                &self.balls,
                ph.cc,
                ph.cs,
                eq::journals(s),
            ));
        };
        let at = |j: u32| j as f64 * period / n as f64;
        let mut next = 1;
        // The last instant is the revolution's end, which the integration lands on exactly.
        let mut on_step = |d: &DenseStep<DIM>| {
            while next < n && at(next) <= d.t0 + d.h {
                add(at(next), &d.eval(at(next)));
                next += 1;
            }
        };
        let out = self
            .dop
            .integrate(f, 0.0, y, period, h, stats, Some(&mut on_step))?;
        add(period, &out.0);
        Ok(out)
    }
}

/// Integrates one instance with DOP853 over the whole schedule.
pub fn integrate_instance(
    inst: &Instance,
    sched: Schedule,
    tol: Tolerances,
    progress: &AtomicU64,
) -> InstanceResult {
    let map = RevolutionMap::new(inst, tol);
    let period = TAU / inst.omega;
    let mut stats = StepStats::default();
    let mut y = inst.state0;
    let mut h = 0.0;
    let mut samples = Vec::with_capacity(sched.record_revs as usize);
    let mut totals = LoadTotals::default();
    let total = sched.total_revs();
    for rev in 0..=total {
        if super::cancel::requested() {
            return InstanceResult::failed(Status::Ok, stats);
        }
        let recording = rev >= sched.transient_revs;
        if recording {
            samples.push(y);
        }
        if rev == total {
            break;
        }
        let loads = recording.then_some((&mut totals, sched.steps_per_rev));
        let status = match map.step(rev, y, h, &mut stats, loads) {
            Ok((y1, _)) if !is_sane(y1) => Status::Diverged { rev },
            Ok((y1, hn)) => {
                y = y1;
                h = hn.min(period);
                progress.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            Err(AdaptiveFailure::StepUnderflow { t_s }) => Status::StepUnderflow {
                t_s: rev as f64 * period + t_s,
            },
            Err(AdaptiveFailure::StepLimit { t_s }) => Status::StepLimit {
                t_s: rev as f64 * period + t_s,
            },
            Err(AdaptiveFailure::NonFinite { .. }) => Status::Diverged { rev },
        };
        progress.fetch_add(total - rev, Ordering::Relaxed);
        return InstanceResult::failed(status, stats);
    }
    InstanceResult {
        status: Status::Ok,
        samples,
        stats,
        loads: totals.finish(),
        tail: None,
    }
}

/// Advances `states` (at the start of revolution `rev`) by one revolution with DOP853; a state
/// whose integration fails becomes NaN.
pub fn advance(instances: &[Instance], states: &mut [State<f64>], rev: u64, tol: Tolerances) {
    states
        .par_iter_mut()
        .zip(instances.par_iter())
        .for_each(|(y, inst)| {
            let map = RevolutionMap::new(inst, tol);
            *y = match map.step(rev, *y, 0.0, &mut StepStats::default(), None) {
                Ok((y1, _)) => y1,
                Err(_) => [f64::NAN; DIM],
            };
        });
}

/// Integrates every instance with DOP853, in parallel.
pub fn run(
    instances: &[Instance],
    sched: Schedule,
    tol: Tolerances,
    progress: &AtomicU64,
) -> Vec<InstanceResult> {
    instances
        .par_iter()
        .map(|i| integrate_instance(i, sched, tol, progress))
        .collect()
}
