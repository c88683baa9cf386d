//! Test support: comparing two runs of the same instance: pointwise where the motion is regular, by attractor
//! (bounding box and distribution distance of the Poincaré set) where it is sensitive.

/// Largest pointwise difference |a_n − b_n| (same samples in both).
pub fn max_pointwise(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Attractor-level comparison of two Poincaré sets of one coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttractorDistance {
    /// Largest difference of the sets' minima or maxima (same unit as the data).
    pub bbox: f64,
    /// 1-Wasserstein distance between the two empirical distributions (same unit).
    pub wasserstein: f64,
    /// Extent max − min of the first set, the scale the others are judged against.
    pub extent: f64,
}

/// Compares the sets as distributions: insensitive to the order in which points were visited,
/// which is what survives when nearby trajectories separate exponentially.
pub fn attractor_distance(a: &[f64], b: &[f64]) -> AttractorDistance {
    let mut sa = a.to_vec();
    let mut sb = b.to_vec();
    sa.sort_by(f64::total_cmp);
    sb.sort_by(f64::total_cmp);
    let (amin, amax) = (sa[0], sa[sa.len() - 1]);
    let (bmin, bmax) = (sb[0], sb[sb.len() - 1]);
    // W1 between empirical CDFs: the mean gap between quantiles on a common grid.
    let m = sa.len().max(sb.len()) * 4;
    let q = |s: &[f64], u: f64| s[((u * s.len() as f64) as usize).min(s.len() - 1)];
    let w = (0..m)
        .map(|i| (i as f64 + 0.5) / m as f64)
        .map(|u| (q(&sa, u) - q(&sb, u)).abs())
        .sum::<f64>()
        / m as f64;
    AttractorDistance {
        bbox: (amin - bmin).abs().max((amax - bmax).abs()),
        wasserstein: w,
        extent: amax - amin,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attractor_distance_ignores_order_but_sees_shifts() {
        let a: Vec<f64> = (0..200).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut b = a.clone();
        b.reverse();
        let d = attractor_distance(&a, &b);
        assert_eq!(d.bbox, 0.0);
        assert!(d.wasserstein < 1e-12);
        assert!(max_pointwise(&a, &b) > 1.0);
        let shifted: Vec<f64> = a.iter().map(|x| x + 0.01).collect();
        let d = attractor_distance(&a, &shifted);
        assert!((d.bbox - 0.01).abs() < 1e-12 && (d.wasserstein - 0.01).abs() < 1e-3);
        let (lo, hi) = a
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert_eq!(d.extent, hi - lo);
    }
}
