//! Per-instance analysis: the largest Lyapunov exponent on the run's own engine, the motion
//! class, amplitude statistics and spectral lines, the rows of summary.csv.

use super::classify::{
    DecidedBy, Evidence, K01_CHAOS, Motion, Psi, Sign, Thresholds, Verdict, classify,
    detect_period, lyapunov_sign,
};
use super::indicators::zero_one_k;
use super::lyapunov::{Benettin, LyapunovEstimate};
use super::settle::Settling;
use super::spectrum::{amplitude_spectrum, dominant_lines};
use super::torus::ball_pass_rotation;
use crate::engine::backend::Engine;
use crate::error::Result;
use crate::integrate::ensemble::{DenseSpectrum, DenseWindow, Instance, InstanceResult, Precision};
use crate::integrate::fixed;
use crate::integrate::loads::Loads;
use crate::integrate::pairs::{PairEnd, Pairs, Round};
use crate::model::equations::{DIM, State, XP, YP};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Settings of the per-instance analysis.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct AnalysisSettings {
    /// Forcing periods (revolutions) of the Benettin run; 0 skips the exponent.
    pub lyapunov_revs: u32,
    /// Scaled initial separation (state scaled by γ and γω).
    pub d0: f64,
    /// Longest Benettin run an open verdict is extended to (revolutions).
    pub max_revs: u32,
    /// Latest revolution a record may start at while its instance settles
    /// (commands::settling); at most the schedule's transient means no instance continues.
    #[serde(default)]
    pub max_transient_revs: u64,
    #[serde(skip)]
    pub thresholds: Thresholds,
}

impl AnalysisSettings {
    /// d0 well above the precision's rounding of the scaled state (~10: displacements of ~10 γ)
    /// and well inside the linear range.
    pub fn for_precision(p: Precision, lyapunov_revs: u32) -> Self {
        let d0 = if p == Precision::F32 { 1e-3 } else { 1e-6 };
        AnalysisSettings {
            lyapunov_revs,
            d0,
            max_revs: MAX_LYAPUNOV_REVS,
            max_transient_revs: MAX_TRANSIENT_REVS,
            thresholds: Thresholds::default(),
        }
    }
}

/// Where the model holds: the Hertz law Q = k_b·δ^1.5 is a small-deformation result (a contact
/// small beside the ball), and the Jeffcott rotor's displacements are a bearing's micrometres.
/// A recorded window beyond either bound is reported as outside the model's range, not
/// classified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelRange {
    /// Largest ball deflection δ = (Q_peak/k_b)^(2/3), as a fraction of the ball radius.
    pub deflection_per_radius: f64,
    /// Largest displacement of any mass, m.
    pub displacement_m: f64,
}

/// 1 % of the ball radius (60 μm for the 6306's 5.95 mm balls; its rated static load deflects
/// a ball by about 15 μm), and a millimetre (200 clearances of the preset).
pub const MODEL_RANGE: ModelRange = ModelRange {
    deflection_per_radius: 0.01,
    displacement_m: 1e-3,
};

/// The peak ball deflection over the record window, m: from the peak ball load where the loads
/// were accumulated, else from the sampled journal positions (δ = |r| − γ).
pub fn peak_deflection(inst: &Instance, r: &InstanceResult) -> f64 {
    let p = &inst.params;
    match &r.loads {
        Some(l) => {
            let q = l.bearings[0].peak_ball_n.max(l.bearings[1].peak_ball_n);
            (q.max(0.0) / p.k_b).powf(2.0 / 3.0)
        }
        None => {
            r.samples
                .iter()
                .flat_map(|s| [s[0].hypot(s[1]), s[4].hypot(s[5])])
                .fold(0.0, f64::max)
                - p.gamma
        }
    }
    .max(0.0)
}

/// Whether an integrated instance stayed inside `range` over its record window.
pub fn in_model_range(inst: &Instance, r: &InstanceResult, range: &ModelRange) -> bool {
    let displacement = r
        .samples
        .iter()
        .flat_map(|s| s[..6].iter().map(|v| v.abs()))
        .fold(0.0, f64::max);
    peak_deflection(inst, r) <= range.deflection_per_radius * inst.params.r_b
        && displacement <= range.displacement_m
}

