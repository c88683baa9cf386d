//! Locking on the forcing torus: whether a stroboscopic sequence is a smooth function of the
//! ball-pass phase, the test behind the "period-k" class of a rotor forced at two frequencies.
//!
//! The model is forced at ω (unbalance) and at N_b ω_c (ball passage, the varying compliance),
//! whose ratio N_b ω_c/ω = N_b ρ_c is 3.0846 for the 6306 (401/130 with the races as printed:
//! the forcing repeats only after 130 revolutions, longer than the features looked for here). A stroboscopic sample at
//! t_n = 2πn/ω therefore carries a known ball-pass phase ψ_n = N_b(φ_c0 + 2π ρ_c n) mod 2π that
//! advances by the same 2π·frac(N_b ρ_c) every revolution. A response locked to the forcing,
//! x(t) = G(ωt/k, N_b ω_c t/m) with G smooth on the torus, gives k subsequences n ≡ j (mod k),
//! each a smooth closed curve over a hidden phase θ that advances by (frac(k N_b ρ_c) + p)/m
//! cycles a sample (the curve covers ψ m times, p picks the branch). A response with a
//! frequency of its own (a 3-torus) fills a band over every such θ; chaos fills a cloud.
//!
//! The test: sort a subsequence by a candidate θ and predict each sample from its two
//! neighbours along θ by linear interpolation. Along a smooth curve the prediction misses by
//! O(Δθ²), far less than the neighbours differ from each other (O(Δθ)); across a band the
//! neighbours are unrelated in the band's own direction and the miss is as large as their
//! difference. The roughness, Σ|miss| / Σ|difference of the neighbours|, is near 0 for a curve
//! and 0.2–0.7 for a band or a cloud; a subsequence is a curve where it is at most ROUGHNESS.
//! Sums, not medians: a path that jumps between separate pieces now and then (the wrong k) puts
//! each jump into both sums alike and so scores near 1/2, however rare the jumps.

use crate::integrate::ensemble::Instance;
use std::f64::consts::TAU;

/// Most subsequences (the k of period-k) the curve test tries.
pub const MAX_LOCK_K: usize = 16;
/// Most times a locked curve may cover ψ (a response at N_b ω_c / m).
pub const MAX_COVER: u32 = 2;
/// Fewest samples a subsequence needs for its roughness to mean anything.
pub const MIN_PER_CURVE: usize = 32;
/// Largest roughness of a curve. On configs/paper-like.toml (1700–2500 rad/s at 10 rad/s, 400
/// samples of x_p each, the long reference runs of docs/classification.md) every lock that a
/// negative λ1 confirms scores ≤ 0.105, every 3-torus (λ1 ≈ 0, no lock) ≥ 0.20 and every
/// chaotic set ≥ 0.36.
pub const ROUGHNESS: f64 = 0.15;

/// Ball-pass phase advance per revolution, cycles in [0, 1): frac(N_b ρ_c).
pub fn ball_pass_rotation(cage_ratio: f64, n_b: u32) -> f64 {
    (n_b as f64 * cage_ratio).rem_euclid(1.0)
}

/// ψ at the start of revolution `rev` of `inst` (rad in [0, 2π)): N_b times the cage phase,
/// from the integer revolution count (crate::model::equations::cage_phase_at_rev).
pub fn ball_pass_phase(inst: &Instance, rev: u64) -> f64 {
    let p = &inst.params;
    let cage = inst.cage_phase0 / TAU + (p.cage_ratio * rev as f64).rem_euclid(1.0);
    TAU * (p.n_b as f64 * cage).rem_euclid(1.0)
}

/// A sequence found locked: k subsequences, each a curve covering ψ `cover` times on which the
/// hidden phase advances by (frac(k N_b ρ_c) + branch)/cover a sample, the largest roughness
/// among them `roughness`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lock {
    pub k: u32,
    pub cover: u32,
    pub branch: u32,
    pub roughness: f64,
}

impl Lock {
    /// Orders locks by what the map shows: fewer curves first, then fewer covers of ψ.
    pub fn order(&self) -> u32 {
        self.k * self.cover
    }
}

/// What the curve test found: the lock (fewest ψ-loops k·cover, then fewest curves) if any, and the
/// smallest worst-subsequence roughness over every (k, cover, branch) tried (NaN when none
/// could be tried), which says how close to a curve the set came.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Locking {
    pub lock: Option<Lock>,
    pub best_roughness: f64,
}

