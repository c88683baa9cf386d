//! When a basin point may stop early: the neighbourhood of an attractor already confirmed, and
//! whether a trajectory's latest returns stay in it or recur on themselves (after the recurrence
//! method of Attractors.jl, `AttractorsViaRecurrences`, with the grouping's set distance in place
//! of its cells).
//!
//! A neighbourhood is a confirmed attractor's set, sampled densely (scaled, the compared
//! components), with the radius max(abs_tol, SETTLE_REL × its extent). A trajectory whose last
//! returns all lie within that radius of the set has reached that attractor. The radius is far
//! tighter than the grouping's (rel_tol = 0.1 of the extent, widened to 1.5 × the spacing of a
//! sparse set): at 2400 rad/s on the default preset, points near the basin boundary ride within
//! 0.26–0.97 (scaled) of the whirl for over 100 returns before they fall to the small orbit,
//! while points of the whirl's basin come within 0.03–0.1 of a 1024-point sample of it in 40–60
//! returns; the grouping's radius there is 1.3. One whose newer returns lie on its older ones
//! (with the grouping's radius) is on some attractor, though perhaps one not known yet.

use super::attractors::{GroupTol, directed, extent, max_gap};

/// A neighbourhood's radius relative to its set's extent (see the module's text).
pub const SETTLE_REL: f64 = 0.015;

/// The neighbourhood of one confirmed attractor.
#[derive(Clone, Debug, PartialEq)]
pub struct Neighbourhood {
    pts: Vec<Vec<f64>>,
    radius: f64,
    /// The grouping's radius around the set (`lies_on`), kept: it takes O(n²) to find.
    loose: f64,
}

/// The radius the grouping allows around `pts`: max(rel_tol × extent, abs_tol, 1.5 × the
/// largest nearest-neighbour spacing).
fn grouping_radius(pts: &[Vec<f64>], tol: GroupTol) -> f64 {
    (tol.rel_tol * extent(pts))
        .max(tol.abs_tol)
        .max(1.5 * max_gap(pts))
}

/// Whether every point of `a` has a point of `set` within `r` (max norm; lengths equal). Any
/// one will do, so the search stops there: cheaper than the directed distance.
fn within(a: &[Vec<f64>], set: &[Vec<f64>], r: f64) -> bool {
    let near = |x: &Vec<f64>, y: &Vec<f64>| x.iter().zip(y).all(|(p, q)| (p - q).abs() <= r);
    !a.is_empty()
        && a.iter().all(|p| p.len() == set[0].len())
        && a.iter().all(|x| set.iter().any(|y| near(x, y)))
}

/// `samples` reduced to their first `comps` components, as the set distance takes them.
fn points<const D: usize>(samples: &[[f64; D]], comps: usize) -> Vec<Vec<f64>> {
    samples.iter().map(|s| s[..comps].to_vec()).collect()
}

impl Neighbourhood {
    /// The neighbourhood of the attractor sampled by `pts` (scaled points of equal length), with
    /// the radius max(abs_tol, SETTLE_REL × extent); None for an empty set (a failed run has no
    /// attractor to stop on).
    pub fn of(pts: Vec<Vec<f64>>, tol: GroupTol) -> Option<Neighbourhood> {
        if pts.is_empty() || pts.iter().any(|p| p.is_empty() || p.len() != pts[0].len()) {
            return None;
        }
        let radius = (SETTLE_REL * extent(&pts)).max(tol.abs_tol);
        let loose = grouping_radius(&pts, tol);
        Some(Neighbourhood { pts, radius, loose })
    }

    /// The set's points.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.pts
    }

    /// Whether `pts` lie on the set as the grouping would see it (`lies_on`): close to the
    /// attractor, though perhaps not yet within the radius.
    pub fn near(&self, pts: &[Vec<f64>]) -> bool {
        within(pts, &self.pts, self.loose)
    }

    /// The radius: how far a return may lie from the set.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Whether every one of `samples` (scaled) lies within the radius of the set, compared on
    /// the set's components.
    pub fn holds<const D: usize>(&self, samples: &[[f64; D]]) -> bool {
        let comps = self.pts[0].len();
        comps <= D && self.holds_points(&points(samples, comps))
    }

    /// `holds` of points already reduced to the set's components (another final set).
    pub fn holds_points(&self, pts: &[Vec<f64>]) -> bool {
        within(pts, &self.pts, self.radius)
    }
}