/// Smallest, largest and mean value of one coordinate over the Poincaré set, m.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Extent {
    pub min: f64,
    pub max: f64,
    pub mean: f64,
}

impl Extent {
    /// Of component `c` of `samples` (NaN for an empty set).
    pub fn of(samples: &[State<f64>], c: usize) -> Extent {
        let v = samples.iter().map(|s| s[c]);
        let n = samples.len().max(1) as f64;
        Extent {
            min: v.clone().fold(f64::NAN, f64::min),
            max: v.clone().fold(f64::NAN, f64::max),
            mean: v.sum::<f64>() / n,
        }
    }

    /// max − min.
    pub fn size(&self) -> f64 {
        self.max - self.min
    }
}

/// A spectral line: frequency (unit given where it is used) and amplitude, m.
pub type Line = (f64, f64);

/// One row of summary.csv.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub omega: f64,
    pub ic: u32,
    /// Parameter cell (0 unless the ensemble varies model parameters).
    pub cell: u32,
    pub motion: Motion,
    /// The tests that decided `motion` (or why none could).
    pub decided_by: DecidedBy,
    /// Times each locked curve covers the ball-pass phase (0 unless locked by the ψ-curve test).
    pub psi_cover: u32,
    /// Smallest roughness of the ψ-curve test: ≈ 0 curves over ψ, 0.2–0.7 a band or a cloud
    /// (NaN where not run).
    pub psi_roughness: f64,
    pub lyapunov: Option<LyapunovEstimate>,
    /// K of the 0–1 test on the scaled x_p stroboscopic sequence (≈ 1 chaos, ≈ 0 regular).
    pub k01: f64,
    /// Whether λ1 and the 0–1 test say the same (chaotic or not); true where K is undefined.
    pub indicators_agree: bool,
    /// Separated pieces of the Poincaré set (k for period-k or a k-curve torus, 0 chaotic).
    pub pieces: u32,
    /// Extents of x_p, y_p, x_R, y_R over the Poincaré set (the order of summary.csv).
    pub extents: [Extent; 4],
    /// Two strongest lines of the x_p Poincaré sequence: (cycles per revolution, amplitude m).
    pub lines: [Line; 2],
    /// Two strongest lines of x_p over a densely sampled window: (Hz, amplitude m); NaN when
    /// not computed.
    pub lines_hz: [Line; 2],
    /// Attractor label among the initial conditions at this speed (0 with a single IC).
    pub attractor: usize,
    /// Peak-to-peak x_p over the dense window, m (NaN when not computed).
    pub xp_pp_dense: f64,
    /// Bearing loads over the record window (None for a failed instance or a one-sample record).
    pub loads: Option<Loads>,
    /// Peak ball deflection over the record window, m (what `ModelRange` bounds).
    pub peak_deflection_m: f64,
    /// How the record came to be judged (commands::settling); None where no settling ran (a
    /// checkpoint written before it).
    #[serde(default)]
    pub settling: Option<Settling>,
}

impl Summary {
    /// The x_p extent over the Poincaré set.
    pub fn x_p(&self) -> &Extent {
        &self.extents[0]
    }

    /// λ1 and its standard error in 1/s (NaN when not computed).
    pub fn lyapunov_per_second(&self) -> (f64, f64) {
        let period = std::f64::consts::TAU / self.omega;
        self.lyapunov
            .map(|l| (l.per_second(period), l.std_err / period))
            .unwrap_or((f64::NAN, f64::NAN))
    }
}

pub use crate::integrate::ensemble::scale;

/// `samples` divided by the instance's scale, component by component.
pub fn scaled(inst: &Instance, samples: &[State<f64>]) -> Vec<State<f64>> {
    let sc = scale(inst);
    samples
        .iter()
        .map(|s| std::array::from_fn(|c| s[c] / sc[c]))
        .collect()
}