/// The curve test on `samples` (scaled, in order, one per revolution) whose ball-pass phase
/// advances by `rho` cycles a revolution.
pub fn locking<const D: usize>(samples: &[[f64; D]], rho: f64) -> Locking {
    let mut best = f64::NAN;
    let top = MAX_LOCK_K.min(samples.len() / MIN_PER_CURVE);
    // Fewest ψ-loops first (k·cover: the period of the response in ψ), then fewest curves: the
    // simplest lock the samples bear out. Taken by k alone, 7 curves over ψ twice (14 loops)
    // came before 9 curves once on configs/paper-like.toml at 1825–1830 rad/s (λ1 −12 to −21 1/s;
    // 0.11 against 0.09 over 400 samples, 0.16 against 0.06 over 2000).
    let mut candidates: Vec<(usize, u32)> = (1..=top)
        .flat_map(|k| (1..=MAX_COVER).map(move |m| (k, m)))
        .collect();
    candidates.sort_by_key(|&(k, m)| (k as u32 * m, k));
    for (k, m) in candidates {
        let step = (k as f64 * rho).rem_euclid(1.0);
        {
            for p in 0..m {
                let theta = (step + p as f64) / m as f64;
                let worst = (0..k)
                    .map(|j| {
                        let sub: Vec<&[f64; D]> = samples[j..].iter().step_by(k).collect();
                        roughness(&sub, theta).max(held_out_roughness(&sub, theta))
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                best = best.min(worst);
                if worst <= ROUGHNESS {
                    return Locking {
                        lock: Some(Lock {
                            k: k as u32,
                            cover: m,
                            branch: p,
                            roughness: worst,
                        }),
                        best_roughness: worst,
                    };
                }
            }
        }
    }
    Locking {
        lock: None,
        best_roughness: best,
    }
}

/// Σ|miss| / Σ|neighbour difference| of `sub` ordered (cyclically) by θ_i = frac(i·theta),
/// where a sample's miss is its distance from the linear interpolation of its two neighbours at
/// its θ: 0 for a smooth curve over θ (and for a set of one point), 0.2–0.7 for a band.
///
/// Samples at the same θ (a rational rotation repeats its phases: the 6306's N_b ρ_c is 401/130,
/// so ψ repeats after 130 revolutions) count once in the interpolation, by their first
/// occurrence, and the later ones score apart: their mean distance from that first one over the
/// mean neighbour difference, nil for a locked response (which repeats exactly) and the band's
/// own width for a 3-torus. The roughness is the larger of the two scores. Pooled into one
/// ratio, exact repeats would dilute the misses of the first 130 samples as the record grows: on
/// γ = 20 μm at 2280 rad/s (a settled period-5, λ1 −11 1/s) the pooled k = 1 score fell from
/// 0.93 over 200 samples to 0.09 over 2000 and passed five jagged curves off as one.
pub fn roughness<const D: usize>(sub: &[&[f64; D]], theta: f64) -> f64 {
    let mut order: Vec<(f64, usize)> = (0..sub.len())
        .map(|i| ((i as f64 * theta).rem_euclid(1.0), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // Representatives (first at each θ) and the later samples at the same θ.
    let mut reps: Vec<(f64, usize)> = Vec::new();
    let mut repeats: Vec<(usize, usize)> = Vec::new();
    for &(t, i) in &order {
        match reps.last() {
            Some(&(tr, r)) if t - tr < SAME_PHASE => repeats.push((r, i)),
            _ => reps.push((t, i)),
        }
    }
    let n = reps.len();
    if n < 3 {
        return f64::NAN;
    }
    let (mut miss, mut diff) = (0.0, 0.0);
    for j in 0..n {
        let (a, b) = (reps[(j + n - 1) % n], reps[(j + 1) % n]);
        let (t, ta, tb) = (
            reps[j].0,
            a.0 - if j == 0 { 1.0 } else { 0.0 },
            b.0 + if j == n - 1 { 1.0 } else { 0.0 },
        );
        let w = if tb > ta { (t - ta) / (tb - ta) } else { 0.5 };
        let (xa, xb, x) = (sub[a.1], sub[b.1], sub[reps[j].1]);
        let guess: [f64; D] = std::array::from_fn(|c| xa[c] + w * (xb[c] - xa[c]));
        miss += distance(x, &guess);
        diff += distance(xa, xb);
    }
    let along = if diff > 0.0 { miss / diff } else { 0.0 };
    if repeats.is_empty() || diff <= 0.0 {
        return along;
    }
    let mean_diff = diff / n as f64;
    let apart: f64 = repeats
        .iter()
        .map(|&(r, i)| distance(sub[r], sub[i]))
        .sum::<f64>();
    along.max(apart / (repeats.len() as f64 * mean_diff))
}

/// The roughness of the second half of `sub` against the curve its first half draws: each
/// later sample predicted by linear interpolation between its two neighbours along θ among the
/// earlier ones, Σ|miss| / Σ|difference of those neighbours| (NaN for fewer than 3 earlier
/// samples).
///
/// Along a curve the later samples fall on the earlier ones' curve, however far apart in time
/// they are; a slowly varying response can instead put neighbours along θ that are also close in
/// time (35 revolutions apart for k = 7 over ψ twice at N_b ρ_c = 401/130) and so look smooth
/// within one stretch of the record, while the later stretch, revolutions away, lies elsewhere.
/// On the long references (configs/paper-like.toml at 1795 rad/s, γ = 20 μm at 1985 and 2495
/// rad/s, λ1 within its error of 0) such a k = 7 over ψ twice scored 0.11 over 400 samples and
/// 0.16 over 1000, and a k = 9 over ψ twice 0.09 and 0.14: a curve only gets smoother as the
/// record grows.
pub fn held_out_roughness<const D: usize>(sub: &[&[f64; D]], theta: f64) -> f64 {
    let half = sub.len() / 2;
    let phase = |i: usize| (i as f64 * theta).rem_euclid(1.0);
    let mut earlier: Vec<(f64, usize)> = (0..half).map(|i| (phase(i), i)).collect();
    earlier.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    earlier.dedup_by(|b, a| b.0 - a.0 < SAME_PHASE);
    let n = earlier.len();
    if n < 3 {
        return f64::NAN;
    }
    let (mut miss, mut diff) = (0.0, 0.0);
    for (i, x) in sub.iter().enumerate().skip(half) {
        let t = phase(i);
        // The last earlier phase at or below t (cyclically) and the next one above it.
        let above = earlier.partition_point(|e| e.0 <= t + SAME_PHASE * 0.5);
        let (a, b) = (earlier[(above + n - 1) % n], earlier[above % n]);
        let ta = if a.0 > t + SAME_PHASE { a.0 - 1.0 } else { a.0 };
        let tb = if b.0 < ta + SAME_PHASE {
            b.0 + 1.0
        } else {
            b.0
        };
        let w = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        let (xa, xb) = (sub[a.1], sub[b.1]);
        let guess: [f64; D] = std::array::from_fn(|c| xa[c] + w * (xb[c] - xa[c]));
        miss += distance(x, &guess);
        diff += distance(xa, xb);
    }
    if diff > 0.0 { miss / diff } else { 0.0 }
}

/// Phases closer than this (cycles) are the same phase: far below the 1/N spacing of any
/// record, far above the rounding of frac(i·θ) for i up to 10⁷ (~1e-9).
const SAME_PHASE: f64 = 1e-7;

fn distance<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    (0..D).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOLD: f64 = 0.618_033_988_749_895;

    /// A smooth function of ψ plus `band` times an independent phase's cosine, in two
    /// components; three subsequences (cos 2πn/3 added) when `k3`.
    fn torus(n: usize, rho: f64, band: f64, k3: bool) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let psi = TAU * rho * i as f64;
                // π/10 a sample: over 400 samples it drifts at least 1.5 cycles away from every
                // candidate rotation the test tries (√2·0.37 would stay within 0.02 of k = 7,
                // cover 2: a band no finite record tells from that lock).
                let own = TAU * std::f64::consts::PI / 10.0 * i as f64;
                let sub = if k3 {
                    3.0 * (TAU * i as f64 / 3.0).cos()
                } else {
                    0.0
                };
                [
                    psi.cos() + 0.3 * (2.0 * psi).sin() + band * own.cos() + sub,
                    psi.sin() + band * own.sin(),
                ]
            })
            .collect()
    }

    #[test]
    fn a_function_of_psi_is_locked_and_a_band_is_not() {
        let one = locking(&torus(400, GOLD, 0.0, false), GOLD);
        assert_eq!(one.lock.map(|l| (l.k, l.cover)), Some((1, 1)), "{one:?}");
        assert!(one.best_roughness < 0.01, "{one:?}");
        // With an own frequency of 30 % of the curve's size the set is a band at every k.
        let band = locking(&torus(400, GOLD, 0.3, false), GOLD);
        assert_eq!(band.lock, None, "{band:?}");
        assert!(band.best_roughness > 0.2, "{band:?}");
        // Three curves visited in turn: k = 3, not 1.
        let three = locking(&torus(600, GOLD, 0.0, true), GOLD);
        assert_eq!(
            three.lock.map(|l| (l.k, l.cover)),
            Some((3, 1)),
            "{three:?}"
        );
        // A rational rotation (the 6306's 11/130 a revolution) repeats its phases after 130
        // samples: the repeats of a curve coincide, those of a band do not.
        let r = 11.0 / 130.0;
        let rational = locking(&torus(400, r, 0.0, false), r);
        assert_eq!(rational.lock.map(|l| l.k), Some(1), "{rational:?}");
        let rational_band = locking(&torus(400, r, 0.3, false), r);
        assert_eq!(rational_band.lock, None, "{rational_band:?}");
        // Two curves visited alternately repeat exactly after 130 samples too; counted once,
        // the repeats cannot pass the pair off as one smooth curve (period-2, not period-1).
        let two: Vec<[f64; 1]> = (0..400)
            .map(|i| {
                let psi = TAU * r * i as f64;
                [psi.cos() + 3.0 * if i % 2 == 0 { 1.0 } else { -1.0 }]
            })
            .collect();
        let l = locking(&two, r).lock.expect("locked");
        assert_eq!((l.k, l.cover), (2, 1), "{l:?}");
        // The wrong rotation number sees a band: the test reads ψ, not the shape alone.
        let wrong = locking(&torus(400, GOLD, 0.0, false), 0.2 * 2f64.sqrt());
        assert_eq!(wrong.lock, None, "{wrong:?}");
    }

    #[test]
    fn a_curve_is_one_the_later_samples_fall_on_too() {
        let curve = |theta: f64| [(TAU * theta).cos() + 0.3 * (2.0 * TAU * theta).sin()];
        let on: Vec<[f64; 1]> = (0..400).map(|i| curve((i as f64 * GOLD).fract())).collect();
        let refs: Vec<&[f64; 1]> = on.iter().collect();
        assert!(held_out_roughness(&refs, GOLD) < 0.02);
        // The second half lies on another curve (the response moved between the halves): each
        // half alone is as smooth as the first, the later samples miss the earlier curve.
        let moved: Vec<[f64; 1]> = on
            .iter()
            .enumerate()
            .map(|(i, x)| [x[0] + if i >= 200 { 0.4 } else { 0.0 }])
            .collect();
        let refs: Vec<&[f64; 1]> = moved.iter().collect();
        assert!(roughness(&refs[..200], GOLD) < 0.02);
        let h = held_out_roughness(&refs, GOLD);
        assert!(h > 0.5, "{h}");
    }

    #[test]
    fn exact_repeats_do_not_smooth_five_jagged_curves_into_one() {
        // Five curves over ψ visited in turn on the 6306's rotation 11/130: 5 divides 130, so
        // the set repeats exactly after 130 samples and, over the 130 distinct ψ, is a jagged
        // function of ψ alone. However long the record, it locks at k = 5, never at 1 (the
        // pooled score of the repeats fell as 1/N and passed it as one curve beyond ~1500).
        let r = 11.0 / 130.0;
        let five = |n: usize| -> Vec<[f64; 1]> {
            (0..n)
                .map(|i| {
                    let psi = TAU * r * i as f64;
                    [psi.cos() + 0.3 * (2.0 * psi).sin() + 0.8 * (TAU * i as f64 / 5.0).cos()]
                })
                .collect()
        };
        for n in [200, 400, 1000, 2000] {
            let l = locking(&five(n), r).lock.expect("locked");
            assert_eq!((l.k, l.cover), (5, 1), "{n} samples: {l:?}");
        }
        // The repeats' own score: a settled curve repeats exactly (0), a drifting one does not.
        let drift: Vec<[f64; 1]> = (0..2000)
            .map(|i| [(TAU * r * i as f64).cos() + 1e-3 * i as f64])
            .collect();
        let refs: Vec<&[f64; 1]> = drift.iter().collect();
        assert!(roughness(&refs, r) > ROUGHNESS, "{}", roughness(&refs, r));
    }

    #[test]
    fn a_curve_covering_psi_twice_is_locked_with_cover_2() {
        // x = F(ψ/2): a response at half the ball-pass frequency.
        let s: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let half = TAU * GOLD * i as f64 / 2.0;
                [half.cos(), (2.0 * half).sin() + 0.2 * half.sin()]
            })
            .collect();
        let l = locking(&s, GOLD);
        // Its hidden phase advances by ρ/2 a sample: one curve, traversed slowly.
        assert_eq!(
            l.lock.map(|l| (l.k, l.cover, l.branch)),
            Some((1, 2, 0)),
            "{l:?}"
        );
        // With the sheets swapped at every sample (the phase advancing by (ρ + 1)/2) it is
        // still one closed curve: every other sample lies on both sheets in turn.
        let swapped: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let half = TAU * (GOLD + 1.0) * i as f64 / 2.0;
                [half.cos(), (2.0 * half).sin() + 0.2 * half.sin()]
            })
            .collect();
        let l = locking(&swapped, GOLD).lock.expect("locked");
        assert_eq!((l.k, l.cover, l.branch), (1, 2, 1));
    }

    #[test]
    fn roughness_is_zero_on_a_curve_and_large_on_noise_and_on_jumps() {
        let curve: Vec<[f64; 1]> = (0..200).map(|i| [(TAU * GOLD * i as f64).sin()]).collect();
        let refs: Vec<&[f64; 1]> = curve.iter().collect();
        let r = roughness(&refs, GOLD);
        assert!(r < 0.01, "{r}");
        // A deterministic scramble (Weyl sequence of an unrelated irrational): noise over θ.
        let noise: Vec<[f64; 1]> = (0..200)
            .map(|i| [(i as f64 * 3f64.sqrt() * 1000.0).fract()])
            .collect();
        let refs: Vec<&[f64; 1]> = noise.iter().collect();
        let r = roughness(&refs, GOLD);
        assert!(r > 0.3, "{r}");
        // A curve with a rare jump to a far piece (one sample in 20) is not a curve.
        let jumps: Vec<[f64; 1]> = (0..200)
            .map(|i| [(TAU * GOLD * i as f64).sin() + if i % 20 == 0 { 50.0 } else { 0.0 }])
            .collect();
        let refs: Vec<&[f64; 1]> = jumps.iter().collect();
        let r = roughness(&refs, GOLD);
        assert!(r > ROUGHNESS, "{r}");
        // Fewer than three distinct phases cannot show a curve or a band.
        let few = [[0.0], [1.0]];
        let refs: Vec<&[f64; 1]> = few.iter().collect();
        assert!(roughness(&refs, GOLD).is_nan());
        // One repeated point is a curve.
        let point = [[1.0]; 30];
        let refs: Vec<&[f64; 1]> = point.iter().collect();
        assert_eq!(roughness(&refs, GOLD), 0.0);
    }

    #[test]
    fn ball_pass_phase_advances_by_the_rotation_each_revolution() {
        let cfg = crate::model::config::Config::preset();
        let mut inst = Instance::new(&cfg, 2000.0, 0, [0.0; 12]);
        inst.cage_phase0 = 1.0;
        let rho = ball_pass_rotation(inst.params.cage_ratio, inst.params.n_b);
        // MODEL.md: N_b ω_c / ω = 3.084615.
        assert!((rho - 0.084_615).abs() < 1e-6, "{rho}");
        for rev in [0u64, 1, 7, 1000, 123_456_789] {
            let a = ball_pass_phase(&inst, rev);
            let b = ball_pass_phase(&inst, rev + 1);
            let step = ((b - a) / TAU).rem_euclid(1.0);
            assert!((step - rho).abs() < 1e-6, "rev {rev}: {step}");
            assert!((0.0..TAU).contains(&a));
        }
        // At rev 0 it is N_b times the cage phase.
        let want = (8.0 * 1.0f64).rem_euclid(TAU);
        assert!((ball_pass_phase(&inst, 0) - want).abs() < 1e-12);
    }
}
