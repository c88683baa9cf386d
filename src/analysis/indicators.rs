//! Indicators beside λ1: the 0–1 test for chaos (Gottwald & Melbourne) on the stroboscopic
//! sequence, and the number of separated pieces of a Poincaré set.
//!
//! 0–1 test, correlation method (Gottwald & Melbourne, SIAM J. Appl. Dyn. Syst. 8, 2009): for an
//! observable φ_j, translate p_n = Σ_{j<n} φ_j cos jc, q_n = Σ φ_j sin jc; the mean square
//! displacement M_c(n), less its oscillatory term, grows linearly in n for chaos and stays
//! bounded for regular motion. K_c is the correlation of that with n over n ≤ N/10, and K the
//! median over c in (π/5, 4π/5): ≈ 1 for chaos, ≈ 0 for periodic and quasi-periodic motion. It
//! needs long sequences: with the 200 samples of a default sweep it separates only clear cases.
//!
//! Pieces: a quasi-periodic set made of k closed curves visited in turn (the paper's
//! "quasi-periodic with period-k character") puts samples n, n+k, n+2k, … on one curve. k is the
//! largest count up to MAX_PIECES whose k subsequences lie apart from each other (max norm,
//! scaled), SEPARATION times farther than neighbouring points within a subsequence.

use super::classify::Motion;

/// Values of c over (π/5, 4π/5) the median is taken over.
const C_VALUES: usize = 100;

/// K of the 0–1 test on `phi` (NaN for fewer than 40 values).
pub fn zero_one_k(phi: &[f64]) -> f64 {
    let n = phi.len();
    if n < 40 {
        return f64::NAN;
    }
    let ncut = n / 10;
    let mean = phi.iter().sum::<f64>() / n as f64;
    let mut ks: Vec<f64> = (0..C_VALUES)
        .map(|i| {
            // Evenly spaced, offset so that no c is a low-order rational multiple of π.
            let c = std::f64::consts::PI
                * (0.2 + 0.6 * (i as f64 + 0.5 * (5f64.sqrt() - 1.0)) / C_VALUES as f64);
            k_for(phi, mean, c, ncut)
        })
        .filter(|k| k.is_finite())
        .collect();
    if ks.is_empty() {
        return f64::NAN;
    }
    ks.sort_by(f64::total_cmp);
    ks[ks.len() / 2]
}

/// K_c: the correlation of n with the modified mean square displacement D_c(n), n = 1…ncut.
fn k_for(phi: &[f64], mean: f64, c: f64, ncut: usize) -> f64 {
    let n = phi.len();
    let (mut p, mut q) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    for j in 0..n {
        let (s, co) = (c * (j + 1) as f64).sin_cos();
        p[j + 1] = p[j] + phi[j] * co;
        q[j + 1] = q[j] + phi[j] * s;
    }
    let d: Vec<f64> = (1..=ncut)
        .map(|m| {
            let msd = (0..n - m)
                .map(|j| (p[j + m] - p[j]).powi(2) + (q[j + m] - q[j]).powi(2))
                .sum::<f64>()
                / (n - m) as f64;
            msd - mean * mean * (1.0 - (m as f64 * c).cos()) / (1.0 - c.cos())
        })
        .collect();
    let xs: Vec<f64> = (1..=ncut).map(|m| m as f64).collect();
    correlation(&xs, &d)
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (
        a.iter().map(|x| (x - ma).powi(2)).sum(),
        b.iter().map(|y| (y - mb).powi(2)).sum(),
    );
    cov / (va * vb).sqrt()
}

/// Largest number of pieces looked for.
pub const MAX_PIECES: usize = 16;
/// How much farther apart the pieces must be than neighbouring points within one piece.
const SEPARATION: f64 = 3.0;

/// Separated pieces of a Poincaré set (scaled samples, in visiting order) of class `motion`: k
/// for period-k, the number of closed curves visited in turn for a quasi-periodic set, 0 for
/// chaotic or failed.
pub fn pieces<const D: usize>(samples: &[[f64; D]], motion: Motion) -> u32 {
    match motion {
        Motion::Periodic(k) => k,
        Motion::QuasiPeriodic => torus_pieces(samples),
        Motion::Chaotic | Motion::Failed | Motion::OutOfRange => 0,
    }
}

fn dist<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    (0..D).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max)
}

