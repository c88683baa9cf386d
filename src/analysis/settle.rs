//! Whether a response has settled before its record: the one rule every command applies
//! before a verdict counts (sweep, map, basin points at full length, orbit, the Python module).
//!
//! A record has settled when both hold:
//! - **Its halves agree.** Each half's centroid and extent in the six displacement
//!   coordinates (scaled by the clearance) lie within HALVES_REL of the whole record's extent
//!   (or ABS_TOL, the classification's noise floor) of the other half's, and each half locks at
//!   the same k (the repeat test, else the ψ-curve test on what a half resolves: k ≤ 3 in 100
//!   samples). A long transient that collapses onto a small orbit (default preset, 2394.5 rad/s:
//!   3.0 μm across in its first 100 samples after 500 revolutions, 0.1 μm in the next) fails the
//!   extents; a period-2 decaying into a period-1 fails the k.
//! - **Its transient has decayed.** Where λ1 is negative (a locked response), the distance from
//!   the attractor shrinks as exp(λ1 n) at most as fast: from the initial offset D0 (the start's
//!   largest distance from the record's centroid, plus the record's extent) it falls below
//!   RESOLUTION of the extent (or ABS_TOL) after n = ln(D0/resolution)/|λ1| revolutions, and the
//!   record must start no earlier. Near a flip the slowest contraction is a few 1/s (default
//!   preset, 2216 rad/s: λ1 = −3.5 1/s, so 1,300 revolutions where the default transient is 500).
//!
//! An instance that has not settled continues from the end of its record (its record becomes
//! transient) until it settles or its transient reaches `--max-transient-revs`; one that
//! reaches the limit is reported unsettled, its verdict kept but flagged wherever it is shown.

use super::classify::{Thresholds, detect_period};
use super::torus::locking;
use crate::integrate::ensemble::Instance;
use crate::model::equations::State;
use serde::{Deserialize, Serialize};

/// Displacement coordinates compared (x_d, y_d, x_p, y_p, x_R, y_R: the state's first six).
pub const COMPARED: usize = 6;
/// Largest difference between the halves' centroids or extents, as a fraction of the record's
/// extent. A 3-torus or a chaotic set of 100 samples a half differs by up to a few per cent
/// from half to half; a transient by its own size.
pub const HALVES_REL: f64 = 0.05;
/// A record whose halves differ, continued by a round, counts as the set's own fluctuation
/// (a 3-torus or chaotic set: its halves differ by 4–31 % on configs/paper-like.toml) when its
/// halves still differ by at least this fraction of what the round before showed; a transient
/// shrinks by e^(λ1·n) a round (default preset near its flip, λ1 = −0.01 a revolution: to a
/// thousandth in 700 revolutions).
pub const DECAY_RATIO: f64 = 0.5;
/// What is left of the transient, as a fraction of the record's extent, for the record to count
/// as settled (well below what a figure or the ψ-curve test resolves).
pub const RESOLUTION: f64 = 0.01;

/// Why an instance counts as unsettled (summary.csv's `settling`), or that it settled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// Both tests hold.
    Settled,
    /// The halves differ, but by as much as a round before: the set's own fluctuation, not a
    /// transient (the decay test holds).
    Fluctuating,
    /// The halves' centroids or extents differ beyond HALVES_REL.
    HalvesDiffer,
    /// The halves lock at different k.
    PeriodDiffers,
    /// λ1 < 0, but its contraction leaves more than RESOLUTION at the record's start.
    SlowDecay,
    /// Failed, or too few samples to judge (no test ran).
    NotJudged,
}

impl Verdict {
    pub fn label(&self) -> &'static str {
        match self {
            Verdict::Settled => "settled",
            Verdict::Fluctuating => "fluctuating",
            Verdict::HalvesDiffer => "halves-differ",
            Verdict::PeriodDiffers => "period-differs",
            Verdict::SlowDecay => "slow-decay",
            Verdict::NotJudged => "-",
        }
    }
    /// Whether a verdict on this record stands without a flag.
    pub fn is_settled(&self) -> bool {
        matches!(
            self,
            Verdict::Settled | Verdict::Fluctuating | Verdict::NotJudged
        )
    }
}

/// The settling evidence of one record (summary.csv's settle columns).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evidence {
    pub verdict: Verdict,
    /// Largest difference between the halves' centroids or extents, scaled (clearances).
    pub drift: f64,
    /// What that difference may be at most for the halves to agree, scaled.
    pub drift_tol: f64,
    /// k of each half (0: no lock the half resolves).
    pub half_k: [u32; 2],
    /// Revolutions λ1's contraction needs from the start (NaN where λ1 is not negative).
    pub decay_revs: f64,
}

