//! Which initial conditions end on the same attractor: final Poincaré sets grouped by motion
//! class, period and set distance, with stable labels.
//!
//! Two sets are the same attractor when their classes and periods agree, their extents differ by
//! at most t, and every point of the candidate lies within t of the representative's set (in
//! scaled coordinates, max norm over the compared components), with t = max(rel_tol × the
//! larger extent, abs_tol). Sets are compared as sets, so a period-k orbit entered at a different
//! phase, or a torus sampled at different points, still matches. To keep a 512 × 512 basin
//! cheap, a candidate is thinned to SUBSAMPLE points and a representative to REP_POINTS. A
//! representative sampled sparsely along a curve has holes between its points, so the point
//! tolerance is widened to 1.5 × its largest nearest-neighbour spacing, and each member that
//! joins adds its points to the representative (up to REP_POINTS) so that it fills in.

use super::classify::Motion;

/// Returns of each basin point kept to mark the attractor it reaches on the map: enough for
/// every piece of a period-k set up to k = 32 and for the outline of a torus.
pub const MARK_POINTS: usize = 32;

pub const SUBSAMPLE: usize = 32;
pub const REP_POINTS: usize = 256;

#[derive(Clone, Copy, Debug)]
pub struct GroupTol {
    pub rel_tol: f64,
    pub abs_tol: f64,
}

impl Default for GroupTol {
    fn default() -> Self {
        // abs_tol 1e-2 of the scale: 50 nm with the clearance. Below it sets are not resolved:
        // at weakly damped speeds (λ1 ≈ −3.6 1/s at 2215 rad/s) 500 transient revolutions still
        // leave ~10 nm between sets of one attractor, while the distinct attractors found here
        // differ by micrometres.
        GroupTol {
            rel_tol: 0.1,
            abs_tol: 1e-2,
        }
    }
}

/// A distinct attractor among a set of initial conditions.
#[derive(Clone, Debug, PartialEq)]
pub struct Attractor {
    /// Stable label: attractors ordered by class, period, then extent and mean of component 0.
    pub id: usize,
    pub motion: Motion,
    /// Indices of the members (into the input).
    pub members: Vec<usize>,
    /// Extent (largest max − min over the compared components) of the first member, scaled.
    pub extent: f64,
    /// Mean of each compared component over the first member, scaled.
    pub mean: Vec<f64>,
}

pub(crate) fn thin<const D: usize>(s: &[[f64; D]], comps: usize, max: usize) -> Vec<Vec<f64>> {
    let step = s.len().div_ceil(max).max(1);
    s.iter()
        .step_by(step)
        .map(|p| p[..comps].to_vec())
        .collect()
}

pub(crate) fn extent(s: &[Vec<f64>]) -> f64 {
    (0..s[0].len())
        .map(|c| {
            let (lo, hi) = s
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                    (l.min(p[c]), h.max(p[c]))
                });
            hi - lo
        })
        .fold(0.0, f64::max)
}

/// Directed Hausdorff distance: the farthest point of `a` from the set `b`.
pub(crate) fn directed(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    let d = |x: &Vec<f64>, y: &Vec<f64>| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    a.iter()
        .map(|x| b.iter().map(|y| d(x, y)).fold(f64::INFINITY, f64::min))
        .fold(0.0, f64::max)
}

fn class_rank(m: &Motion) -> (u32, u32) {
    match m {
        Motion::Periodic(k) => (0, 2 * *k),
        Motion::Doubled(k) => (0, 2 * *k + 1),
        Motion::QuasiPeriodic => (1, 0),
        Motion::Chaotic => (2, 0),
        Motion::Undetermined => (3, 0),
        Motion::Failed => (4, 0),
        Motion::OutOfRange => (5, 0),
    }
}

struct Rep {
    motion: Motion,
    pts: Vec<Vec<f64>>,
    ext: f64,
    /// Largest distance from a point of `pts` to its nearest neighbour there.
    gap: f64,
    members: Vec<usize>,
}

