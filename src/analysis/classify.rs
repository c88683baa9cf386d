//! Motion classes of a rotor forced on a torus (unbalance at ω, ball passage at N_b ω_c), from
//! its stroboscopic set, the ball-pass phase of each sample, the largest Lyapunov exponent and
//! the 0–1 test. Each class names the tests that decided it (`DecidedBy`); where they disagree,
//! or the evidence stays within its errors after the longest run, the class is "undetermined".
//!
//! The tests and their thresholds:
//! - repeat: the smallest k ≤ 64 with max_n |s_{n+k} − s_n| ≤ max(rel_tol·E, abs_tol) in every
//!   scaled component, where E is the set's extent (largest max − min over components). abs_tol
//!   (1e-4 of the scale: 0.5 nm with the clearance as scale) stands for numerical noise, well
//!   above f32 rounding (~1e-12 m) and below any physical amplitude; rel_tol 1e-3 separates a
//!   period-2 orbit 50 μm across from a closed curve 50 nm across. A repeat means the
//!   ball-passage content is below that resolution: period-k outright.
//! - ψ-curve (analysis::torus): k subsequences, each a smooth closed curve over the ball-pass
//!   phase (covering it up to twice), on the earlier samples and the later ones alike: the
//!   response is locked to the forcing torus. A lock that no λ1 < 0 confirms counts only up to
//!   LONE_LOOPS ψ-loops (k·cover).
//! - λ1 (Benettin): its sign is significant where |λ1| > max(chaos_per_rev, 3·std_err) per
//!   forcing period (an e-fold every 100 periods at least, and by three standard errors);
//!   "near zero" where |λ1| and its standard error are both ≤ chaos_per_rev; "open" otherwise.
//!   A locked response has λ1 < 0, a 3-torus λ1 = 0 (its own phase neither grows nor shrinks),
//!   chaos λ1 > 0.
//! - 0–1 test (analysis::indicators): K > 0.5 says chaos.
//! - forcing repeat: where ψ returns after L revolutions (a rational N_b ρ_c), a response with
//!   λ1 < 0 that repeats after m·L (m = 1, 2, …) is a periodic orbit of the forcing:
//!   locked, k the pieces its map visits in turn (analysis::indicators::order_of_visits),
//!   though no ψ-curve resolves it.
//!
//! The classes: period-k (locked: a repeat, or k ψ-curves each covering ψ once, with λ1 not
//! significantly above 0); doubled-torus-k (locked: k ψ-curves each covering ψ twice, the map's
//! k pieces after a torus doubling); quasi-periodic (a 3-torus: no ψ-curve, λ1 near zero, K
//! regular); chaotic (no ψ-curve, λ1 > 0 with K chaotic, K chaotic while λ1 is open, or λ1
//! positive by LYAPUNOV_DECIDES standard errors over LYAPUNOV_DECIDES_REVS revolutions whatever
//! K says); undetermined (every other combination).

use super::indicators::order_of_visits;
use super::lyapunov::LyapunovEstimate;
use super::torus::{Lock, Locking, locking};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Motion {
    /// Locked to the forcing torus: k closed curves (or points) over ψ, visited in turn (the
    /// paper's period-k).
    Periodic(u32),
    /// Locked to the forcing torus: k closed curves visited in turn, each covering ψ twice (a
    /// response at half the ball-pass frequency, born in a torus doubling). The map shows k
    /// pieces, not 2k: every other sample runs over both sheets of a curve.
    Doubled(u32),
    /// A 3-torus: a frequency of the response's own beside ω and N_b ω_c.
    QuasiPeriodic,
    Chaotic,
    /// The tests disagree, or stay within their errors after the longest run (`DecidedBy`
    /// says which).
    Undetermined,
    Failed,
    /// Integrated, but outside the range the model holds in (analysis::summary::ModelRange):
    /// no class is claimed for it.
    OutOfRange,
}

