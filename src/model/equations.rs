//! The bearing–rotor equations of motion (paper eqs. 11–13, as restated in MODEL.md), written once
//! for any `Real` (f64, f32, or lanes of either) so that the CPU reference, the fast CPU path and
//! the arithmetic twin of the GPU kernel are the same code.
//!
//! State order everywhere: `[x_R, y_R, x_p, y_p, x_L, y_L, ẋ_R, ẏ_R, ẋ_p, ẏ_p, ẋ_L, ẏ_L]` (m, m/s).
//!
//! Phases are inputs, never derived from an accumulated time: the caller passes cos/sin of the
//! forcing phase ωt and of the cage phase ω_c t, reduced however its integrator reduces them.

use super::config::{Config, MAX_BALLS, ModelParams};
use super::real::{Lanes, Real, Scalar};

/// Number of state components.
pub const DIM: usize = 12;
/// Column names of the state, in state order, with SI units (CSV headers use these).
pub const STATE_COLUMNS: [&str; DIM] = [
    "x_R_m", "y_R_m", "x_p_m", "y_p_m", "x_L_m", "y_L_m", "vx_R_m_s", "vy_R_m_s", "vx_p_m_s",
    "vy_p_m_s", "vx_L_m_s", "vy_L_m_s",
];
/// The state index of a coordinate name (`x_p`, `vy_L`, … or the CSV column name `x_p_m`).
pub fn coord_index(name: &str) -> Option<usize> {
    let n = name.trim();
    STATE_COLUMNS
        .iter()
        .position(|c| *c == n || c.trim_end_matches("_m_s").trim_end_matches("_m") == n)
}

/// Index of x_p in the state.
pub const XP: usize = 2;
/// Index of y_p in the state.
pub const YP: usize = 3;

pub type State<T> = [T; DIM];

/// Model constants in the precision of the integrator. With `T = Lanes<…>` every lane may carry
/// its own values (per-instance clearance or eccentricity for parameter maps).
#[derive(Clone, Copy, Debug)]
pub struct Consts<T> {
    /// 1/m_R, 1/kg.
    pub inv_m_r: T,
    /// 1/m_L, 1/kg.
    pub inv_m_l: T,
    /// 1/m_p, 1/kg.
    pub inv_m_p: T,
    /// Shaft stiffness k, N/m.
    pub k: T,
    /// Disk damping c_p, N·s/m.
    pub c_p: T,
    /// Bearing damping c_b, N·s/m.
    pub c_b: T,
    /// Hertz stiffness k_b, N/m^1.5.
    pub k_b: T,
    /// Radial clearance γ, m.
    pub gamma: T,
    /// Gravity g, m/s².
    pub g: T,
    /// Unbalance acceleration amplitude e·ω², m/s² (depends on the instance's speed).
    pub a_unb: T,
}

impl<T: Scalar> Consts<T> {
    /// Constants for one instance with model values `p` at shaft speed `omega` (rad/s).
    pub fn new(p: &ModelParams, omega: f64) -> Self {
        let f = T::from_f64;
        Consts {
            inv_m_r: f(1.0 / p.m_r),
            inv_m_l: f(1.0 / p.m_l),
            inv_m_p: f(1.0 / p.m_p),
            k: f(p.k),
            c_p: f(p.c_p),
            c_b: f(p.c_b),
            k_b: f(p.k_b),
            gamma: f(p.gamma),
            g: f(p.g),
            a_unb: f(p.e * omega * omega),
        }
    }
}

impl<E: Scalar, const L: usize> Consts<Lanes<E, L>> {
    /// Every lane set to `c`.
    pub fn splat_from(c: &Consts<E>) -> Self {
        let s = Lanes::splat;
        Consts {
            inv_m_r: s(c.inv_m_r),
            inv_m_l: s(c.inv_m_l),
            inv_m_p: s(c.inv_m_p),
            k: s(c.k),
            c_p: s(c.c_p),
            c_b: s(c.c_b),
            k_b: s(c.k_b),
            gamma: s(c.gamma),
            g: s(c.g),
            a_unb: s(c.a_unb),
        }
    }