pub(crate) fn max_gap(p: &[Vec<f64>]) -> f64 {
    let d = |x: &Vec<f64>, y: &Vec<f64>| {
        x.iter()
            .zip(y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    (0..p.len())
        .map(|i| {
            (0..p.len())
                .filter(|&j| j != i)
                .map(|j| d(&p[i], &p[j]))
                .fold(f64::INFINITY, f64::min)
        })
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
}

/// What the grouping uses of one set: SUBSAMPLE points to match, REP_POINTS points (None when
/// the same) should it found a new attractor, and its extent over those.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Thinned {
    pub pts: Vec<Vec<f64>>,
    pub rep: Option<Vec<Vec<f64>>>,
    pub ext: f64,
}

/// The set `s` as the grouping uses it (its first `comps` components).
pub fn thinned<const D: usize>(s: &[[f64; D]], comps: usize) -> Thinned {
    if s.is_empty() {
        return Thinned {
            pts: Vec::new(),
            rep: None,
            ext: 0.0,
        };
    }
    let pts = thin(s, comps, SUBSAMPLE);
    let rep = thin(s, comps, REP_POINTS);
    let ext = extent(&rep);
    Thinned {
        rep: (rep != pts).then_some(rep),
        pts,
        ext,
    }
}

/// Groups sets one at a time (a basin arrives chunk by chunk), then assigns stable labels.
pub struct Grouper {
    comps: usize,
    tol: GroupTol,
    reps: Vec<Rep>,
    count: usize,
}

impl Grouper {
    pub fn new(comps: usize, tol: GroupTol) -> Self {
        Grouper {
            comps,
            tol,
            reps: Vec::new(),
            count: 0,
        }
    }

    /// Adds the next set (scaled; the first `comps` components are compared) with its class.
    pub fn add<const D: usize>(&mut self, s: &[[f64; D]], m: Motion) {
        let t = thinned(s, self.comps);
        self.add_thinned(t, m);
    }

    /// Adds the next set as `thinned` reduced it: the same grouping as `add` of the set, from
    /// what a checkpoint keeps of it.
    pub fn add_thinned(&mut self, t: Thinned, m: Motion) {
        let i = self.count;
        self.count += 1;
        let comps = self.comps;
        if m == Motion::Failed || t.pts.is_empty() {
            // All failed instances form one group: "diverged/failed".
            match self.reps.iter().position(|r| r.motion == Motion::Failed) {
                Some(k) => self.reps[k].members.push(i),
                None => self.reps.push(Rep {
                    motion: Motion::Failed,
                    pts: vec![],
                    ext: 0.0,
                    gap: 0.0,
                    members: vec![i],
                }),
            }
            return;
        }
        let Thinned { pts, rep, ext } = t;
        let tol = self.tol;
        let cen = |p: &[Vec<f64>], c: usize| p.iter().map(|x| x[c]).sum::<f64>() / p.len() as f64;
        // An undetermined set is the same attractor as a classified one it lies on: the class
        // was left open for it (a short or borderline run), not found to differ.
        let compatible =
            |a: Motion| a == m || a == Motion::Undetermined || m == Motion::Undetermined;
        let found = self.reps.iter().position(|r| {
            compatible(r.motion) && !r.pts.is_empty() && {
                let t = (tol.rel_tol * r.ext.max(ext)).max(tol.abs_tol);
                // Cheap rejections first: extents and centroids.
                (r.ext - ext).abs() <= t
                    && (0..comps).all(|c| {
                        (cen(&r.pts, c) - cen(&pts, c)).abs() <= 2.0 * t + 0.5 * r.ext.max(ext)
                    })
                    && directed(&pts, &r.pts) <= t.max(1.5 * r.gap)
            }
        });
        match found {
            Some(k) => {
                let r = &mut self.reps[k];
                r.members.push(i);
                // The attractor takes the class its classified members show.
                if r.motion == Motion::Undetermined {
                    r.motion = m;
                }
                if r.pts.len() < REP_POINTS {
                    let room = REP_POINTS - r.pts.len();
                    r.pts.extend(pts.into_iter().take(room));
                    r.gap = max_gap(&r.pts);
                }
            }
            None => {
                let rp = rep.unwrap_or_else(|| pts.clone());
                let gap = max_gap(&rp);
                self.reps.push(Rep {
                    motion: m,
                    pts: rp,
                    ext,
                    gap,
                    members: vec![i],
                })
            }
        }
    }

    /// Each added set's attractor id, and the attractors with stable ids: ordered by class,
    /// period, extent, then mean of the first compared component.
    pub fn finish(self) -> (Vec<usize>, Vec<Attractor>) {
        let reps = self.reps;
        let comps = self.comps;
        let mut label = vec![usize::MAX; self.count];
        let mut order: Vec<usize> = (0..reps.len()).collect();
        let mean0 = |r: &Rep| {
            if r.pts.is_empty() {
                0.0
            } else {
                r.pts.iter().map(|p| p[0]).sum::<f64>() / r.pts.len() as f64
            }
        };
        order.sort_by(|&a, &b| {
            let (ra, rb) = (&reps[a], &reps[b]);
            class_rank(&ra.motion)
                .cmp(&class_rank(&rb.motion))
                .then(ra.ext.total_cmp(&rb.ext))
                .then(mean0(ra).total_cmp(&mean0(rb)))
        });
        let mut out = Vec::with_capacity(reps.len());
        for (id, &k) in order.iter().enumerate() {
            let r = &reps[k];
            for &i in &r.members {
                label[i] = id;
            }
            let mean = if r.pts.is_empty() {
                vec![]
            } else {
                (0..comps)
                    .map(|c| r.pts.iter().map(|p| p[c]).sum::<f64>() / r.pts.len() as f64)
                    .collect()
            };
            out.push(Attractor {
                id,
                motion: r.motion,
                members: r.members.clone(),
                extent: r.ext,
                mean,
            });
        }
        (label, out)
    }
}

/// Groups the final sets `sets[i]` with classes `motions[i]` (see Grouper).
pub fn group<const D: usize>(
    sets: &[&[[f64; D]]],
    motions: &[Motion],
    comps: usize,
    tol: GroupTol,
) -> (Vec<usize>, Vec<Attractor>) {
    let mut g = Grouper::new(comps, tol);
    for (s, m) in sets.iter().zip(motions) {
        g.add(s, *m);
    }
    g.finish()
}

/// Fraction of grid cells with a differently labelled 4-neighbour, at grid spacing `stride`
/// cells (labels row-major, nx × ny).
pub fn boundary_fraction(labels: &[usize], nx: usize, ny: usize, stride: usize) -> f64 {
    let (mut bnd, mut tot) = (0usize, 0usize);
    let at = |i: usize, j: usize| labels[j * nx + i];
    for j in (0..ny).step_by(stride) {
        for i in (0..nx).step_by(stride) {
            tot += 1;
            let l = at(i, j);
            let diff = (i + stride < nx && at(i + stride, j) != l)
                || (j + stride < ny && at(i, j + stride) != l)
                || (i >= stride && at(i - stride, j) != l)
                || (j >= stride && at(i, j - stride) != l);
            bnd += diff as usize;
        }
    }
    bnd as f64 / tot.max(1) as f64
}

/// The uncertainty exponent of a basin grid: the slope α of ln f against ln ε over the
/// boundary fractions f at spacings ε = 1, 2, 4, 8 (those that leave ≥ 8 cells a side), with
/// its standard error from the fit's residuals (none from two spacings).
#[derive(Clone, Debug, PartialEq)]
pub struct UncertaintyFit {
    pub alpha: f64,
    pub std_err: Option<f64>,
    /// (spacing, boundary fraction) the fit rests on.
    pub points: Vec<(usize, f64)>,
}

/// The fit of `UncertaintyFit`; None with one basin (no boundary) or fewer than two spacings.
pub fn uncertainty_exponent(labels: &[usize], nx: usize, ny: usize) -> Option<UncertaintyFit> {
    let pts: Vec<(usize, f64)> = [1usize, 2, 4, 8]
        .iter()
        .filter(|&&s| nx / s >= 8 && ny / s >= 8)
        .map(|&s| (s, boundary_fraction(labels, nx, ny, s)))
        .collect();
    if pts.len() < 2 || pts.iter().any(|p| p.1 <= 0.0) {
        return None;
    }
    let xs: Vec<f64> = pts.iter().map(|p| (p.0 as f64).ln()).collect();
    let ys: Vec<f64> = pts.iter().map(|p| p.1.ln()).collect();
    let (alpha, std_err) = fit_slope(&xs, &ys);
    Some(UncertaintyFit {
        alpha,
        std_err,
        points: pts,
    })
}

/// Least-squares slope of y on x and its standard error √(Σr²/(n−2) / Σ(x−x̄)²) (None for
/// n = 2, where the line passes through both points).
pub fn fit_slope(xs: &[f64], ys: &[f64]) -> (f64, Option<f64>) {
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxx = xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    let slope = xs
        .iter()
        .zip(ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / sxx;
    let icpt = my - slope * mx;
    let std_err = (xs.len() > 2).then(|| {
        let ssr: f64 = xs
            .iter()
            .zip(ys)
            .map(|(x, y)| (y - icpt - slope * x).powi(2))
            .sum();
        (ssr / (n - 2.0) / sxx).sqrt()
    });
    (slope, std_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_sets_regardless_of_phase_and_orders_labels() {
        let circle = |r: f64, phase: f64, cx: f64| -> Vec<[f64; 2]> {
            (0..100)
                .map(|n| {
                    let a = 0.618 * n as f64 * std::f64::consts::TAU + phase;
                    [cx + r * a.cos(), r * a.sin()]
                })
                .collect()
        };
        let (a, b, c) = (
            circle(1.0, 0.0, 0.0),
            circle(1.0, 1.3, 0.0),
            circle(0.2, 0.0, 5.0),
        );
        let p2a: Vec<[f64; 2]> = (0..100)
            .map(|n| if n % 2 == 0 { [1.0, 0.0] } else { [-1.0, 0.0] })
            .collect();
        let p2b: Vec<[f64; 2]> = (0..100)
            .map(|n| if n % 2 == 0 { [-1.0, 0.0] } else { [1.0, 0.0] })
            .collect();
        let q = Motion::QuasiPeriodic;
        let sets: Vec<&[[f64; 2]]> = vec![&a, &b, &c, &p2a, &p2b];
        let (lab, att) = group(
            &sets,
            &[q, q, q, Motion::Periodic(2), Motion::Periodic(2)],
            2,
            GroupTol::default(),
        );
        assert_eq!(att.len(), 3);
        assert_eq!(lab[0], lab[1]);
        assert_ne!(lab[0], lab[2]);
        assert_eq!(lab[3], lab[4]);
        // Periodic first, then quasi-periodic by extent.
        assert_eq!(lab[3], 0);
        assert_eq!(lab[2], 1);
        assert_eq!(lab[0], 2);
        // An undetermined set on the same circle joins it (first or later), and the attractor
        // keeps the class of its classified members; a chaotic one on it does not.
        let u = Motion::Undetermined;
        let sets: Vec<&[[f64; 2]]> = vec![&a, &b, &a, &b];
        let (lab, att) = group(&sets, &[u, q, Motion::Chaotic, u], 2, GroupTol::default());
        assert_eq!((lab[0], lab[1], lab[3]), (lab[1], lab[1], lab[1]));
        assert_ne!(lab[2], lab[1]);
        assert_eq!(att[lab[1]].motion, q);
    }

    #[test]
    fn smooth_boundary_has_exponent_one_and_fraction_scales() {
        let n = 128;
        let labels: Vec<usize> = (0..n * n).map(|k| ((k % n) > n / 3) as usize).collect();
        let u = uncertainty_exponent(&labels, n, n).unwrap();
        assert!((u.alpha - 1.0).abs() < 0.15, "{u:?}");
        assert_eq!(u.points.len(), 4);
        assert!(u.std_err.unwrap() < 0.1, "{u:?}");
        assert!(uncertainty_exponent(&vec![0; n * n], n, n).is_none());
    }

    #[test]
    fn the_slope_error_is_that_of_least_squares() {
        // y = (0, 1, 2, 4) on x = (0, 1, 2, 3): slope 1.3, residuals (0.2, −0.1, −0.4, 0.3),
        // standard error √(0.30 / 2 / 5).
        let (s, e) = fit_slope(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 2.0, 4.0]);
        assert!((s - 1.3).abs() < 1e-12);
        assert!((e.unwrap() - 0.03f64.sqrt()).abs() < 1e-12);
        assert_eq!(fit_slope(&[0.0, 1.0], &[0.0, 2.0]), (2.0, None));
    }
}