/// The verdict on one instance's scaled samples, and whether λ1 and the 0–1 test agree on
/// chaos (true where either is missing).
fn motion_of(scaled: &[State<f64>], ev: &Evidence, th: &Thresholds) -> (Verdict, bool) {
    let v = classify(scaled, ev, th);
    let lyap_chaos = ev.lyap.map(|l| lyapunov_sign(&l, th) == Sign::Positive);
    let agree = !ev.k01.is_finite()
        || matches!(v.motion, Motion::Failed)
        || lyap_chaos.is_none_or(|c| c == (ev.k01 > K01_CHAOS));
    (v, agree)
}

/// The summary row of one instance whose exponent is `lyap`; `more_xp` continues its scaled x_p
/// sequence past the record (the Benettin reference), for the 0–1 test.
fn summarize(
    inst: &Instance,
    r: &InstanceResult,
    lyap: Option<LyapunovEstimate>,
    more_xp: &[f64],
    set: &AnalysisSettings,
) -> Summary {
    let sc = scaled(inst, &r.samples);
    let phi: Vec<f64> = sc
        .iter()
        .map(|s| s[XP])
        .chain(more_xp.iter().copied())
        .take(MAX_K01_SAMPLES)
        .collect();
    let k01 = zero_one_k(&phi);
    let not_classified = |motion| Verdict {
        motion,
        decided_by: DecidedBy::NotClassified,
        psi_cover: 0,
        psi_roughness: f64::NAN,
    };
    let (verdict, indicators_agree) = if r.status.is_ok() && !in_model_range(inst, r, &MODEL_RANGE)
    {
        (not_classified(Motion::OutOfRange), true)
    } else if r.status.is_ok() {
        let ev = Evidence {
            lyap: if set.lyapunov_revs > 0 { lyap } else { None },
            k01,
            psi: Some(Psi {
                rotation: ball_pass_rotation(inst.params.cage_ratio, inst.params.n_b),
                observable: &phi,
            }),
        };
        motion_of(&sc, &ev, &set.thresholds)
    } else {
        (not_classified(Motion::Failed), true)
    };
    let motion = verdict.motion;
    let xp: Vec<f64> = r.samples.iter().map(|s| s[XP]).collect();
    let (f, a) = amplitude_spectrum(&xp, 1.0);
    let mut lines = [(f64::NAN, f64::NAN); 2];
    for (k, line) in dominant_lines(&f, &a, 2).into_iter().enumerate() {
        lines[k] = line;
    }
    Summary {
        omega: inst.omega,
        ic: inst.ic,
        cell: inst.cell,
        motion,
        decided_by: verdict.decided_by,
        psi_cover: verdict.psi_cover,
        psi_roughness: verdict.psi_roughness,
        lyapunov: lyap,
        k01,
        indicators_agree,
        pieces: motion.pieces(&sc),
        extents: [XP, YP, 0, 1].map(|c| Extent::of(&r.samples, c)),
        lines,
        lines_hz: [(f64::NAN, f64::NAN); 2],
        attractor: 0,
        xp_pp_dense: f64::NAN,
        loads: r.loads,
        peak_deflection_m: if r.status.is_ok() {
            peak_deflection(inst, r)
        } else {
            f64::NAN
        },
        settling: None,
    }
}

/// Most revolutions a Benettin run is extended to while its verdict stays open, by default.
pub const MAX_LYAPUNOV_REVS: u32 = 3200;

/// Latest revolution a record may start at while its instance settles, by default
/// (--max-transient-revs): the default preset's slowest contraction near its flip (λ1 = −3.5
/// 1/s at 2216 rad/s) needs about 1,300 revolutions, eight default transients are 4,000.
pub const MAX_TRANSIENT_REVS: u64 = 4000;

/// Most instances whose Benettin rounds run at once (their continued x_p, up to MAX_K01_SAMPLES
/// values each, is on the host meanwhile).
pub const LYAPUNOV_GROUP: usize = 1 << 17;

/// Most stroboscopic x_p values the 0–1 test is given per instance.
pub const MAX_K01_SAMPLES: usize = 2000;