/// The halves of a record: centroid and extent per compared coordinate, and each half's k.
/// `samples` are scaled; `rho` is the ball-pass rotation (None: one forcing frequency).
pub fn halves(samples: &[State<f64>], rho: Option<f64>, th: &Thresholds) -> Option<Halves> {
    if samples.len() < 8 || samples.iter().any(|s| s.iter().any(|v| !v.is_finite())) {
        return None;
    }
    let (a, b) = samples.split_at(samples.len() / 2);
    let k = |part: &[State<f64>]| {
        detect_period(part, th).unwrap_or_else(|| {
            let xp: Vec<[f64; 1]> = part
                .iter()
                .map(|s| [s[crate::model::equations::XP]])
                .collect();
            rho.and_then(|r| locking(&xp, r).lock)
                .map_or(0, |l| l.order())
        })
    };
    Some(Halves {
        whole: extent_of(samples),
        parts: [moments(a), moments(b)],
        k: [k(a), k(b)],
    })
}

/// What `halves` measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Halves {
    /// The record's largest extent over the compared coordinates, scaled.
    pub whole: f64,
    /// Centroid and extent of each half, per compared coordinate.
    pub parts: [([f64; COMPARED], [f64; COMPARED]); 2],
    pub k: [u32; 2],
}

impl Halves {
    /// The largest difference between the halves' centroids or extents.
    pub fn drift(&self) -> f64 {
        let ((ca, ea), (cb, eb)) = (self.parts[0], self.parts[1]);
        (0..COMPARED)
            .map(|c| (ca[c] - cb[c]).abs().max((ea[c] - eb[c]).abs()))
            .fold(0.0, f64::max)
    }
}

fn moments(part: &[State<f64>]) -> ([f64; COMPARED], [f64; COMPARED]) {
    let n = part.len() as f64;
    let centroid = std::array::from_fn(|c| part.iter().map(|s| s[c]).sum::<f64>() / n);
    let extent = std::array::from_fn(|c| span(part, c));
    (centroid, extent)
}

fn span(part: &[State<f64>], c: usize) -> f64 {
    let (lo, hi) = part
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
            (l.min(s[c]), h.max(s[c]))
        });
    hi - lo
}

fn extent_of(samples: &[State<f64>]) -> f64 {
    (0..COMPARED).map(|c| span(samples, c)).fold(0.0, f64::max)
}

/// λ1 as the settling rule reads it: per revolution, with its standard error.
#[derive(Clone, Copy, Debug)]
pub struct Contraction {
    pub per_rev: f64,
    pub std_err: f64,
}

/// Judges a record: its `halves`, the scaled start of the whole run `start` (the initial
/// condition), λ1, the revolutions from the start to the record's first sample, and the halves'
/// drift on the record a round before (None on the first record). The decay
/// test reads λ1 wherever it is negative by three standard errors, also inside the band the
/// classification calls near zero: near a flip the locked response's slowest contraction is
/// that slow (default preset, 2216 rad/s: −0.0099 a revolution, its band ending at −0.01).
pub fn judge(
    h: Option<&Halves>,
    start: &State<f64>,
    lambda: Option<Contraction>,
    record_start_rev: u64,
    previous_drift: Option<f64>,
    th: &Thresholds,
) -> Evidence {
    let Some(h) = h else {
        return Evidence {
            verdict: Verdict::NotJudged,
            drift: f64::NAN,
            drift_tol: f64::NAN,
            half_k: [0, 0],
            decay_revs: f64::NAN,
        };
    };
    let drift = h.drift();
    let drift_tol = (HALVES_REL * h.whole).max(th.abs_tol);
    let decay_revs = lambda
        .filter(|l| l.per_rev + 3.0 * l.std_err < 0.0)
        .map_or(f64::NAN, |l| {
            let l = l.per_rev;
            let centroid: [f64; COMPARED] =
                std::array::from_fn(|c| 0.5 * (h.parts[0].0[c] + h.parts[1].0[c]));
            let offset = (0..COMPARED)
                .map(|c| (start[c] - centroid[c]).abs())
                .fold(0.0, f64::max);
            let d0 = offset + h.whole;
            let resolution = (RESOLUTION * h.whole).max(th.abs_tol);
            ((d0 / resolution).ln() / -l).max(0.0)
        });
    let fluctuating = previous_drift.is_some_and(|p| drift >= DECAY_RATIO * p);
    let verdict = if decay_revs > record_start_rev as f64 {
        Verdict::SlowDecay
    } else if h.k[0] != h.k[1] && !fluctuating {
        Verdict::PeriodDiffers
    } else if drift > drift_tol && !fluctuating {
        Verdict::HalvesDiffer
    } else if drift > drift_tol || h.k[0] != h.k[1] {
        Verdict::Fluctuating
    } else {
        Verdict::Settled
    };
    Evidence {
        verdict,
        drift,
        drift_tol,
        half_k: h.k,
        decay_revs,
    }
}

