//! Our DOP853 is every other path's yardstick; this holds it against an independent, published
//! implementation (the `ode_solvers` crate's Dop853, a port of Hairer's dop853.f) on the same
//! problems at the same tolerances: the damped forced oscillator with its closed-form solution,
//! and the bearing–rotor model itself, revolution by revolution exactly as the reference driver
//! integrates it.
//!
//! ode_solvers 0.6.2 has the nodes c_12 = c_13 = 0 in its DOP853 tableau instead of 1 (reported
//! upstream as srenevey/ode-solvers PR #42), which corrupts every non-autonomous problem. Both
//! problems here are non-autonomous, so they are handed to it in autonomous form: time is an
//! extra state component with dt/dτ = 1, which no stage node touches. Fed the time directly it
//! misses the oscillator by 4.7e-4 at tolerance 1e-6 and aborts on the rotor.

use gpusweep::integrate::dop853::{Dop853, StepStats};
use gpusweep::integrate::ensemble::{Instance, Schedule};
use gpusweep::integrate::reference::{Tolerances, integrate_instance};
use gpusweep::model::config::Config;
use gpusweep::model::equations::{self as eq, Balls, Consts, DIM, State, XP};
use ode_solvers::{SVector, System};
use std::f64::consts::TAU;
use std::sync::atomic::AtomicU64;

/// The rotor state with the local time τ appended (the autonomous form, see above).
type V = SVector<f64, { DIM + 1 }>;

/// ode_solvers' DOP853 from `x0` to `x1` with Hairer's dop853.f defaults (safety 0.9, β 0,
/// step factors 0.333 … 6, automatic first step) and sparse output (the end state). Its stiffness
/// test is switched off: in ode_solvers a positive test aborts the run (Hairer's code only warns),
/// and it fires on the plainly non-stiff oscillator below.
fn their_dop853<const D: usize, F: System<f64, SVector<f64, D>>>(
    f: F,
    x0: f64,
    x1: f64,
    y: SVector<f64, D>,
    rtol: f64,
    atol: f64,
) -> SVector<f64, D> {
    let mut s = ode_solvers::Dop853::from_param(
        f,
        x0,
        x1,
        x1 - x0,
        y,
        rtol,
        atol,
        0.9,
        0.0,
        0.333,
        6.0,
        x1 - x0,
        0.0,
        100_000,
        u32::MAX,
        ode_solvers::OutputType::Sparse,
    );
    s.integrate().expect("ode_solvers' DOP853 integrates");
    *s.y_out().last().expect("end state")
}

/// The rotor over one revolution in local time τ, the cage at `cage0` when τ = 0.
struct Rotor {
    c: Consts<f64>,
    balls: Balls<f64>,
    omega: f64,
    ratio: f64,
    cage0: f64,
}

impl System<f64, V> for Rotor {
    fn system(&self, _: f64, y: &V, dy: &mut V) {
        let s: State<f64> = std::array::from_fn(|i| y[i]);
        let d = eq::deriv(
            &self.c,
            &self.balls,
            &eq::phase_at(self.omega, self.ratio, self.cage0, y[DIM]),
            &s,
        );
        dy.fixed_rows_mut::<DIM>(0).copy_from_slice(&d);
        dy[DIM] = 1.0;
    }
}

/// Stroboscopic states at revolutions 0 … revs−1 from rest, integrated by ode_solvers' DOP853 one
/// revolution at a time (each call lands exactly on the revolution's end).
fn independent(cfg: &Config, omega: f64, revs: u64, rtol: f64, atol: f64) -> Vec<State<f64>> {
    let ratio = cfg.cage_ratio();
    let mut y = V::zeros();
    let mut out = Vec::new();
    for rev in 0..revs {
        out.push(std::array::from_fn(|i| y[i]));
        let sys = Rotor {
            c: Consts::new(&cfg.params(), omega),
            balls: Balls::new(cfg.bearing.n_b),
            omega,
            ratio,
            cage0: eq::cage_phase_at_rev(ratio, rev),
        };
        y[DIM] = 0.0;
        y = their_dop853(sys, 0.0, TAU / omega, y, rtol, atol);
    }
    out
}

fn ours(cfg: &Config, omega: f64, revs: u32, tol: Tolerances) -> Vec<State<f64>> {
    let inst = Instance::new(cfg, omega, 0, [0.0; DIM]);
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 0,
        record_revs: revs,
    };
    let r = integrate_instance(&inst, sched, tol, &AtomicU64::new(0));
    assert!(r.status.is_ok());
    r.samples
}