    /// Lane `l` set to `c`: every field, since any model value may vary between instances.
    pub fn set_lane(&mut self, l: usize, c: &Consts<E>) {
        let fields = [
            (&mut self.inv_m_r, c.inv_m_r),
            (&mut self.inv_m_l, c.inv_m_l),
            (&mut self.inv_m_p, c.inv_m_p),
            (&mut self.k, c.k),
            (&mut self.c_p, c.c_p),
            (&mut self.c_b, c.c_b),
            (&mut self.k_b, c.k_b),
            (&mut self.gamma, c.gamma),
            (&mut self.g, c.g),
            (&mut self.a_unb, c.a_unb),
        ];
        for (lane, v) in fields {
            lane.0[l] = v;
        }
    }
}

/// cos and sin of the balls' angular offsets 2π(i−1)/N_b within the cage.
#[derive(Clone, Debug)]
pub struct Balls<E> {
    pub n: usize,
    pub cos: [E; MAX_BALLS as usize],
    pub sin: [E; MAX_BALLS as usize],
}

impl<E: Scalar> Balls<E> {
    pub fn new(n_b: u32) -> Self {
        let mut cos = [E::zero(); MAX_BALLS as usize];
        let mut sin = [E::zero(); MAX_BALLS as usize];
        for i in 0..n_b as usize {
            let a = std::f64::consts::TAU * i as f64 / n_b as f64;
            cos[i] = E::from_f64(a.cos());
            sin[i] = E::from_f64(a.sin());
        }
        Balls {
            n: n_b as usize,
            cos,
            sin,
        }
    }
}

/// cos/sin of the two phases the right-hand side depends on.
#[derive(Clone, Copy, Debug)]
pub struct Phase<T> {
    /// cos ωt, sin ωt (unbalance forcing).
    pub fc: T,
    pub fs: T,
    /// cos ω_c t, sin ω_c t (cage; ball i sits at ω_c t + 2π(i−1)/N_b).
    pub cc: T,
    pub cs: T,
}

/// Direction (cos θ_i, sin θ_i) of ball `i`, θ_i = cage phase + 2π(i−1)/N_b, from the cage's
/// (cos, sin) by one rotation.
#[inline(always)]
pub fn ball_direction<T: Real>(balls: &Balls<T::Elem>, i: usize, cc: T, cs: T) -> (T, T) {
    let (cb, sb) = (T::splat(balls.cos[i]), T::splat(balls.sin[i]));
    (cc * cb - cs * sb, cs * cb + cc * sb)
}

/// Penetration [δ]₊ = max(x cos θ + y sin θ − γ, 0) of a ball in direction (ci, si) into a journal
/// at (x, y): the contact law's only nonlinearity (paper eq. 12).
#[inline(always)]
pub fn penetration<T: Real>(gamma: T, (x, y): (T, T), ci: T, si: T) -> T {
    (x * ci + y * si - gamma).pos()
}

/// The contact state of one bearing at one instant: the resultant force on its journal and how
/// its balls share it.
#[derive(Clone, Copy, Debug)]
pub struct Contact<T> {
    /// Resultant contact force on the journal (f_x, f_y), N.
    pub fx: T,
    pub fy: T,
    /// Largest single-ball load k_b [δ_i]₊^1.5, N.
    pub q_max: T,
    /// Balls with δ_i > 0.
    pub loaded: T,
}

