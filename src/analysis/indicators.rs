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
//! smallest count up to MAX_PIECES whose k subsequences each span a small part of the set: the
//! order of visits, which holds where the curves lie too close for a gap between them to show.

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
    let d: Vec<f64> = displacement_sums(&p, &q, ncut)
        .into_iter()
        .zip(1..)
        .map(|(sum, m)| {
            let msd = sum / (n - m) as f64;
            msd - mean * mean * (1.0 - (m as f64 * c).cos()) / (1.0 - c.cos())
        })
        .collect();
    let xs: Vec<f64> = (1..=ncut).map(|m| m as f64).collect();
    correlation(&xs, &d)
}

/// Lags summed side by side: each lane is one lag's sum, added in the order of j.
const LAGS: usize = 8;

/// Σ_{j < n−m} (p_{j+m} − p_j)² + (q_{j+m} − q_j)² for m = 1 … ncut (p, q of length n + 1), each
/// sum in the order of j. LAGS lags go side by side: one lag alone is a chain of dependent
/// additions, and the 0–1 test was 7 % of the main job's CPU (perf) that way.
fn displacement_sums(p: &[f64], q: &[f64], ncut: usize) -> Vec<f64> {
    let n = p.len() - 1;
    let term = |j: usize, m: usize| {
        let (dp, dq) = (p[j + m] - p[j], q[j + m] - q[j]);
        dp * dp + dq * dq
    };
    let mut sums = Vec::with_capacity(ncut);
    let mut m0 = 1;
    while m0 + LAGS - 1 <= ncut {
        // j below n − (m0 + LAGS − 1) is in range for every lag of the group.
        let common = n - (m0 + LAGS - 1);
        // −0.0, where f64's Sum starts: an empty sum is −0.0 there too.
        let mut acc = [-0.0f64; LAGS];
        for j in 0..common {
            let (pj, qj) = (p[j], q[j]);
            let (pw, qw) = (&p[j + m0..j + m0 + LAGS], &q[j + m0..j + m0 + LAGS]);
            for l in 0..LAGS {
                let (dp, dq) = (pw[l] - pj, qw[l] - qj);
                acc[l] += dp * dp + dq * dq;
            }
        }
        for (l, a) in acc.iter_mut().enumerate() {
            for j in common..n - (m0 + l) {
                *a += term(j, m0 + l);
            }
        }
        sums.extend(acc);
        m0 += LAGS;
    }
    for m in m0..=ncut {
        sums.push((0..n - m).fold(-0.0, |a, j| a + term(j, m)));
    }
    sums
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
/// Most a subsequence may span, as a fraction of the whole set's extent, for its k
/// subsequences to be k pieces visited in turn. At 1770 rad/s on configs/paper-like.toml the
/// seven subsequences of a 400-sample orbit span 0.23 of the set, those of every other k ≤ 15
/// 0.98–1.0.
const ORDER_RATIO: f64 = 0.5;

/// Most the two halves of a subsequence may lie apart (their centroids, as a fraction of the
/// subsequence's extent): a piece is visited throughout the record, while a single curve whose
/// rotation is near a rational p/k is swept once, slowly, by each subsequence. At 1780 and
/// 1800 rad/s on configs/paper-like.toml (7 and 16 subsequences spanning 0.56 and 0.34 of the
/// set) the halves lie 0.59 and 0.40 apart; the seven pieces at 1770 and 1790 rad/s, 0.07 and
/// 0.15.
const DRIFT_RATIO: f64 = 0.25;

/// The largest extent (max − min) over the components of `set`.
fn extent<'a, const D: usize>(set: impl Iterator<Item = &'a [f64; D]>) -> f64 {
    let (lo, hi) = set.fold(
        ([f64::INFINITY; D], [f64::NEG_INFINITY; D]),
        |(lo, hi), s| {
            (
                std::array::from_fn(|c| lo[c].min(s[c])),
                std::array::from_fn(|c| hi[c].max(s[c])),
            )
        },
    );
    (0..D).map(|c| hi[c] - lo[c]).fold(0.0, f64::max)
}