impl Motion {
    pub fn label(&self) -> String {
        match self {
            Motion::Periodic(k) => format!("period-{k}"),
            Motion::Doubled(k) => format!("doubled-torus-{k}"),
            Motion::QuasiPeriodic => "quasi-periodic".into(),
            Motion::Chaotic => "chaotic".into(),
            Motion::Undetermined => "undetermined".into(),
            Motion::Failed => "diverged/failed".into(),
            Motion::OutOfRange => "outside-model-range".into(),
        }
    }
    /// k of a locked class (the pieces its map shows), 0 otherwise.
    pub fn period(&self) -> u32 {
        match self {
            Motion::Periodic(k) | Motion::Doubled(k) => *k,
            _ => 0,
        }
    }
    /// Locked to the forcing torus (period-k or a doubled torus).
    pub fn locked(&self) -> bool {
        self.period() > 0
    }
    /// Separated pieces of a Poincaré set (scaled samples, in visiting order) of this class: k
    /// for a locked class, the number of bands or curves visited in turn for a quasi-periodic or
    /// undetermined set, 0 for chaotic or failed.
    pub fn pieces<const D: usize>(self, samples: &[[f64; D]]) -> u32 {
        match self {
            Motion::Periodic(k) | Motion::Doubled(k) => k,
            Motion::QuasiPeriodic | Motion::Undetermined => order_of_visits(samples),
            Motion::Chaotic | Motion::Failed | Motion::OutOfRange => 0,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Thresholds {
    pub rel_tol: f64,
    pub abs_tol: f64,
    pub max_period: u32,
    pub chaos_per_rev: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            rel_tol: 1e-3,
            abs_tol: 1e-4,
            max_period: 64,
            chaos_per_rev: 0.01,
        }
    }
}

/// The smallest period k whose k-shifted set matches itself, if any. `samples` are scaled.
pub fn detect_period<const D: usize>(samples: &[[f64; D]], th: &Thresholds) -> Option<u32> {
    if samples.len() < 2 {
        return None;
    }
    let tol = repeat_tolerance(samples, th);
    // Every k up to max_period needs at least as many shifted pairs as k itself.
    let kmax = (th.max_period as usize).min(samples.len() / 2);
    (1..=kmax.max(1))
        .find(|&k| repeats_after(samples, k, tol))
        .map(|k| k as u32)
}

/// The repeat test's tolerance on `samples`: rel_tol of their largest extent over the
/// components, at least abs_tol.
fn repeat_tolerance<const D: usize>(samples: &[[f64; D]], th: &Thresholds) -> f64 {
    let extent = (0..D)
        .map(|c| {
            let (lo, hi) = samples
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
                    (l.min(s[c]), h.max(s[c]))
                });
            hi - lo
        })
        .fold(0.0, f64::max);
    (th.rel_tol * extent).max(th.abs_tol)
}

/// Whether every sample lies within `tol` of the one `lag` before it, in every component.
fn repeats_after<const D: usize>(samples: &[[f64; D]], lag: usize, tol: f64) -> bool {
    samples
        .windows(lag + 1)
        .all(|w| (0..D).all(|c| (w[lag][c] - w[0][c]).abs() <= tol))
}

/// What λ1 says, against the thresholds (see the module's docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sign {
    Negative,
    NearZero,
    Positive,
    /// Not resolved: beyond chaos_per_rev in size but not by three standard errors, or within
    /// it but with a standard error beyond it.
    Open,
}

/// The sign of λ1 that `l` shows.
pub fn lyapunov_sign(l: &LyapunovEstimate, th: &Thresholds) -> Sign {
    let size = l.per_rev.abs();
    // Near zero only where the estimate is resolved that finely: 0.77 ± 5.12 1/s over 200
    // revolutions (configs/paper-like.toml at 1795 rad/s) could as well be −5 or +5 1/s.
    if size <= th.chaos_per_rev && l.std_err <= th.chaos_per_rev {
        Sign::NearZero
    } else if size <= 3.0 * l.std_err {
        Sign::Open
    } else if l.per_rev > 0.0 {
        Sign::Positive
    } else {
        Sign::Negative
    }
}

/// Whether λ1 leaves its verdict open: beyond the threshold in size but not by three standard
/// errors. A longer run decides it.
pub fn lyapunov_open(l: &LyapunovEstimate, th: &Thresholds) -> bool {
    lyapunov_sign(l, th) == Sign::Open
}

/// K above this says chaos (Gottwald & Melbourne's K is near 0 or near 1 in clear cases).
pub const K01_CHAOS: f64 = 0.5;