/// Hertz contact of the bearings whose journals are at `xy` (paper eq. 12):
/// f = −Σ_i k_b [δ_i]₊^1.5 (cos θ_i, sin θ_i), with the largest ball load and the loaded balls.
/// The one CPU copy of the contact law, for every scalar and lane type (shaders/rk4.wgsl is the
/// only other copy, held to this one by the twin tests). Journals sit in the inner loop so each
/// ball's direction is computed once for all.
#[inline(always)]
pub fn contacts<T: Real, const J: usize>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    cc: T,
    cs: T,
    xy: [(T, T); J],
) -> [Contact<T>; J] {
    let zero = T::splat(<T::Elem as Scalar>::zero());
    let mut f = [Contact {
        fx: zero,
        fy: zero,
        q_max: zero,
        loaded: zero,
    }; J];
    for i in 0..balls.n {
        let (ci, si) = ball_direction(balls, i, cc, cs);
        for j in 0..J {
            let d = penetration(c.gamma, xy[j], ci, si);
            // Out of contact in every lane, the ball adds zeros (q = +0, and the force is never
            // −0), so skipping it changes no bit and saves its square root.
            if !d.any_positive() {
                continue;
            }
            let q = c.k_b * (d * d.sqrt());
            f[j].fx -= q * ci;
            f[j].fy -= q * si;
            f[j].q_max = f[j].q_max.max(q);
            f[j].loaded += d.indicator();
        }
    }
    f
}

/// The contact forces (f_x, f_y) of `contacts`, N: what the equations of motion need (the unused
/// load statistics are dead code there and compile away).
#[inline(always)]
pub fn bearing_forces<T: Real, const J: usize>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    cc: T,
    cs: T,
    xy: [(T, T); J],
) -> [(T, T); J] {
    contacts(c, balls, cc, cs, xy).map(|k| (k.fx, k.fy))
}

/// The journal positions of a state, right bearing (x_R, y_R) then left (x_L, y_L), m.
#[inline(always)]
pub fn journals<T: Copy>(s: &State<T>) -> [(T, T); 2] {
    [(s[0], s[1]), (s[4], s[5])]
}

/// ds/dt for the 12-state model (eq. 13).
#[inline(always)]
pub fn deriv<T: Real>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    ph: &Phase<T>,
    s: &State<T>,
) -> State<T> {
    deriv_with_forces(
        c,
        ph,
        s,
        bearing_forces(c, balls, ph.cc, ph.cs, journals(s)),
    )
}

/// `deriv` with the bearings' contact forces `[(f_xR, f_yR), (f_xL, f_yL)]` (N) of `s` already
/// evaluated: a caller that needs the full `contacts` of the same state (the load statistics)
/// evaluates them once.
#[inline(always)]
pub fn deriv_with_forces<T: Real>(
    c: &Consts<T>,
    ph: &Phase<T>,
    s: &State<T>,
    [(fxr, fyr), (fxl, fyl)]: [(T, T); 2],
) -> State<T> {
    let [xr, yr, xp, yp, xl, yl, vxr, vyr, vxp, vyp, vxl, vyl] = *s;
    let axr = (fxr - c.c_b * vxr - c.k * (xr - xp)) * c.inv_m_r;
    let ayr = (fyr - c.c_b * vyr - c.k * (yr - yp)) * c.inv_m_r - c.g;
    let axp = c.a_unb * ph.fc - (c.c_p * vxp + c.k * ((xp - xr) + (xp - xl))) * c.inv_m_p;
    let ayp = c.a_unb * ph.fs - (c.c_p * vyp + c.k * ((yp - yr) + (yp - yl))) * c.inv_m_p - c.g;
    let axl = (fxl - c.c_b * vxl - c.k * (xl - xp)) * c.inv_m_l;
    let ayl = (fyl - c.c_b * vyl - c.k * (yl - yp)) * c.inv_m_l - c.g;
    [vxr, vyr, vxp, vyp, vxl, vyl, axr, ayr, axp, ayp, axl, ayl]
}