/// λ1 of each instance `idx` (ok ones) from its final state, in rounds on `engine`: a first run of
/// `set.lyapunov_revs`, then, for the instances that are not periodic and whose verdict is still
/// open (`lyapunov_open`) or positive against a regular 0–1 test, runs doubled until decided or
/// `set.max_revs`. Also returns the
/// reference trajectory's scaled x_p once per revolution: it continues the recorded samples on
/// the attractor, so the 0–1 test gets a longer sequence at no cost; and where `dense` is given
/// and the engine keeps it in the first round, each reference's dense window from that round.
#[allow(
    clippy::too_many_arguments,
    reason = "the chunk, the instances to run and where they start, the settings, the dense window to keep and the progress counter are each separate inputs"
)]
fn lyapunov_rounds(
    engine: &mut dyn Engine,
    insts: &[Instance],
    inputs: &[Option<LyapunovInput>],
    idx: &[usize],
    next_rev: u64,
    set: &AnalysisSettings,
    dense: Option<DenseWindow>,
    progress: &AtomicU64,
) -> Result<Lyapunovs> {
    if idx.is_empty() {
        return Ok(Lyapunovs::default());
    }
    let input = |i: usize| inputs[i].as_ref().expect("idx lists instances with inputs");
    let scales: Vec<State<f64>> = idx.iter().map(|&i| scale(&insts[i])).collect();
    let periodic: Vec<bool> = idx.iter().map(|&i| input(i).periodic).collect();
    // Where the engine ran every first round in its run's tail, the run goes on from there.
    let firsts: Option<Vec<&FirstRound>> = idx.iter().map(|&i| input(i).first.as_ref()).collect();
    let (mut b, mut revs, mut xp) = match &firsts {
        Some(f) => {
            let starts: Vec<State<f64>> = f.iter().map(|f| f.state).collect();
            let ends: Vec<PairEnd> = f.iter().map(|f| f.pair).collect();
            (
                Benettin::resumed(&starts, &ends, &scales, set.d0),
                set.lyapunov_revs,
                f.iter().map(|f| f.xp.clone()).collect(),
            )
        }
        None => {
            let starts: Vec<State<f64>> = idx.iter().map(|&i| input(i).start).collect();
            (
                Benettin::<DIM>::new(&starts, &scales, set.d0),
                0,
                vec![Vec::new(); idx.len()],
            )
        }
    };
    // Positions (into idx) of the instances still in `b`.
    let mut live: Vec<usize> = (0..idx.len()).collect();
    let mut kept: Vec<Option<DenseSpectrum>> = Vec::new();
    let mut est = if firsts.is_some() {
        b.estimates()
    } else {
        Vec::new()
    };
    loop {
        if revs > 0 {
            if 2 * revs > set.max_revs {
                break;
            }
            // Extended: an open λ1, and a positive one the 0–1 test does not (yet) bear out:
            // both indicators get a longer record before the class can be "undetermined". K of
            // the continuation alone decides this (it does not depend on the scale of x_p).
            let keep: Vec<bool> = live
                .iter()
                .map(|&j| {
                    !periodic[j]
                        && est[j].is_some_and(|l| match lyapunov_sign(&l, &set.thresholds) {
                            Sign::Open => true,
                            Sign::Positive => zero_one_k(&xp[j]) <= K01_CHAOS,
                            _ => false,
                        })
                })
                .collect();
            b.retain(&keep);
            live = live
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(j, _)| *j)
                .collect();
            if live.is_empty() {
                break;
            }
        }
        let refs: Vec<Instance> = live.iter().map(|&j| insts[idx[j]].clone()).collect();
        let mut xp_live: Vec<Vec<f64>> = live.iter().map(|&j| std::mem::take(&mut xp[j])).collect();
        // The first round starts where a dense window after the record would: the engine may
        // keep that window from it.
        let ask = dense.filter(|_| revs == 0);
        // Whole rounds on the engine: the GPU renormalises in its kernel, with no host round trip
        // per revolution.
        let mut round = |p: &mut Pairs<DIM>, r: Round| -> Result<()> {
            let got =
                engine.benettin_round(&refs, p, next_rev, r, &mut xp_live, MAX_K01_SAMPLES, ask)?;
            if let Some(got) = got {
                // The first round runs every position of idx, in order.
                kept = got.into_iter().map(Some).collect();
            }
            progress.fetch_add(2 * p.len() as u64 * r.periods as u64, Ordering::Relaxed);
            Ok(())
        };
        if revs == 0 {
            b.run(set.lyapunov_revs, &mut round)?
        } else {
            b.extend(&mut round)?
        }
        for (&j, v) in live.iter().zip(xp_live) {
            xp[j] = v;
        }
        revs = if revs == 0 {
            set.lyapunov_revs
        } else {
            2 * revs
        };
        let now = b.estimates();
        if est.is_empty() {
            est = now;
        } else {
            for (&j, e) in live.iter().zip(now) {
                est[j] = e;
            }
        }
    }
    for (v, &i) in xp.iter_mut().zip(idx) {
        let g = insts[i].params.gamma;
        v.iter_mut().for_each(|x| *x /= g);
    }
    if kept.is_empty() {
        kept = vec![None; idx.len()];
    }
    Ok(Lyapunovs {
        est,
        xp,
        dense: kept,
    })
}