/// Which tests decided a class, or why none could: summary.csv's `decided_by`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DecidedBy {
    /// The set repeats after k samples.
    Repeat,
    /// k ψ-curves and λ1 < 0.
    CurveLyapunov,
    /// k ψ-curves; λ1 not computed, or not resolved from zero (and not positive).
    Curve,
    /// λ1 < 0 and the observable repeats after a multiple of the forcing's period (the
    /// revolutions after which ψ repeats: 130 on the 6306), though no ψ-curve is resolved: a
    /// periodic orbit of the forcing, k the pieces its map visits in turn.
    ForcingRepeat,
    /// λ1 and the 0–1 test agree.
    LyapunovZeroOne,
    /// λ1 alone (K undefined: too few samples).
    Lyapunov,
    /// The 0–1 test alone (λ1 open or not computed).
    ZeroOne,
    /// Undetermined: ψ-curves, but λ1 is above zero by more than 3 standard errors.
    CurveVsLyapunov,
    /// Chaotic: λ1 positive by LYAPUNOV_DECIDES standard errors over at least
    /// LYAPUNOV_DECIDES_REVS revolutions, while K stays regular (weak chaos under strong lines).
    LyapunovOverZeroOne,
    /// Undetermined: λ1 and the 0–1 test disagree.
    LyapunovVsZeroOne,
    /// Undetermined: λ1 < 0 but no ψ-curve resolved: locked at a higher order than the test
    /// tries (k > 16, or covering ψ more than twice), or a strange non-chaotic attractor (a
    /// fractal set with λ1 < 0, which quasi-periodically forced systems can have).
    NegativeNoCurve,
    /// Undetermined: λ1 open after the longest run and K regular (or undefined).
    Open,
    /// Undetermined: no λ1 and no K.
    Nothing,
    /// Failed or outside the model's range: no test run.
    NotClassified,
}

impl DecidedBy {
    pub fn label(&self) -> &'static str {
        match self {
            DecidedBy::Repeat => "repeat",
            DecidedBy::CurveLyapunov => "psi-curve+lyapunov",
            DecidedBy::Curve => "psi-curve",
            DecidedBy::ForcingRepeat => "forcing-repeat+lyapunov",
            DecidedBy::LyapunovZeroOne => "lyapunov+0-1",
            DecidedBy::Lyapunov => "lyapunov",
            DecidedBy::ZeroOne => "0-1",
            DecidedBy::CurveVsLyapunov => "psi-curve-vs-lyapunov",
            DecidedBy::LyapunovOverZeroOne => "lyapunov-over-0-1",
            DecidedBy::LyapunovVsZeroOne => "lyapunov-vs-0-1",
            DecidedBy::NegativeNoCurve => "lyapunov-negative-no-curve",
            DecidedBy::Open => "lyapunov-open",
            DecidedBy::Nothing => "no-evidence",
            DecidedBy::NotClassified => "-",
        }
    }
}

/// Everything a class rests on beside the samples.
#[derive(Clone, Copy, Debug)]
pub struct Evidence<'a> {
    /// λ1, None where it was not computed or could not be.
    pub lyap: Option<LyapunovEstimate>,
    /// K of the 0–1 test (NaN where undefined).
    pub k01: f64,
    /// The second forcing's phase and what the ψ-curve test reads; None for a system forced at
    /// one frequency only.
    pub psi: Option<Psi<'a>>,
}

/// The ψ-curve test's input: a scalar observable once per revolution (contiguous, from the
/// first sample on; summary uses the scaled x_p of the record and of the Benettin reference
/// after it, so that k up to MAX_LOCK_K has enough samples) and the ball-pass phase advance per
/// revolution, cycles (analysis::torus::ball_pass_rotation).
#[derive(Clone, Copy, Debug)]
pub struct Psi<'a> {
    pub rotation: f64,
    pub observable: &'a [f64],
}

/// A class and what it rests on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    pub motion: Motion,
    pub decided_by: DecidedBy,
    /// Times each locked curve covers ψ (0 unless locked by the ψ-curve test).
    pub psi_cover: u32,
    /// Smallest roughness of the ψ-curve test (≈ 0 curves, 0.2–0.7 a band or a cloud; NaN
    /// where not run).
    pub psi_roughness: f64,
}

/// The ψ-curve test on the whole observable and on its later half: a response still settling
/// (λ1 of a few 1/s leaves nanometres of transient after 500 revolutions) is rough over the
/// whole record, and splitting it into subsequences lowers the roughness that the drift adds
/// (coarser neighbours, same drift), which the whole-record test can mistake for a lock at a
/// larger k. Where the later half locks at a smaller k than the whole (or the whole not at
/// all), the later half is what the response settles to. (Default preset, 1955 rad/s: the whole
/// 400 samples lock at k = 2 with roughness 0.147, the later half at k = 1 with 0.04; after
/// 3000 transient revolutions the whole locks at k = 1 with 0.006.)
fn settled_locking(observable: &[f64], rotation: f64) -> Locking {
    let seq: Vec<[f64; 1]> = observable.iter().map(|&v| [v]).collect();
    let whole = locking(&seq, rotation);
    let late = locking(&seq[seq.len() / 2..], rotation);
    match (whole.lock, late.lock) {
        (None, Some(_)) => late,
        (Some(w), Some(l)) if l.order() < w.order() => late,
        _ => whole,
    }
}