/// The contact stiffness of each bearing whose journal is at `xy`: the 2×2 matrix
/// K = −∂f/∂(x, y) = (3/2) k_b Σ_i [δ_i]₊^½ (cos θ_i, sin θ_i)ᵀ(cos θ_i, sin θ_i), N/m, as
/// (K_xx, K_xy, K_yy). The analytic Jacobian of the Hertz law of `contacts` (continuous: the
/// stiffness of a ball rises from 0 at contact onset).
pub fn contact_stiffness<T: Real, const J: usize>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    cc: T,
    cs: T,
    xy: [(T, T); J],
) -> [Stiffness<T>; J] {
    let zero = T::splat(<T::Elem as Scalar>::zero());
    let mut k = [(zero, zero, zero); J];
    let three_halves = T::splat(<T::Elem as Scalar>::from_f64(1.5));
    for i in 0..balls.n {
        let (ci, si) = ball_direction(balls, i, cc, cs);
        for j in 0..J {
            let d = penetration(c.gamma, xy[j], ci, si);
            let w = three_halves * c.k_b * d.sqrt();
            k[j].0 += w * ci * ci;
            k[j].1 += w * ci * si;
            k[j].2 += w * si * si;
        }
    }
    k
}

/// A bearing's contact stiffness (K_xx, K_xy, K_yy), N/m.
pub type Stiffness<T> = (T, T, T);

/// The variational equations of `deriv`: J(s)·v, the rate of change of a perturbation `v` of
/// the state `s` (same units as the state: m, m/s), with the contact stiffness of `s`.
pub fn tangent<T: Real>(
    c: &Consts<T>,
    balls: &Balls<T::Elem>,
    ph: &Phase<T>,
    s: &State<T>,
    v: &State<T>,
) -> State<T> {
    tangent_with(c, contact_stiffness(c, balls, ph.cc, ph.cs, journals(s)), v)
}

/// J·v for the contact stiffness `[right, left]` of the state (`contact_stiffness`): the
/// variational equations are linear in v, and the stiffness is all they take from the state.
pub fn tangent_with<T: Real>(c: &Consts<T>, [kr, kl]: [Stiffness<T>; 2], v: &State<T>) -> State<T> {
    let [xr, yr, xp, yp, xl, yl, vxr, vyr, vxp, vyp, vxl, vyl] = *v;
    let axr = (-(kr.0 * xr + kr.1 * yr) - c.c_b * vxr - c.k * (xr - xp)) * c.inv_m_r;
    let ayr = (-(kr.1 * xr + kr.2 * yr) - c.c_b * vyr - c.k * (yr - yp)) * c.inv_m_r;
    let axp = -(c.c_p * vxp + c.k * ((xp - xr) + (xp - xl))) * c.inv_m_p;
    let ayp = -(c.c_p * vyp + c.k * ((yp - yr) + (yp - yl))) * c.inv_m_p;
    let axl = (-(kl.0 * xl + kl.1 * yl) - c.c_b * vxl - c.k * (xl - xp)) * c.inv_m_l;
    let ayl = (-(kl.1 * xl + kl.2 * yl) - c.c_b * vyl - c.k * (yl - yp)) * c.inv_m_l;
    [vxr, vyr, vxp, vyp, vxl, vyl, axr, ayr, axp, ayp, axl, ayl]
}

/// The trace of the variational equations' matrix, 1/s: only the dampers contribute (the
/// stiffness terms sit off the diagonal, position rows map to velocities), so it is the same at
/// every state, and the sum of all 12 Lyapunov exponents equals it exactly.
pub fn jacobian_trace(p: &ModelParams) -> f64 {
    -2.0 * (p.c_b / p.m_r + p.c_p / p.m_p + p.c_b / p.m_l)
}

/// Phase at an arbitrary time, for continuous-time (adaptive) integration within one revolution:
/// `tau` is the time since the revolution began (s), `cage0` the cage phase then (rad).
pub fn phase_at(omega: f64, cage_ratio: f64, cage0: f64, tau: f64) -> Phase<f64> {
    let (fs, fc) = (omega * tau).sin_cos();
    let (cs, cc) = (cage0 + cage_ratio * omega * tau).sin_cos();
    Phase { fc, fs, cc, cs }
}

/// Cage phase at the start of revolution `n` (rad, in [0, 2π) plus the instance offset), computed
/// from the integer revolution count so that it never depends on an accumulated time.
pub fn cage_phase_at_rev(cage_ratio: f64, n: u64) -> f64 {
    std::f64::consts::TAU * (cage_ratio * n as f64).rem_euclid(1.0)
}