/// How an instance's record came to be judged: the revolutions before its first sample and the
/// evidence on the record the verdict is on (summary.csv's transient_revs, settled, settling,
/// settle_drift_m, settle_decay_revs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settling {
    /// Revolutions integrated before the record's first sample.
    pub transient_revs: u64,
    pub evidence: Evidence,
    /// `evidence.drift` in metres (the clearance times the scaled drift).
    pub drift_m: f64,
}

impl Settling {
    /// `evidence` on the record of `inst` that starts at revolution `transient_revs`.
    pub fn of(inst: &Instance, transient_revs: u64, evidence: Evidence) -> Settling {
        Settling {
            transient_revs,
            evidence,
            drift_m: evidence.drift * inst.params.gamma,
        }
    }

    /// Whether the verdict on this record stands unflagged.
    pub fn settled(&self) -> bool {
        self.evidence.verdict.is_settled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::equations::{DIM, XP};

    fn negative(per_rev: f64) -> Contraction {
        Contraction {
            per_rev,
            std_err: 0.0,
        }
    }

    fn record(n: usize, at: impl Fn(usize) -> f64) -> Vec<State<f64>> {
        (0..n)
            .map(|i| {
                let mut s = [0.0; DIM];
                s[XP] = at(i);
                s[XP + 1] = 0.5 * at(i);
                s
            })
            .collect()
    }

    #[test]
    fn a_steady_period_two_settles_and_a_decaying_one_does_not() {
        let th = Thresholds::default();
        let steady = record(200, |i| if i % 2 == 0 { 1.0 } else { -1.0 });
        let h = halves(&steady, None, &th).unwrap();
        assert_eq!(h.k, [2, 2]);
        let e = judge(Some(&h), &[0.0; DIM], Some(negative(-0.1)), 500, None, &th);
        assert_eq!(e.verdict, Verdict::Settled, "{e:?}");
        // The split halves every 20 revolutions: the first half spans it, the second a
        // thirtieth of it.
        let decaying = record(200, |i| {
            let split = 0.5f64.powf(i as f64 / 20.0);
            1.0 + if i % 2 == 0 { split } else { -split }
        });
        let h = halves(&decaying, None, &th).unwrap();
        let e = judge(Some(&h), &[0.0; DIM], Some(negative(-0.1)), 500, None, &th);
        assert_ne!(e.verdict, Verdict::Settled, "{e:?}");
    }

    #[test]
    fn a_collapse_onto_a_small_orbit_is_caught_by_the_halves() {
        let th = Thresholds::default();
        // Large, irregular first half; a small irregular second half (neither repeats).
        let r = record(200, |i| {
            if i < 100 {
                3.0 * ((i * 7919) % 101) as f64 / 101.0
            } else {
                0.1 + 0.001 * ((i * 7919) % 101) as f64 / 101.0
            }
        });
        let h = halves(&r, None, &th).unwrap();
        let e = judge(Some(&h), &[0.0; DIM], None, 500, None, &th);
        assert_eq!(e.verdict, Verdict::HalvesDiffer, "{e:?}");
    }

    #[test]
    fn a_slow_contraction_needs_its_revolutions() {
        let th = Thresholds::default();
        let steady = record(200, |i| 1.0 + 0.01 * (i as f64 * 2.4).sin());
        let h = halves(&steady, None, &th).unwrap();
        // Start 10 clearances away, extent 0.02: D0/resolution ≈ 10/2e-4 = 5e4, ln ≈ 10.8.
        let mut start = [0.0; DIM];
        start[XP] = -9.0;
        let slow = judge(Some(&h), &start, Some(negative(-0.01)), 500, None, &th);
        assert_eq!(slow.verdict, Verdict::SlowDecay, "{slow:?}");
        assert!((slow.decay_revs - 1082.0).abs() < 10.0, "{slow:?}");
        let later = judge(Some(&h), &start, Some(negative(-0.01)), 1100, None, &th);
        assert_eq!(later.verdict, Verdict::Settled, "{later:?}");
        let fast = judge(Some(&h), &start, Some(negative(-0.05)), 500, None, &th);
        assert_eq!(fast.verdict, Verdict::Settled, "{fast:?}");
    }
}