/// Whether the k subsequences s_j, s_{j+k}, s_{j+2k}, … of n points are separated pieces,
/// judged on their pairwise distances `d` (row-major n × n): the closest two points of different
/// subsequences are farther apart than SEPARATION × the largest within-subsequence
/// nearest-neighbour distance (no gap of a sparsely sampled curve is taken for a separation) and
/// than a quarter of the largest subsequence's diameter (subsequences that each wander over
/// several pieces are not pieces).
fn separated(d: &[f64], n: usize, k: usize) -> bool {
    let (mut within, mut between, mut diameter) = (0.0f64, f64::INFINITY, 0.0f64);
    for i in 0..n {
        let mut nn = f64::INFINITY;
        for j in (0..n).filter(|&j| j != i) {
            let d = d[i * n + j];
            if i % k == j % k {
                nn = nn.min(d);
                diameter = diameter.max(d);
            } else {
                between = between.min(d);
            }
        }
        within = within.max(nn);
    }
    between > SEPARATION * within && between > 0.25 * diameter
}

/// The largest k ≤ MAX_PIECES whose k subsequences are separated (a k-piece set visited in
/// turn; a multiple of k splits a piece into interleaved halves, which are not), else 1.
fn torus_pieces<const D: usize>(samples: &[[f64; D]]) -> u32 {
    let n = samples.len();
    let top = MAX_PIECES.min(n / 8);
    if top < 2 {
        return 1;
    }
    // The distances once for all k (they were the classification's largest host cost: 15
    // recomputations of every pair of 12-D samples per quasi-periodic instance).
    let mut d = vec![0.0; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let v = dist(&samples[i], &samples[j]);
            (d[i * n + j], d[j * n + i]) = (v, v);
        }
    }
    (2..=top)
        .rev()
        .find(|&k| separated(&d, n, k))
        .map_or(1, |k| k as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn zero_one_test_separates_periodic_quasi_periodic_and_chaotic_logistic_orbits() {
        let logistic = |r: f64| {
            let mut x = 0.3;
            for _ in 0..1000 {
                x = r * x * (1.0 - x);
            }
            (0..2000)
                .map(|_| {
                    x = r * x * (1.0 - x);
                    x
                })
                .collect::<Vec<f64>>()
        };
        // r = 3.55: period-8; r = 3.97 and 4.0: chaotic (Gottwald & Melbourne use 3.55 and 3.97).
        let (k_per, k_chaos, k_full) = (
            zero_one_k(&logistic(3.55)),
            zero_one_k(&logistic(3.97)),
            zero_one_k(&logistic(4.0)),
        );
        let rho = (5f64.sqrt() - 1.0) / 2.0;
        let quasi: Vec<f64> = (0..2000)
            .map(|n| (TAU * rho * n as f64).cos() + 0.5 * (TAU * 2f64.sqrt() * n as f64).sin())
            .collect();
        let k_quasi = zero_one_k(&quasi);
        println!(
            "0-1 test K: period-8 {k_per:.3}, quasi-periodic {k_quasi:.3}, r=3.97 {k_chaos:.3}, \
                r=4 {k_full:.3}"
        );
        assert!(k_per < 0.1 && k_quasi < 0.1, "{k_per} {k_quasi}");
        assert!(k_chaos > 0.9 && k_full > 0.9, "{k_chaos} {k_full}");
    }

    #[test]
    fn pieces_of_periodic_chaotic_and_banded_tori() {
        let rho = (5f64.sqrt() - 1.0) / 2.0;
        // Three small circles around three centres, visited in turn: a 3-piece torus.
        let centres = [[0.0, 0.0], [5.0, 1.0], [2.0, 4.0]];
        let three: Vec<[f64; 2]> = (0..300)
            .map(|n| {
                let (c, a) = (centres[n % 3], TAU * rho * n as f64);
                [c[0] + 0.5 * a.cos(), c[1] + 0.5 * a.sin()]
            })
            .collect();
        assert_eq!(pieces(&three, Motion::QuasiPeriodic), 3);
        let one: Vec<[f64; 2]> = three.iter().step_by(3).copied().collect();
        assert_eq!(pieces(&one, Motion::QuasiPeriodic), 1);
        assert_eq!(pieces(&three, Motion::Periodic(7)), 7);
        assert_eq!(pieces(&three, Motion::Chaotic), 0);
        // The same three circles visited in an aperiodic order are not a torus visited in turn.
        let mut count = [0usize; 3];
        let shuffled: Vec<[f64; 2]> = (0..300)
            .map(|n| {
                let c = ((n as f64 * 2f64.sqrt()).fract() * 3.0) as usize;
                count[c] += 1;
                let a = TAU * rho * count[c] as f64;
                [centres[c][0] + 0.5 * a.cos(), centres[c][1] + 0.5 * a.sin()]
            })
            .collect();
        assert_eq!(pieces(&shuffled, Motion::QuasiPeriodic), 1);
    }
}