/// Per instance: λ1 (None where not computed or failed), the continued stroboscopic x_p in
/// units of the clearance, and the dense window the first Benettin round kept (None where it
/// kept none).
#[derive(Clone, Debug, Default)]
pub struct Lyapunovs {
    pub est: Vec<Option<LyapunovEstimate>>,
    pub xp: Vec<Vec<f64>>,
    pub dense: Vec<Option<DenseSpectrum>>,
}

/// What λ1 needs from one instance's record: where the Benettin run starts (the final state, on
/// the attractor) and whether the record is already periodic (then no extended rounds).
#[derive(Clone, Debug)]
pub struct LyapunovInput {
    pub start: State<f64>,
    pub periodic: bool,
    /// The first round, where the engine ran it in the run's own tail (`Tracking`).
    pub first: Option<FirstRound>,
}

/// A first Benettin round of `lyapunov_revs` periods run in the tail of the record's own
/// integration: where the reference and its partner ended, and the reference's x_p (m) once a
/// period (the continuation `benettin_round` would have collected).
#[derive(Clone, Debug)]
pub struct FirstRound {
    pub state: State<f64>,
    pub pair: PairEnd,
    pub xp: Vec<f64>,
}

/// The λ1 inputs of each result (None for a failed instance), so that a chunk's results can be
/// dropped, batch by batch, before its Benettin rounds run.
pub fn lyapunov_inputs(
    insts: &[Instance],
    results: &[InstanceResult],
    set: &AnalysisSettings,
) -> Vec<Option<LyapunovInput>> {
    insts
        .par_iter()
        .zip(results.par_iter())
        .map(|(inst, r)| {
            let start = *r.samples.last().filter(|_| r.status.is_ok())?;
            let first = r.tail.as_ref().and_then(|t| {
                let pair = t.pair.filter(|p| p.periods == set.lyapunov_revs)?;
                Some(FirstRound {
                    state: t.state,
                    pair,
                    xp: t.xp.iter().take(MAX_K01_SAMPLES).copied().collect(),
                })
            });
            Some(LyapunovInput {
                start,
                periodic: detect_period(&scaled(inst, &r.samples), &set.thresholds).is_some(),
                first,
            })
        })
        .collect()
}

/// λ1 of every instance with an input, from revolution `next_rev` on `engine` (extended while
/// undecided), and the continued stroboscopic x_p for the 0–1 test; empty estimates where
/// `set.lyapunov_revs` is 0.
pub fn lyapunov_chunk(
    engine: &mut dyn Engine,
    insts: &[Instance],
    inputs: &[Option<LyapunovInput>],
    next_rev: u64,
    set: &AnalysisSettings,
    dense: Option<DenseWindow>,
    progress: &AtomicU64,
) -> Result<Lyapunovs> {
    let ok: Vec<usize> = (0..insts.len()).filter(|&i| inputs[i].is_some()).collect();
    let mut out = Lyapunovs {
        est: vec![None; insts.len()],
        xp: vec![Vec::new(); insts.len()],
        dense: vec![None; insts.len()],
    };
    if set.lyapunov_revs > 0 {
        // The continued x_p is on the host for a whole group: groups of LYAPUNOV_GROUP bound it.
        for group in ok.chunks(LYAPUNOV_GROUP) {
            let l = lyapunov_rounds(engine, insts, inputs, group, next_rev, set, dense, progress)?;
            for (((&i, e), x), d) in group.iter().zip(l.est).zip(l.xp).zip(l.dense) {
                (out.est[i], out.xp[i], out.dense[i]) = (e, x, d);
            }
        }
    }
    Ok(out)
}