/// The order of visits: the smallest k ≤ MAX_PIECES (at least 8 samples each) whose k
/// subsequences s_j, s_{j+k}, s_{j+2k}, … each span at most ORDER_RATIO of the whole set (one
/// piece if none does) and whose halves lie over each other. A set of k curves visited in turn
/// puts each subsequence on one curve, however close the curves lie; a multiple of k does so
/// too, so the smallest is taken; a single curve, or curves visited in no fixed order, leave
/// every subsequence spread over the set.
pub fn order_of_visits<const D: usize>(samples: &[[f64; D]]) -> u32 {
    let top = MAX_PIECES.min(samples.len() / 8);
    let whole = extent(samples.iter());
    if top < 2 || !whole.is_finite() || whole <= 0.0 {
        return 1;
    }
    (2..=top)
        .find(|&k| {
            (0..k).all(|j| {
                let sub: Vec<&[f64; D]> = samples[j..].iter().step_by(k).collect();
                let span = extent(sub.iter().copied());
                let (a, b) = sub.split_at(sub.len() / 2);
                let (ca, cb) = (centroid(a), centroid(b));
                let apart = (0..D).map(|c| (ca[c] - cb[c]).abs()).fold(0.0, f64::max);
                span <= ORDER_RATIO * whole && apart <= DRIFT_RATIO * span
            })
        })
        .map_or(1, |k| k as u32)
}

fn centroid<const D: usize>(set: &[&[f64; D]]) -> [f64; D] {
    std::array::from_fn(|c| set.iter().map(|s| s[c]).sum::<f64>() / set.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn lags_side_by_side_sum_each_lag_as_one_lag_alone_does_bit_for_bit() {
        // A walk with steps of mixed magnitudes, so that rounding depends on the order of j.
        let (mut p, mut q, mut x) = (vec![0.0], vec![0.0], 0.37f64);
        for _ in 0..400 {
            x = 3.9 * x * (1.0 - x);
            p.push(p.last().unwrap() + (x - 0.5) * 1e3f64.powf(x));
            q.push(q.last().unwrap() + (0.5 - x).powi(3));
        }
        for (len, ncut) in [(401, 40), (401, 17), (401, 5), (60, 59), (9, 8)] {
            let (p, q) = (&p[..len], &q[..len]);
            let n = len - 1;
            let alone: Vec<f64> = (1..=ncut)
                .map(|m| {
                    (0..n - m)
                        .map(|j| (p[j + m] - p[j]).powi(2) + (q[j + m] - q[j]).powi(2))
                        .sum::<f64>()
                })
                .collect();
            let side = displacement_sums(p, q, ncut);
            assert_eq!(side.len(), ncut);
            for (m, (a, b)) in alone.iter().zip(&side).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "lag {} of {ncut}, n = {n}", m + 1);
            }
        }
    }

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
    fn pieces_of_banded_tori_are_the_curves_visited_in_turn() {
        let rho = (5f64.sqrt() - 1.0) / 2.0;
        // Three small circles around three centres, visited in turn: a 3-piece torus.
        let centres = [[0.0, 0.0], [5.0, 1.0], [2.0, 4.0]];
        let three: Vec<[f64; 2]> = (0..300)
            .map(|n| {
                let (c, a) = (centres[n % 3], TAU * rho * n as f64);
                [c[0] + 0.5 * a.cos(), c[1] + 0.5 * a.sin()]
            })
            .collect();
        assert_eq!(order_of_visits(&three), 3);
        let one: Vec<[f64; 2]> = three.iter().step_by(3).copied().collect();
        assert_eq!(order_of_visits(&one), 1);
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
        assert_eq!(order_of_visits(&shuffled), 1);
        // Seven curves visited in turn, each as wide as the gaps between them (what the gap
        // test missed at 1770 rad/s), are seven pieces; one circle whose rotation is near 1/7
        // is one (each subsequence sweeps an arc once).
        let seven: Vec<[f64; 2]> = (0..200)
            .map(|n| {
                let (c, a) = (TAU * (n % 7) as f64 / 7.0, TAU * rho * n as f64);
                [4.0 * c.cos() + 1.5 * a.cos(), 4.0 * c.sin() + 1.5 * a.sin()]
            })
            .collect();
        assert_eq!(order_of_visits(&seven), 7);
        let near: Vec<[f64; 2]> = (0..200)
            .map(|n| {
                let a = TAU * (1.0 / 7.0 + 0.0007) * n as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        assert_eq!(order_of_visits(&near), 1);
    }
}