/// Whether the set `a` lies on the set `b` as the grouping would see it (every point of `a`
/// within the grouping's radius around `b`): both reduced to the compared components.
pub fn lies_on(a: &[Vec<f64>], b: &[Vec<f64>], tol: GroupTol) -> bool {
    !a.is_empty() && !b.is_empty() && directed(a, b) <= grouping_radius(b, tol)
}

/// Whether the newer half of `samples` (scaled, in time order) lies on the older half, within
/// the radius the grouping would allow around the older half, with an extent that differs from
/// the older half's by at most the grouping's tolerance: the trajectory recurs, so it has reached
/// an attractor (a known one or not) rather than still drifting or contracting onto one.
pub fn recurrent<const D: usize>(samples: &[[f64; D]], comps: usize, tol: GroupTol) -> bool {
    comps > 0 && comps <= D && recurs(&points(samples, comps), tol)
}

/// `recurrent` of points already reduced to the compared components (a thinned final set, in
/// time order).
pub fn recurs(pts: &[Vec<f64>], tol: GroupTol) -> bool {
    if pts.len() < 2 || pts[0].is_empty() {
        return false;
    }
    let (old, new) = pts.split_at(pts.len() / 2);
    let (eo, en) = (extent(old), extent(new));
    let t = (tol.rel_tol * eo.max(en)).max(tol.abs_tol);
    (eo - en).abs() <= t && directed(new, old) <= grouping_radius(old, tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(r: f64, n: usize, cx: f64) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let a = 0.618 * k as f64 * std::f64::consts::TAU;
                [cx + r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn a_set_on_the_attractor_is_held_and_one_off_it_is_not() {
        let tol = GroupTol::default();
        let n = Neighbourhood::of(points(&circle(1.0, 1024, 0.0), 2), tol).unwrap();
        // The radius follows the extent (2, the diameter), not the grouping's tolerance.
        assert!(
            (n.radius() - SETTLE_REL * 2.0).abs() < 1e-4,
            "{}",
            n.radius()
        );
        // The same circle sampled at other phases: held.
        let later: Vec<[f64; 2]> = circle(1.0, 1056, 0.0)[1024..].to_vec();
        assert!(n.holds(&later));
        // A circle 5 % larger (within the grouping's tolerance, outside the radius), a small one
        // elsewhere, and one stray return: not held.
        assert!(!n.holds(&circle(1.05, 32, 0.0)));
        assert!(!n.holds(&circle(0.01, 32, 5.0)));
        let mut one_off = later.clone();
        one_off[7] = [3.0, 0.0];
        assert!(!n.holds(&one_off));
        assert!(!n.holds::<2>(&[]));
        assert!(Neighbourhood::of(Vec::new(), tol).is_none());
    }

    #[test]
    fn a_fixed_point_is_held_only_within_the_absolute_tolerance() {
        let tol = GroupTol::default();
        let n = Neighbourhood::of(vec![vec![0.5, 0.5]; 8], tol).unwrap();
        assert!(n.holds(&[[0.5 + 0.9 * tol.abs_tol, 0.5]; 4]));
        assert!(!n.holds(&[[0.5 + 1.1 * tol.abs_tol, 0.5]; 4]));
    }

    #[test]
    fn recurrence_tells_a_settled_trajectory_from_a_drifting_one() {
        let tol = GroupTol::default();
        assert!(recurrent(&circle(1.0, 32, 0.0), 2, tol));
        // A period-2 orbit recurs; a spiral still contracting by 10 % a return does not.
        let p2: Vec<[f64; 2]> = (0..32).map(|k| [(-1.0f64).powi(k), 0.0]).collect();
        assert!(recurrent(&p2, 2, tol));
        let spiral: Vec<[f64; 2]> = (0..32)
            .map(|k| {
                let (r, a) = (0.9f64.powi(k), 2.0 * k as f64);
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        assert!(!recurrent(&spiral, 2, tol));
        assert!(!recurrent(&spiral[..1], 2, tol));
    }
}
