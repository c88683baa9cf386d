//! The regime table: contiguous speed intervals of one motion class, and the bifurcations
//! between neighbouring intervals, located to within the sweep step. A speed whose response had
//! not settled (analysis::settle) never opens a regime or a bifurcation: it is counted, flagged,
//! in the regime below it, and a bifurcation across it says so.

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
    /// Whether the record the class is on had settled (true where no settling ran).
    pub settled: bool,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Regime {
    pub start_rad_s: f64,
    pub end_rad_s: f64,
    pub motion: String,
    /// k of a locked class (its pieces in the Poincaré map), 0 otherwise.
    pub period: u32,
    pub speeds: usize,
    /// Of `speeds`, those whose response had not settled (their own classes may differ).
    pub unsettled: usize,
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
            settled: r.settling.is_none_or(|s| s.settled()),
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
        (Periodic(k), Doubled(m)) if k == m => "torus doubling (a curve to one covering ψ twice)",
        (Doubled(k), Periodic(m)) if k == m => "torus halving (a doubled curve to one over ψ)",
        (Periodic(k), Periodic(m)) if *m == 2 * *k => "period doubling on the torus (k to 2k)",
        (Periodic(k), Periodic(m)) if *k == 2 * *m => "period halving on the torus (2k to k)",
        (Periodic(k), Periodic(m)) | (Doubled(k), Doubled(m)) if k == m => "same class",
        (Periodic(_) | Doubled(_), Periodic(_) | Doubled(_)) => "locked to locked (k changes)",
        (Periodic(_) | Doubled(_), QuasiPeriodic) => {
            "torus birth (Neimark-Sacker): locked to 3-torus"
        }
        (QuasiPeriodic, Periodic(_) | Doubled(_)) => {
            "locking (Neimark-Sacker, reversed): 3-torus to locked"
        }
        (OutOfRange, _) | (_, OutOfRange) => "edge of the model's range",
        (Failed, _) | (_, Failed) => "failure boundary",
        (Undetermined, _) | (_, Undetermined) => "class unresolved on one side",
        (Periodic(_) | Doubled(_) | QuasiPeriodic, Chaotic) => "regular to chaotic",
        (Chaotic, Periodic(_) | Doubled(_) | QuasiPeriodic) => "chaotic to regular",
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

/// Builds the table from points sorted by speed (one initial condition). Unsettled points are
/// skipped in the comparisons and counted in the regime below them (the first regime where
/// they lead); where every point is unsettled, they are compared as they are.
pub fn regimes(points: &[Point]) -> (Vec<Regime>, Vec<Transition>) {
    let any_settled = points.iter().any(|p| p.settled);
    let mut regimes: Vec<Regime> = Vec::new();
    let mut transitions = Vec::new();
    let mut last: Option<&Point> = None;
    // Unsettled points not yet placed: before the first settled one, or since the last.
    let mut waiting: Vec<&Point> = Vec::new();
    for p in points {
        if any_settled && !p.settled {
            waiting.push(p);
            continue;
        }
        let label = p.motion.label();
        let between = waiting.len();
        match (regimes.last_mut(), last) {
            // A new regime where the class changes, or where the set's size jumps within a class.
            (Some(r), Some(q)) if r.motion == label && !is_jump(q, p) => {
                r.end_rad_s = p.omega;
                r.add(p, &waiting);
            }
            (current, q) => {
                if let (Some(r), Some(q)) = (current, q) {
                    // The speeds that had not settled stay with the regime below.
                    if let Some(w) = waiting.last() {
                        r.end_rad_s = w.omega;
                    }
                    r.add_unsettled(&waiting);
                    let mut kind = kind(&q.motion, &p.motion, is_jump(q, p));
                    if between > 0 {
                        kind += &format!(
                            "; {between} unsettled speed{} between",
                            if between == 1 { "" } else { "s" }
                        );
                    }
                    transitions.push(Transition {
                        below_rad_s: q.omega,
                        above_rad_s: p.omega,
                        from: q.motion.label(),
                        to: label.clone(),
                        kind,
                    });
                    waiting.clear();
                }
                let first = waiting.first().map_or(p.omega, |w| w.omega);
                let mut r = Regime {
                    start_rad_s: first,
                    end_rad_s: p.omega,
                    motion: label,
                    period: p.motion.period(),
                    speeds: 0,
                    unsettled: 0,
                    xp_extent_min_m: f64::INFINITY,
                    xp_extent_max_m: f64::NEG_INFINITY,
                    lyapunov_min_1_s: f64::INFINITY,
                    lyapunov_max_1_s: f64::NEG_INFINITY,
                };
                r.add(p, &waiting);
                regimes.push(r);
            }
        }
        waiting.clear();
        last = Some(p);
    }
    if let (Some(r), Some(w)) = (regimes.last_mut(), waiting.last()) {
        r.end_rad_s = w.omega;
        r.add_unsettled(&waiting);
    }
    (regimes, transitions)
}

impl Regime {
    /// Adds settled point `p` (its extent and λ1 make the ranges) and the unsettled `before` it.
    fn add(&mut self, p: &Point, before: &[&Point]) {
        self.speeds += 1;
        self.unsettled += usize::from(!p.settled);
        self.xp_extent_min_m = self.xp_extent_min_m.min(p.xp_extent);
        self.xp_extent_max_m = self.xp_extent_max_m.max(p.xp_extent);
        // NaN (no λ1) leaves the range as it is; a regime of NaN only keeps NaN.
        self.lyapunov_min_1_s = nan_min(self.lyapunov_min_1_s, p.lyapunov);
        self.lyapunov_max_1_s = nan_max(self.lyapunov_max_1_s, p.lyapunov);
        self.add_unsettled(before);
    }

    fn add_unsettled(&mut self, pts: &[&Point]) {
        self.speeds += pts.len();
        self.unsettled += pts.len();
    }
}

fn nan_min(a: f64, b: f64) -> f64 {
    if a.is_infinite() { b } else { a.min(b) }
}

fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_infinite() { b } else { a.max(b) }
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
            settled: true,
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

    #[test]
    fn an_unsettled_speed_never_splits_a_regime_or_makes_a_bifurcation() {
        let mk = |w: f64, m: Motion, e: f64, settled: bool| Point {
            omega: w,
            motion: m,
            xp_extent: e,
            xp_mean: 0.0,
            lyapunov: -1.0,
            settled,
        };
        // The default preset before settling: a period-2 and a jump inside a period-1 regime.
        let pts = vec![
            mk(1.0, Motion::Periodic(1), 1e-7, true),
            mk(2.0, Motion::Periodic(2), 1e-7, false),
            mk(3.0, Motion::Periodic(1), 3e-6, false),
            mk(4.0, Motion::Periodic(1), 1e-7, true),
            mk(5.0, Motion::QuasiPeriodic, 5e-5, false),
            mk(6.0, Motion::QuasiPeriodic, 5e-5, true),
            mk(7.0, Motion::QuasiPeriodic, 5e-5, false),
        ];
        let (r, t) = regimes(&pts);
        assert_eq!(r.len(), 2, "{r:?}");
        assert_eq!((r[0].start_rad_s, r[0].end_rad_s), (1.0, 5.0));
        assert_eq!((r[0].speeds, r[0].unsettled), (5, 3));
        assert_eq!((r[0].xp_extent_min_m, r[0].xp_extent_max_m), (1e-7, 1e-7));
        assert_eq!((r[1].start_rad_s, r[1].end_rad_s), (6.0, 7.0));
        assert_eq!((r[1].speeds, r[1].unsettled), (2, 1));
        assert_eq!(t.len(), 1, "{t:?}");
        assert_eq!((t[0].below_rad_s, t[0].above_rad_s), (4.0, 6.0));
        assert!(
            t[0].kind.ends_with("; 1 unsettled speed between"),
            "{}",
            t[0].kind
        );
    }
}