/// Classes, extents and stroboscopic lines of each instance, given its λ1 and continued x_p.
pub fn summarize_chunk(
    insts: &[Instance],
    results: &[InstanceResult],
    lyap: &[Option<LyapunovEstimate>],
    more: &[Vec<f64>],
    set: &AnalysisSettings,
) -> Vec<Summary> {
    // Classification, spectra and the 0–1 test are independent per instance: spread over cores.
    (0..insts.len())
        .into_par_iter()
        .map(|i| summarize(&insts[i], &results[i], lyap[i], &more[i], set))
        .collect()
}

/// Analyses one chunk: λ1 of every ok instance from its final state (on the attractor) with
/// `engine`, whose next revolution is `next_rev` (extended while undecided); then classes,
/// extents and stroboscopic lines.
pub fn analyze_chunk(
    engine: &mut dyn Engine,
    insts: &[Instance],
    results: &[InstanceResult],
    next_rev: u64,
    set: &AnalysisSettings,
    progress: &AtomicU64,
) -> Result<Vec<Summary>> {
    let inputs = lyapunov_inputs(insts, results, set);
    let l = lyapunov_chunk(engine, insts, &inputs, next_rev, set, None, progress)?;
    Ok(summarize_chunk(insts, results, &l.est, &l.xp, set))
}

/// Sweeps up to this many instances get dense spectral lines in summary.csv (a CPU cost of
/// DENSE_REVS revolutions per instance).
pub const DENSE_LIMIT: u64 = 20_000;
/// Revolutions of the dense window behind summary.csv's f1_hz … a2_m and the waterfall.
pub const DENSE_REVS: u64 = 64;
/// Speeds shown in the waterfall at most.
pub const WATERFALL_SPEEDS: usize = 41;

/// Amplitude spectrum of a dense x_p window (m, one value per step of `steps_per_rev` a
/// revolution): (frequency / (ω/2π), amplitude m), and its peak-to-peak x_p (m).
pub fn spectrum_of(xp: &[f64], steps_per_rev: u32) -> (Vec<f64>, Vec<f64>, f64) {
    let (f, a) = amplitude_spectrum(xp, 1.0 / steps_per_rev as f64);
    let pp = xp.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - xp.iter().cloned().fold(f64::INFINITY, f64::min);
    (f, a, pp)
}

/// Amplitude spectrum of x_p over `revs` revolutions sampled at every step (CPU, f64 RK4) from
/// `start` at revolution `start_rev` (see `spectrum_of`).
pub fn dense_spectrum(
    inst: &Instance,
    start: State<f64>,
    start_rev: u64,
    revs: u64,
    steps_per_rev: u32,
) -> (Vec<f64>, Vec<f64>, f64) {
    let dense = fixed::dense(inst, start, start_rev, revs, steps_per_rev);
    let xp: Vec<f64> = dense[..dense.len() - 1].iter().map(|s| s[XP]).collect();
    spectrum_of(&xp, steps_per_rev)
}

/// The tail a pass asks of each run past its record (integrate::ensemble::Tracking): λ1's
/// first round of `lyapunov_revs` revolutions, else the dense window alone (where `dense`); and
/// whether the dense window lies in it (it needs DENSE_REVS revolutions).
pub fn tail_plan(lyapunov_revs: u32, dense: bool) -> (u32, bool) {
    let revs = if lyapunov_revs > 0 {
        lyapunov_revs
    } else if dense {
        DENSE_REVS as u32
    } else {
        0
    };
    (revs, dense && DENSE_REVS <= revs as u64)
}

/// Highest order (frequency / (ω/2π)) of the waterfall's spectra.
pub const WATERFALL_ORDER: f64 = 4.0;

