//! The regime table: contiguous speed intervals of one motion class, and the bifurcations
//! between neighbouring intervals, located to within the sweep step.

use super::classify::Motion;
use super::summary::Summary;

/// One instance's classification, as the regime table needs it.
#[derive(Clone, Debug)]
pub struct Point {
    pub omega: f64,
    pub motion: Motion,
    /// max − min of x_p over the Poincaré set, m.
    pub xp_extent: f64,
    /// Mean x_p over the Poincaré set, m.
    pub xp_mean: f64,
    /// Largest Lyapunov exponent, 1/s (NaN when not computed).
    pub lyapunov: f64,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Regime {
    pub start_rad_s: f64,
    pub end_rad_s: f64,
    pub motion: String,
    /// k of a locked class (its pieces in the Poincaré map), 0 otherwise.
    pub period: u32,
    pub speeds: usize,
    pub xp_extent_min_m: f64,
    pub xp_extent_max_m: f64,
    pub lyapunov_min_1_s: f64,
    pub lyapunov_max_1_s: f64,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Transition {
    /// The bifurcation lies between these two grid speeds, rad/s.
    pub below_rad_s: f64,
    pub above_rad_s: f64,
    pub from: String,
    pub to: String,
    pub kind: String,
}

/// The paper's reported behaviour (section 3, e = 0.03 mm), for the side-by-side table.
pub const PAPER: [(&str, &str); 4] = [
    (
        "1938-2500 rad/s",
        "period-1 at the high end; going down: quasi-periodic, then chaos",
    ),
    (
        "2060 rad/s",
        "reverse Hopf bifurcation to period-2 motion of smaller amplitude",
    ),
    (
        "1736-1938 rad/s",
        "quasi-periodic (closed curves in the Poincaré map), large amplitudes",
    ),
    (
        "~1770 rad/s",
        "quasi-periodic state with period-7 character",
    ),
];

/// The regime-table points of initial condition 0 in the first parameter cell, sorted by speed.
pub fn points_of(rows: &[Summary]) -> Vec<Point> {
    let mut pts: Vec<Point> = rows
        .iter()
        .filter(|r| r.ic == 0 && r.cell == 0)
        .map(|r| Point {
            omega: r.omega,
            motion: r.motion,
            xp_extent: r.x_p().size(),
            xp_mean: r.x_p().mean,
            lyapunov: r.lyapunov_per_second().0,
        })
        .collect();
    pts.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    pts
}

/// A change of the Poincaré set's extent by more than this factor between neighbouring speeds
/// marks a jump: a saddle-node jump between coexisting branches, or the birth of a large torus.
const JUMP_FACTOR: f64 = 10.0;

/// The bifurcation between class `a` (the lower speed) and `b`, in the terms of a response on
/// the forcing torus: a locked period-k response doubles (k → 2k), loses its lock to a 3-torus
/// (a Neimark–Sacker bifurcation: the torus's own frequency is born), or gives way to chaos.
fn kind(a: &Motion, b: &Motion, jump: bool) -> String {
    use Motion::*;
    let s = match (a, b) {
        (Periodic(k), Periodic(m)) if *m == 2 * *k => "period doubling on the torus (k to 2k)",
        (Periodic(k), Periodic(m)) if *k == 2 * *m => "period halving on the torus (2k to k)",
        (Periodic(k), Periodic(m)) if k == m => "same class",
        (Periodic(_), Periodic(_)) => "locked to locked (k changes)",
        (Periodic(_), QuasiPeriodic) => "torus birth (Neimark-Sacker): locked to 3-torus",
        (QuasiPeriodic, Periodic(_)) => "locking (Neimark-Sacker, reversed): 3-torus to locked",
        (OutOfRange, _) | (_, OutOfRange) => "edge of the model's range",
        (Failed, _) | (_, Failed) => "failure boundary",
        (Undetermined, _) | (_, Undetermined) => "class unresolved on one side",
        (Periodic(_) | QuasiPeriodic, Chaotic) => "regular to chaotic",
        (Chaotic, Periodic(_) | QuasiPeriodic) => "chaotic to regular",
        (QuasiPeriodic, QuasiPeriodic) | (Chaotic, Chaotic) => "same class",
    };
    if jump && s == "same class" {
        "amplitude jump within the class (saddle-node-like)".to_string()
    } else if jump {
        format!("{s}, with an amplitude jump (saddle-node-like)")
    } else {
        s.to_string()
    }
}

/// Builds the table from points sorted by speed (one initial condition).
pub fn regimes(points: &[Point]) -> (Vec<Regime>, Vec<Transition>) {
    let mut regimes: Vec<Regime> = Vec::new();
    let mut transitions = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let label = p.motion.label();
        match regimes.last_mut() {
            // A new regime where the class changes, or where the set's size jumps within a class.
            Some(r) if r.motion == label && !is_jump(&points[i - 1], p) => {
                r.end_rad_s = p.omega;
                r.speeds += 1;
                r.xp_extent_min_m = r.xp_extent_min_m.min(p.xp_extent);
                r.xp_extent_max_m = r.xp_extent_max_m.max(p.xp_extent);
                r.lyapunov_min_1_s = r.lyapunov_min_1_s.min(p.lyapunov);
                r.lyapunov_max_1_s = r.lyapunov_max_1_s.max(p.lyapunov);
            }
            _ => {
                if i > 0 {
                    let q = &points[i - 1];
                    transitions.push(Transition {
                        below_rad_s: q.omega,
                        above_rad_s: p.omega,
                        from: q.motion.label(),
                        to: label.clone(),
                        kind: kind(&q.motion, &p.motion, is_jump(q, p)),
                    });
                }
                regimes.push(Regime {
                    start_rad_s: p.omega,
                    end_rad_s: p.omega,
                    motion: label,
                    period: p.motion.period(),
                    speeds: 1,
                    xp_extent_min_m: p.xp_extent,
                    xp_extent_max_m: p.xp_extent,
                    lyapunov_min_1_s: p.lyapunov,
                    lyapunov_max_1_s: p.lyapunov,
                });
            }
        }
    }
    (regimes, transitions)
}

fn is_jump(a: &Point, b: &Point) -> bool {
    let (lo, hi) = (a.xp_extent.min(b.xp_extent), a.xp_extent.max(b.xp_extent));
    hi > JUMP_FACTOR * lo.max(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_and_bifurcation_kinds() {
        let mk = |w: f64, m: Motion, e: f64| Point {
            omega: w,
            motion: m,
            xp_extent: e,
            xp_mean: 0.0,
            lyapunov: -1.0,
        };
        let pts = vec![
            mk(1.0, Motion::Periodic(1), 1e-9),
            mk(2.0, Motion::Periodic(1), 1e-9),
            mk(3.0, Motion::Periodic(2), 1e-5),
            mk(4.0, Motion::QuasiPeriodic, 1e-5),
            mk(5.0, Motion::Chaotic, 2e-5),
            mk(6.0, Motion::Chaotic, 2e-5),
            mk(7.0, Motion::Chaotic, 1e-7),
        ];
        let (r, t) = regimes(&pts);
        assert_eq!(r.len(), 5);
        assert_eq!(r[3].speeds, 2);
        assert!(t[3].kind.contains("jump") && t[3].from == t[3].to);
        assert_eq!(
            (r[0].start_rad_s, r[0].end_rad_s, r[0].speeds),
            (1.0, 2.0, 2)
        );
        assert!(t[0].kind.starts_with("period doubling") && t[0].kind.contains("jump"));
        assert_eq!((t[0].below_rad_s, t[0].above_rad_s), (2.0, 3.0));
        assert!(t[1].kind.starts_with("torus birth"));
        assert_eq!(t[2].kind, "regular to chaotic");
    }
}