fn max_xp_diff(a: &[State<f64>], b: &[State<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[XP] - q[XP]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn both_dop853s_solve_the_oscillator_to_their_tolerance() {
    // x'' + 0.2x' + x = cos 1.3t, x(0) = 1, x'(0) = 0, t = 20 (exact solution in closed form).
    struct Osc;
    impl System<f64, SVector<f64, 3>> for Osc {
        fn system(&self, _: f64, y: &SVector<f64, 3>, dy: &mut SVector<f64, 3>) {
            dy[0] = y[1];
            dy[1] = (1.3 * y[2]).cos() - 0.2 * y[1] - y[0];
            dy[2] = 1.0;
        }
    }
    let exact = {
        let (z, om, t) = (0.1f64, 1.3f64, 20.0f64);
        let den = (1.0 - om * om).powi(2) + (2.0 * z * om).powi(2);
        let (a, b) = ((1.0 - om * om) / den, 2.0 * z * om / den);
        let wd = (1.0 - z * z).sqrt();
        let (c, e) = (1.0 - a, (z * (1.0 - a) - b * om) / wd);
        (-z * t).exp() * (c * (wd * t).cos() + e * (wd * t).sin())
            + a * (om * t).cos()
            + b * (om * t).sin()
    };
    for tol in [1e-6, 1e-9, 1e-12] {
        let theirs = their_dop853(
            Osc,
            0.0,
            20.0,
            SVector::<f64, 3>::new(1.0, 0.0, 0.0),
            tol,
            tol,
        )[0];
        let d = Dop853 {
            rtol: tol,
            atol: tol,
            max_steps: 100_000,
        };
        let f = |t: f64, y: &[f64; 2]| [y[1], (1.3 * t).cos() - 0.2 * y[1] - y[0]];
        let (mine, _) = d
            .integrate(
                f,
                0.0,
                [1.0, 0.0],
                20.0,
                0.0,
                &mut StepStats::default(),
                None,
            )
            .unwrap();
        let (e_mine, e_theirs) = ((mine[0] - exact).abs(), (theirs - exact).abs());
        println!(
            "oscillator tol {tol:e}: error ours {e_mine:.2e}, ode_solvers {e_theirs:.2e}, \
                difference {:.2e}",
            (mine[0] - theirs).abs()
        );
        assert!(
            e_mine < 100.0 * tol && e_theirs < 100.0 * tol,
            "tol {tol}: ours {e_mine}, theirs {e_theirs}"
        );
        assert!(
            (mine[0] - theirs).abs() < tol,
            "tol {tol}: the two differ by {}",
            (mine[0] - theirs).abs()
        );
    }
}

#[test]
fn our_reference_matches_an_independent_dop853_on_the_rotor() {
    // 2060 and 2200 rad/s, 150 revolutions from rest (the transient, where the contacts switch
    // on and off and the step controllers work hardest).
    let cfg = Config::preset();
    let mut diffs = Vec::new();
    for omega in [2060.0, 2200.0] {
        for rtol in [1e-8, 1e-11] {
            let tol = Tolerances {
                rtol,
                atol: 1e-16,
                max_steps_per_rev: 200_000,
            };
            let a = ours(&cfg, omega, 150, tol);
            let b = independent(&cfg, omega, 150, rtol, 1e-16);
            let d = max_xp_diff(&a, &b);
            let amp = a.iter().map(|s| s[XP].abs()).fold(0.0, f64::max);
            println!(
                "{omega} rad/s rtol {rtol:e}: max |Δx_p| over 150 revolutions {:.3e} nm (|x_p| up \
                    to {:.2} μm)",
                d * 1e9,
                amp * 1e6
            );
            diffs.push((omega, rtol, d));
        }
    }
    for &(omega, rtol, d) in &diffs {
        // The two are different step sequences through the same method: they agree to about the
        // tolerance times the amplitude (tens of μm), far below RK4's 0.03-0.05 nm error.
        // Measured: 2.7e-4 and 4.9e-4 nm at rtol 1e-11, 0.023 and 0.014 nm at rtol 1e-8.
        let bound = if rtol < 1e-10 { 1e-3 } else { 0.1 };
        assert!(d * 1e9 < bound, "{omega} rad/s rtol {rtol}: {d:e} m");
    }
    // Tightening the tolerance brings the two together: both converge to the same solution.
    for omega in [2060.0, 2200.0] {
        let at = |r: f64| diffs.iter().find(|d| d.0 == omega && d.1 == r).unwrap().2;
        assert!(
            at(1e-11) < at(1e-8) / 10.0,
            "{omega}: {} vs {}",
            at(1e-11),
            at(1e-8)
        );
    }
}