/// What a dense x_p window (m, one value per step of `steps_per_rev` a revolution) of `inst`
/// leaves for the summary and the waterfall: the one reduction of every dense window, whether an
/// engine ran it beside the record (`Tracking::dense`) or after it.
pub fn dense_of(inst: &Instance, xp: &[f64], steps_per_rev: u32) -> DenseSpectrum {
    let (f, a, pp) = spectrum_of(xp, steps_per_rev);
    let f_rev = inst.omega / std::f64::consts::TAU;
    let mut lines_hz = [(f64::NAN, f64::NAN); 2];
    for (k, (fr, am)) in dominant_lines(&f, &a, 2).into_iter().enumerate() {
        lines_hz[k] = (fr * f_rev, am);
    }
    DenseSpectrum {
        xp_pp: pp,
        lines_hz,
        low: f
            .into_iter()
            .zip(a)
            .filter(|p| p.0 <= WATERFALL_ORDER)
            .collect(),
    }
}

/// Most instances whose dense windows are on the host at once (DENSE_REVS × 256 values each).
pub const DENSE_GROUP: usize = 256;

/// The dense window of `revs` revolutions from each (instance, state at revolution
/// `start_rev`), integrated by `engine` (`Engine::dense_xp`) DENSE_GROUP at a time and reduced
/// by `dense_of` as soon as it is on the host.
fn dense_spectra(
    engine: &mut dyn Engine,
    insts: &[Instance],
    starts: &[State<f64>],
    start_rev: u64,
    revs: u64,
    steps_per_rev: u32,
) -> Result<Vec<DenseSpectrum>> {
    let mut out = Vec::with_capacity(insts.len());
    for (gi, gs) in insts.chunks(DENSE_GROUP).zip(starts.chunks(DENSE_GROUP)) {
        let xps = engine.dense_xp(gi, gs, start_rev, revs, steps_per_rev)?;
        out.par_extend(
            xps.into_par_iter()
                .zip(gi.par_iter())
                .map(|(xp, inst)| dense_of(inst, &xp, steps_per_rev)),
        );
    }
    Ok(out)
}

/// Fills `lines_hz` and `xp_pp_dense` of each ok row from its dense window: the one the engine
/// kept beside the record (or, `kept`, in the first Benettin round) where it did, else one
/// integrated after the final sample.
#[allow(
    clippy::too_many_arguments,
    reason = "the batch (instances, results, rows, kept windows) and where a missing window starts"
)]
pub fn add_dense_lines(
    engine: &mut dyn Engine,
    insts: &[Instance],
    results: &[InstanceResult],
    kept: &[Option<DenseSpectrum>],
    rows: &mut [Summary],
    start_rev: u64,
    steps_per_rev: u32,
) -> Result<()> {
    let ok: Vec<usize> = (0..insts.len())
        .filter(|&i| results[i].status.is_ok() && !results[i].samples.is_empty())
        .collect();
    let window = |i: usize| dense_of_result(&results[i]).or(kept.get(i)?.as_ref());
    let missing: Vec<usize> = ok
        .iter()
        .copied()
        .filter(|&i| window(i).is_none())
        .collect();
    let sel: Vec<Instance> = missing.iter().map(|&i| insts[i].clone()).collect();
    let starts: Vec<State<f64>> = missing
        .iter()
        .map(|&i| *results[i].samples.last().expect("non-empty"))
        .collect();
    let mut after =
        dense_spectra(engine, &sel, &starts, start_rev, DENSE_REVS, steps_per_rev)?.into_iter();
    for &i in &ok {
        let fill = |rows: &mut [Summary], d: &DenseSpectrum| {
            rows[i].xp_pp_dense = d.xp_pp;
            rows[i].lines_hz = d.lines_hz;
        };
        match window(i) {
            Some(d) => fill(rows, d),
            None => fill(rows, &after.next().expect("one window per missing row")),
        }
    }
    Ok(())
}

/// The dense window an engine kept in the tail of `r`'s run, if it did.
pub fn dense_of_result(r: &InstanceResult) -> Option<&DenseSpectrum> {
    r.tail.as_ref()?.dense.as_ref()
}

/// A waterfall speed: an instance and its final state, and its dense spectrum where the engine
/// kept one beside the record.
pub type Pick = (Instance, State<f64>, Option<Vec<Line>>);