/// The class of a lock, as the map shows it: k curves covering ψ once are period-k; k curves
/// covering it twice are a doubled torus of k pieces. A curve covering ψ twice is one closed
/// curve in the map, and its hidden phase, advancing by (frac(k N_b ρ_c) + p)/2 a sample, takes
/// every other sample over both of its sheets within 1/frac(k N_b ρ_c) samples (12 on the
/// 6306): the order of visits counts k pieces, never 2k. (Paper-like, 1735 rad/s: one curve
/// covering ψ twice at roughness 0.02, which the reading k·cover/gcd(p, cover) called period-2
/// and a double section coloured n mod 2 showed with both colours on both sheets.)
fn locked_class(lock: Lock) -> Motion {
    if lock.cover == 1 {
        Motion::Periodic(lock.k)
    } else {
        Motion::Doubled(lock.k)
    }
}

/// Most ψ-loops (k·cover) a lock may have without a negative λ1 to confirm it. Candidates
/// multiply with the loops (k up to 16, each over ψ once or twice, two branches), and with λ1
/// near zero a band of a 3-torus passes at one of them now and then: on the long references
/// (docs/classification.md) every lone lock that the long records bear out has 1 or 2 loops
/// (period-1, period-2, doubled-torus-1; roughness 0.02–0.11), and every one of 6 to 32 loops
/// (doubled-torus-3, -7, -9, -16; 0.10–0.15, λ1 within ±0.01 a revolution) is a 3-torus over
/// 2000 samples. Without the lock such a set is read by λ1 and the 0–1 test.
pub const LONE_LOOPS: u32 = 2;

/// Standard errors by which a positive λ1 decides chaos against a regular K.
pub const LYAPUNOV_DECIDES: f64 = 5.0;
/// Fewest revolutions of that λ1 (the default schedule doubles an unconfirmed positive λ1 up to
/// 3200).
pub const LYAPUNOV_DECIDES_REVS: u32 = 1600;

/// Whether λ1 is positive beyond doubt, whatever K says. The 0–1 test is weak on weak chaos
/// under strong spectral lines: on configs/paper-like.toml (1977.5, 2233.5 and 2268 rad/s, λ1
/// +7.2, +9.0 and +7.2 1/s at 8–10 standard errors over 3200 revolutions) the 20 strongest lines
/// of x_p hold 98–99 % of its power over 2000 samples, as on a 3-torus (the chaotic sets with K
/// near 1 hold 51–87 %), and K stays at 0.04–0.15; the leading exponents from the variational
/// equations (`orbit --lyapunov-spectrum 2`) are +7.1, +9.0 and +7.1 1/s with the second at
/// −24, −2.8 and −5.9 1/s: a positive exponent the tangent dynamics confirm independently, and
/// no zero one, which a 3-torus would need.
fn lyapunov_decides(l: LyapunovEstimate) -> bool {
    l.revs >= LYAPUNOV_DECIDES_REVS && l.per_rev >= LYAPUNOV_DECIDES * l.std_err
}

/// Whether the observable repeats after the forcing's own period: the fewest revolutions L
/// after which ψ returns (frac(L N_b ρ_c) = 0; 130 with the 6306's races as printed, none for
/// an irrational ratio), with max_n |x_{n+L} − x_n| within the repeat test's tolerance over
/// every pair the observable holds (at least L of them). The forcing itself is then periodic,
/// and a response with λ1 < 0 that repeats with it is one of its periodic orbits, however
/// finely it varies over the L distinct ψ: the ψ-curve test needs it smooth at 1/L of a cycle
/// (1/26 for each of five subsequences), and γ = 20 μm at 2270–2310 rad/s (λ1 −7 to −31 1/s,
/// repeating to 1e-9 of the clearance) varies faster than that. A periodic orbit of the forcing
/// may also close only after m forcing periods, a subharmonic of the forcing's own period: m·L
/// is tried for every m with 2·m·L samples (γ = 40 μm, e = 0.05 mm at 2050 rad/s, λ1 −28 1/s,
/// repeats after 910 = 7·130 revolutions to 6e-13 of its extent and after no fewer).
pub fn forcing_repeat(psi: &Psi, th: &Thresholds) -> bool {
    let x: Vec<[f64; 1]> = psi.observable.iter().map(|&v| [v]).collect();
    let Some(l) = (1..=x.len() / 2).find(|&l| {
        let f = (l as f64 * psi.rotation).rem_euclid(1.0);
        f.min(1.0 - f) < FORCING_PHASE * l as f64
    }) else {
        return false;
    };
    let tol = repeat_tolerance(&x, th);
    (l..=x.len() / 2)
        .step_by(l)
        .any(|ml| repeats_after(&x, ml, tol))
}