/// Energy terms of a state (J), for the energy balance: kinetic, shaft strain, contact potential
/// Σ (2/5) k_b [δ]₊^2.5 over both bearings, and gravitational potential Σ m g y.
pub fn energies(
    cfg: &Config,
    gamma: f64,
    balls: &Balls<f64>,
    cc: f64,
    cs: f64,
    s: &State<f64>,
) -> [f64; 4] {
    let r = &cfg.rotor;
    let [xr, yr, xp, yp, xl, yl, vxr, vyr, vxp, vyp, vxl, vyl] = *s;
    let kin = 0.5
        * (r.m_r * (vxr * vxr + vyr * vyr)
            + r.m_p * (vxp * vxp + vyp * vyp)
            + r.m_l * (vxl * vxl + vyl * vyl));
    let sq = |a: f64| a * a;
    let shaft = 0.5 * r.k * (sq(xr - xp) + sq(yr - yp) + sq(xl - xp) + sq(yl - yp));
    let mut contact = 0.0;
    for i in 0..balls.n {
        let (ci, si) = ball_direction(balls, i, cc, cs);
        for xy in [(xr, yr), (xl, yl)] {
            let d = penetration(gamma, xy, ci, si);
            contact += 0.4 * cfg.bearing.k_b * d * d * d.sqrt();
        }
    }
    let grav = cfg.environment.g * (r.m_r * yr + r.m_p * yp + r.m_l * yl);
    [kin, shaft, contact, grav]
}