/// Dense x_p spectra up to WATERFALL_ORDER ω/2π of each pick, for the waterfall:
/// (ω, [(frequency / (ω/2π), amplitude m)]); a pick without one gets a window of `revs`
/// revolutions from its final state at revolution `start_rev`.
pub fn waterfall_spectra(
    engine: &mut dyn Engine,
    picks: &[Pick],
    start_rev: u64,
    revs: u64,
    steps_per_rev: u32,
) -> Result<Vec<(f64, Vec<Line>)>> {
    let missing: Vec<&Pick> = picks.iter().filter(|p| p.2.is_none()).collect();
    let insts: Vec<Instance> = missing.iter().map(|p| p.0.clone()).collect();
    let starts: Vec<State<f64>> = missing.iter().map(|p| p.1).collect();
    let mut after =
        dense_spectra(engine, &insts, &starts, start_rev, revs, steps_per_rev)?.into_iter();
    Ok(picks
        .iter()
        .map(|p| {
            let low = match &p.2 {
                Some(low) => low.clone(),
                None => after.next().expect("one window per missing pick").low,
            };
            (p.0.omega, low)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::cpu::CpuEngine;
    use crate::integrate::ensemble::{DenseWindow, Schedule, Tracking};
    use crate::model::config::Config;

    #[test]
    fn the_runs_tail_gives_the_analysis_what_integrating_after_the_record_gave_bit_for_bit() {
        // Default preset, short runs: some speeds leave λ1 open after the first round (extended
        // from the tail's ends), 2450 rad/s does not.
        let cfg = Config::preset();
        let sched = Schedule {
            steps_per_rev: 256,
            transient_revs: 200,
            record_revs: 40,
        };
        let insts: Vec<Instance> = [1955.0, 2200.0, 2205.0, 2450.0]
            .iter()
            .map(|&w| Instance::new(&cfg, w, 0, [0.0; DIM]))
            .collect();
        let set = AnalysisSettings {
            max_revs: 320,
            ..AnalysisSettings::for_precision(Precision::F64, 80)
        };
        let mut engine = CpuEngine::rk4_f64(sched, "test");
        let reduce = |i: &Instance, xp: &[f64]| dense_of(i, xp, sched.steps_per_rev);
        let track = Tracking {
            revs: set.lyapunov_revs,
            pair_d0: Some(set.d0),
            dense: Some(DenseWindow {
                revs: DENSE_REVS as u32,
                reduce: &reduce,
            }),
        };
        let p = AtomicU64::new(0);
        let n = insts.len();
        let after = engine.integrate(&insts, &p).unwrap().take(0..n).unwrap();
        let tailed = engine
            .integrate_tracking(&insts, &track, &p)
            .unwrap()
            .take(0..n)
            .unwrap();
        let rows = |results: &[InstanceResult], engine: &mut CpuEngine| {
            let next = sched.total_revs();
            let mut rows = analyze_chunk(engine, &insts, results, next, &set, &p).unwrap();
            add_dense_lines(engine, &insts, results, &[], &mut rows, next, 256).unwrap();
            rows
        };
        let (ra, rb) = (rows(&after, &mut engine), rows(&tailed, &mut engine));
        for ((a, b), (ta, tb)) in ra.iter().zip(&rb).zip(after.iter().zip(&tailed)) {
            let tail = tb.tail.as_ref().expect("the CPU engine follows the tail");
            assert!(ta.tail.is_none());
            assert_eq!(tail.xp.len(), set.lyapunov_revs as usize);
            assert!(tail.dense.is_some() && tail.pair.is_some_and(|p| p.ok));
            // The record is the run's without a tail; the analysis the same to the bit (Debug
            // prints every f64 exactly).
            assert_eq!((&ta.samples, &ta.loads), (&tb.samples, &tb.loads));
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{} rad/s", a.omega);
        }
        let revs: Vec<u32> = rb.iter().map(|r| r.lyapunov.unwrap().revs).collect();
        assert!(
            revs.contains(&80) && revs.iter().any(|&r| r > 80),
            "both a first round alone and extensions from the tail's ends: {revs:?}"
        );
    }
}
