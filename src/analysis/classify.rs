//! Motion classes from a Poincaré (stroboscopic) set and the largest Lyapunov exponent.
//!
//! Thresholds and why:
//! - period-k: the smallest k ≤ 64 with max_n |s_{n+k} − s_n| ≤ max(rel_tol·E, abs_tol) in every
//!   scaled component, where E is the set's extent (largest max − min over components). A
//!   tolerance relative to the set's own size separates a period-2 orbit 50 μm across from a
//!   closed curve 50 nm across; abs_tol (default 1e-4 of the scale: 0.5 nm with the clearance as
//!   scale) stands for numerical noise, well above f32 rounding (~1e-12 m) and below any physical
//!   amplitude. rel_tol 1e-3: a quasi-periodic set revisits a point within k steps only to
//!   2π|kρ − p|·E, which exceeds 1e-3·E unless its rotation number ρ is within 1.6e-4/k of a
//!   rational p/k — then the motion is, to this resolution, period-k.
//! - chaotic: λ1 > max(chaos_per_rev, 3·std_err) per forcing period: a separation growing by e
//!   at least every 100 periods, and significantly so. A quasi-periodic set has λ1 = 0; a finite
//!   run measures it as 0 ± std_err.
//! - quasi-periodic: neither — bounded, not periodic up to 64, λ1 not significantly positive.

use super::lyapunov::LyapunovEstimate;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Motion {
    Periodic(u32),
    QuasiPeriodic,
    Chaotic,
    Failed,
    /// Integrated, but outside the range the model holds in (analysis::summary::ModelRange):
    /// no class is claimed for it.
    OutOfRange,
}

impl Motion {
    pub fn label(&self) -> String {
        match self {
            Motion::Periodic(k) => format!("period-{k}"),
            Motion::QuasiPeriodic => "quasi-periodic".into(),
            Motion::Chaotic => "chaotic".into(),
            Motion::Failed => "diverged/failed".into(),
            Motion::OutOfRange => "outside-model-range".into(),
        }
    }
    pub fn period(&self) -> u32 {
        if let Motion::Periodic(k) = self {
            *k
        } else {
            0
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
    let tol = (th.rel_tol * extent).max(th.abs_tol);
    // Every k up to max_period needs at least as many shifted pairs as k itself.
    let kmax = (th.max_period as usize).min(samples.len() / 2);
    (1..=kmax.max(1))
        .find(|&k| {
            samples
                .windows(k + 1)
                .all(|w| (0..D).all(|c| (w[k][c] - w[0][c]).abs() <= tol))
        })
        .map(|k| k as u32)
}

/// Whether λ1 leaves the verdict open: positive beyond the chaos threshold but not yet by three
/// standard errors. A longer run decides it (the same rule as `classify`).
pub fn lyapunov_open(l: &LyapunovEstimate, th: &Thresholds) -> bool {
    l.per_rev > th.chaos_per_rev && l.per_rev <= 3.0 * l.std_err
}

/// Classifies one instance. `samples` are scaled; `lyap` None means the exponent could not be
/// computed (the instance then counts as failed).
pub fn classify<const D: usize>(
    samples: &[[f64; D]],
    lyap: Option<LyapunovEstimate>,
    th: &Thresholds,
) -> Motion {
    if samples.is_empty() || samples.iter().any(|s| s.iter().any(|v| !v.is_finite())) {
        return Motion::Failed;
    }
    if let Some(k) = detect_period(samples, th) {
        return Motion::Periodic(k);
    }
    match lyap {
        None => Motion::Failed,
        Some(l) if l.per_rev > th.chaos_per_rev.max(3.0 * l.std_err) => Motion::Chaotic,
        Some(_) => Motion::QuasiPeriodic,
    }
}