/// How far from a whole cycle L·frac(N_b ρ_c) may lie, per revolution of L, for ψ to count as
/// returned: far above the rounding of an f64 rotation (1e-16 a revolution), far below any
/// irrational ratio's near-returns within a record (frac(L·0.618…) ≥ 1e-4 for L ≤ 2000).
const FORCING_PHASE: f64 = 1e-9;

/// Classifies one instance from its scaled `samples` and `ev` (see the module's docs for the
/// rules).
pub fn classify<const D: usize>(samples: &[[f64; D]], ev: &Evidence, th: &Thresholds) -> Verdict {
    let verdict = |motion, decided_by| Verdict {
        motion,
        decided_by,
        psi_cover: 0,
        psi_roughness: f64::NAN,
    };
    if samples.is_empty() || samples.iter().any(|s| s.iter().any(|v| !v.is_finite())) {
        return verdict(Motion::Failed, DecidedBy::NotClassified);
    }
    if let Some(k) = detect_period(samples, th) {
        return verdict(Motion::Periodic(k), DecidedBy::Repeat);
    }
    let sign = ev.lyap.map(|l| lyapunov_sign(&l, th));
    let locking = ev.psi.map(|p| settled_locking(p.observable, p.rotation));
    let roughness = locking.map_or(f64::NAN, |l| l.best_roughness);
    let k_chaos = ev.k01.is_finite().then_some(ev.k01 > K01_CHAOS);
    // λ1 of a locked response is negative, but near a bifurcation its size is below what a
    // finite run resolves: only a λ1 significantly above zero (by 3 standard errors) contradicts
    // the lock. A lone lock (no λ1 < 0 to confirm it) counts only up to LONE_LOOPS ψ-loops.
    let confirmed = sign == Some(Sign::Negative);
    let lock = locking
        .and_then(|l| l.lock)
        .filter(|lock| confirmed || lock.order() <= LONE_LOOPS);
    if let Some(lock) = lock {
        let locked = locked_class(lock);
        let (motion, by) = match (ev.lyap, sign) {
            (None, _) => (locked, DecidedBy::Curve),
            (Some(_), Some(Sign::Negative)) => (locked, DecidedBy::CurveLyapunov),
            (Some(l), _) if l.per_rev <= 3.0 * l.std_err => (locked, DecidedBy::Curve),
            _ => (Motion::Undetermined, DecidedBy::CurveVsLyapunov),
        };
        return Verdict {
            motion,
            decided_by: by,
            psi_cover: if motion == Motion::Undetermined {
                0
            } else {
                lock.cover
            },
            psi_roughness: roughness,
        };
    }
    use {DecidedBy as B, Motion as M};
    let (motion, by) = match (sign, k_chaos) {
        (Some(Sign::Negative), _) if ev.psi.is_some_and(|p| forcing_repeat(&p, th)) => {
            (M::Periodic(order_of_visits(samples)), B::ForcingRepeat)
        }
        (Some(Sign::Positive), Some(true)) => (M::Chaotic, B::LyapunovZeroOne),
        (Some(Sign::Positive), None) => (M::Chaotic, B::Lyapunov),
        (Some(Sign::NearZero), Some(false)) => (M::QuasiPeriodic, B::LyapunovZeroOne),
        (Some(Sign::NearZero), None) => (M::QuasiPeriodic, B::Lyapunov),
        (Some(Sign::Positive), Some(false)) if ev.lyap.is_some_and(lyapunov_decides) => {
            (M::Chaotic, B::LyapunovOverZeroOne)
        }
        (Some(Sign::Positive | Sign::NearZero), Some(_)) => (M::Undetermined, B::LyapunovVsZeroOne),
        (Some(Sign::Negative), _) => (M::Undetermined, B::NegativeNoCurve),
        (Some(Sign::Open) | None, Some(true)) => (M::Chaotic, B::ZeroOne),
        (Some(Sign::Open), _) => (M::Undetermined, B::Open),
        (None, Some(false)) => (M::QuasiPeriodic, B::ZeroOne),
        (None, None) => (M::Undetermined, B::Nothing),
    };
    Verdict {
        motion,
        decided_by: by,
        psi_cover: 0,
        psi_roughness: roughness,
    }
}