/// ∂V_contact/∂(cage phase) (N·m): the moving cage's work rate per unit cage speed. The contact
/// potential depends on time through the ball angles, so energy changes by this times ω_c.
pub fn contact_phase_derivative(
    k_b: f64,
    gamma: f64,
    balls: &Balls<f64>,
    cc: f64,
    cs: f64,
    s: &State<f64>,
) -> f64 {
    let mut p = 0.0;
    for i in 0..balls.n {
        let (ci, si) = ball_direction(balls, i, cc, cs);
        for (x, y) in [(s[0], s[1]), (s[4], s[5])] {
            let d = penetration(gamma, (x, y), ci, si);
            // dδ/dθ = −x sin θ + y cos θ
            p += k_b * d * d.sqrt() * (-x * si + y * ci);
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_is_the_derivative_of_deriv() {
        // Central differences of deriv along each unit perturbation, at a state with balls in
        // contact in both bearings: the analytic Jacobian agrees to the differences' own error.
        let p = Config::preset().params();
        let c = Consts::<f64>::new(&p, 2000.0);
        let balls = Balls::<f64>::new(p.n_b);
        let (cs, cc) = 0.3f64.sin_cos();
        let ph = Phase {
            fc: 0.8,
            fs: 0.6,
            cc,
            cs,
        };
        let s = sample_state();
        let [kr, kl] = contact_stiffness(&c, &balls, cc, cs, journals(&s));
        assert!(kr.0 > 0.0 && kl.0 > 0.0, "both bearings in contact");
        for dir in 0..DIM {
            let mut v = [0.0; DIM];
            v[dir] = 1.0;
            let jv = tangent(&c, &balls, &ph, &s, &v);
            let h = if dir < 6 { 1e-10 } else { 1e-6 };
            let (mut a, mut b) = (s, s);
            a[dir] += h;
            b[dir] -= h;
            let (fa, fb) = (deriv(&c, &balls, &ph, &a), deriv(&c, &balls, &ph, &b));
            for r in 0..DIM {
                let fd = (fa[r] - fb[r]) / (2.0 * h);
                let tol = 1e-6 * fd.abs().max(jv[r].abs()) + 1e-9;
                assert!(
                    (fd - jv[r]).abs() < tol.max(1e-3),
                    "∂f{r}/∂s{dir}: {fd} vs {}",
                    jv[r]
                );
            }
        }
        let trace: f64 = (0..DIM)
            .map(|d| {
                let mut v = [0.0; DIM];
                v[d] = 1.0;
                tangent(&c, &balls, &ph, &s, &v)[d]
            })
            .sum();
        assert!(
            (trace - jacobian_trace(&p)).abs() < 1e-9 * trace.abs(),
            "{trace}"
        );
    }

    fn sample_state() -> State<f64> {
        [
            6e-6, -7e-6, 2e-5, -3e-5, -4e-6, 5.5e-6, 0.01, -0.02, 0.03, 0.04, -0.01, 0.005,
        ]
    }

    #[test]
    fn deriv_matches_written_out_equations() {
        let cfg = Config::preset();
        let omega = 2000.0;
        let c = Consts::<f64>::new(&cfg.params(), omega);
        let balls = Balls::<f64>::new(cfg.bearing.n_b);
        let (t, ratio) = (1.234e-3, cfg.cage_ratio());
        let ph = Phase {
            fc: (omega * t).cos(),
            fs: (omega * t).sin(),
            cc: (ratio * omega * t).cos(),
            cs: (ratio * omega * t).sin(),
        };
        let s = sample_state();
        let d = deriv(&c, &balls, &ph, &s);
        // The paper's eq. 12 with θ_i computed directly from the angle.
        let force = |x: f64, y: f64| {
            let (mut fx, mut fy) = (0.0, 0.0);
            for i in 0..8 {
                let th = ratio * omega * t + std::f64::consts::TAU * i as f64 / 8.0;
                let dl: f64 = x * th.cos() + y * th.sin() - 5e-6;
                if dl > 0.0 {
                    fx -= 13.34e9 * dl.powf(1.5) * th.cos();
                    fy -= 13.34e9 * dl.powf(1.5) * th.sin();
                }
            }
            (fx, fy)
        };
        let (fxr, fyr) = force(s[0], s[1]);
        let (fxl, fyl) = force(s[4], s[5]);
        let (mr, mp, ml, k, cp, cb, g, e) = (4.0, 32.1, 4.0, 2.5e7, 2100.0, 1050.0, 9.8, 0.03e-3);
        let want = [
            (fxr - cb * s[6] - k * (s[0] - s[2])) / mr,
            (fyr - mr * g - cb * s[7] - k * (s[1] - s[3])) / mr,
            (mp * e * omega * omega * (omega * t).cos()
                - cp * s[8]
                - k * (s[2] - s[0])
                - k * (s[2] - s[4]))
                / mp,
            (mp * e * omega * omega * (omega * t).sin()
                - mp * g
                - cp * s[9]
                - k * (s[3] - s[1])
                - k * (s[3] - s[5]))
                / mp,
            (fxl - cb * s[10] - k * (s[4] - s[2])) / ml,
            (fyl - ml * g - cb * s[11] - k * (s[5] - s[3])) / ml,
        ];
        assert!(
            fxr.abs() > 1.0 && fxl.abs() > 1.0,
            "test state must load both bearings"
        );
        for i in 0..6 {
            assert_eq!(d[i], s[6 + i]);
            let rel = (d[6 + i] - want[i]).abs() / want[i].abs();
            assert!(
                rel < 1e-12,
                "component {i}: {} vs {} (rel {rel})",
                d[6 + i],
                want[i]
            );
        }
    }

    #[test]
    fn a_ball_out_of_contact_in_every_lane_is_skipped_without_changing_a_bit() {
        // Lane 0's right journal sits 20 μm out along +x (balls near +x loaded), the other
        // lanes' journals inside the clearance (no ball loaded): the balls towards −x are out of
        // contact in every lane and skipped; each lane must still equal its scalar evaluation,
        // and the unloaded lanes' forces be +0, not −0.
        let cfg = Config::preset();
        let c = Consts::<f64>::new(&cfg.params(), 2000.0);
        let cl = Consts::<Lanes<f64, 4>>::splat_from(&c);
        let balls = Balls::<f64>::new(cfg.bearing.n_b);
        let (cc, cs) = (0.9f64, 0.435_889_894_354_067_4f64);
        let xr = [2e-5, 1e-6, -2e-6, 0.0];
        let yr = [3e-6, 0.0, 1e-6, -3e-6];
        let xy = |l: usize| [(xr[l], yr[l]), (-xr[l], yr[l])];
        let lanes: [(Lanes<f64, 4>, Lanes<f64, 4>); 2] =
            [(Lanes(xr), Lanes(yr)), (Lanes(xr.map(|x| -x)), Lanes(yr))];
        let got = contacts(&cl, &balls, Lanes([cc; 4]), Lanes([cs; 4]), lanes);
        for l in 0..4 {
            let want = contacts(&c, &balls, cc, cs, xy(l));
            for j in 0..2 {
                let (g, w) = (got[j], want[j]);
                for (a, b) in [
                    (g.fx, w.fx),
                    (g.fy, w.fy),
                    (g.q_max, w.q_max),
                    (g.loaded, w.loaded),
                ] {
                    assert_eq!(a.0[l].to_bits(), b.to_bits(), "lane {l} journal {j}");
                }
            }
        }
        assert!(got[0].loaded.0[0] > 0.0, "lane 0 is in contact");
        for l in 1..4 {
            assert_eq!(
                got[0].fx.0[l].to_bits(),
                0,
                "an unloaded lane's force is +0"
            );
            assert_eq!(got[0].loaded.0[l], 0.0);
        }
    }

    #[test]
    fn lanes_evaluate_each_instance_exactly_like_scalar() {
        let cfg = Config::preset();
        let balls64 = Balls::<f64>::new(8);
        let mut lanes_s = [Lanes::<f64, 4>([0.0; 4]); DIM];
        let omegas = [1700.0, 1900.0, 2100.0, 2500.0];
        let mut cl = Consts::<Lanes<f64, 4>>::splat_from(&Consts::<f64>::new(
            &ModelParams {
                e: 0.0,
                ..cfg.params()
            },
            0.0,
        ));
        for l in 0..4 {
            let s = sample_state();
            for i in 0..DIM {
                lanes_s[i].0[l] = s[i] * (1.0 + 0.1 * l as f64);
            }
            cl.a_unb.0[l] = cfg.rotor.e * omegas[l] * omegas[l];
        }
        let ph = Phase {
            fc: Lanes([0.3; 4]),
            fs: Lanes([0.953_939_201_416_945_6; 4]),
            cc: Lanes([0.8; 4]),
            cs: Lanes([-0.6; 4]),
        };
        let dl = deriv(&cl, &balls64, &ph, &lanes_s);
        for l in 0..4 {
            let c = Consts::<f64>::new(&cfg.params(), omegas[l]);
            let s: State<f64> = std::array::from_fn(|i| lanes_s[i].0[l]);
            let p1 = Phase {
                fc: 0.3,
                fs: 0.953_939_201_416_945_6,
                cc: 0.8,
                cs: -0.6,
            };
            let d = deriv(&c, &balls64, &p1, &s);
            for i in 0..DIM {
                assert_eq!(d[i].to_bits(), dl[i].0[l].to_bits(), "lane {l} comp {i}");
            }
        }
    }

    #[test]
    fn contact_force_is_minus_gradient_of_contact_potential() {
        let cfg = Config::preset();
        let balls = Balls::<f64>::new(8);
        let c = Consts::<f64>::new(
            &ModelParams {
                e: 0.0,
                ..cfg.params()
            },
            2000.0,
        );
        let s = sample_state();
        let (cc, cs) = (0.8, -0.6);
        let [(fx, _)] = bearing_forces(&c, &balls, cc, cs, [(s[0], s[1])]);
        let h = 1e-12;
        let mut sp = s;
        sp[0] += h;
        let mut sm = s;
        sm[0] -= h;
        let dv = (energies(&cfg, 5e-6, &balls, cc, cs, &sp)[2]
            - energies(&cfg, 5e-6, &balls, cc, cs, &sm)[2])
            / (2.0 * h);
        assert!((dv + fx).abs() < 1e-6 * fx.abs(), "{dv} vs {fx}");
    }
}
