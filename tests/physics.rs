//! Physical and numerical properties of the model and its integrators: static balance, energy
//! bookkeeping, RK4 against the adaptive reference, and RK4's observed order on this model.

use gpusweep::integrate::dop853::{Dop853, StepStats};
use gpusweep::integrate::ensemble::{Instance, InstanceResult, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::integrate::reference::{self, Tolerances};
use gpusweep::model::config::{Config, ModelParams};
use gpusweep::model::equations::{self as model, Balls, Consts, DIM, XP};
use nalgebra::{SMatrix, SVector};
use std::f64::consts::TAU;
use std::sync::atomic::AtomicU64;

fn instance(cfg: &Config, omega: f64) -> Instance {
    Instance::new(cfg, omega, 0, [0.0; DIM])
}

const REF: Tolerances = Tolerances {
    rtol: 1e-11,
    atol: 1e-16,
    max_steps_per_rev: 200_000,
};

/// Static equilibrium at a fixed cage angle by Newton's method on the six displacements.
fn static_equilibrium(cfg: &Config, balls: &Balls<f64>) -> [f64; DIM] {
    let c = Consts::<f64>::new(
        &ModelParams {
            e: 0.0,
            ..cfg.params()
        },
        0.0,
    );
    let ph = model::Phase {
        fc: 1.0,
        fs: 0.0,
        cc: 1.0,
        cs: 0.0,
    };
    let acc = |x: &SVector<f64, 6>| {
        let mut s = [0.0; DIM];
        s[..6].copy_from_slice(x.as_slice());
        SVector::<f64, 6>::from_column_slice(&model::deriv(&c, balls, &ph, &s)[6..])
    };
    // Start below the clearance so both bearings carry load.
    let mut x = SVector::<f64, 6>::from_column_slice(&[0.0, -1e-5, 0.0, -2e-5, 0.0, -1e-5]);
    for _ in 0..50 {
        let r = acc(&x);
        let mut jac = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..6 {
            let mut xp = x;
            let h = 1e-12;
            xp[j] += h;
            jac.set_column(j, &((acc(&xp) - r) / h));
        }
        x -= jac.lu().solve(&r).expect("nonsingular Jacobian");
    }
    let mut s = [0.0; DIM];
    s[..6].copy_from_slice(x.as_slice());
    s
}

#[test]
fn static_balance_each_bearing_carries_its_share_of_the_weight() {
    // e = 0: only gravity loads the rotor. The cage still turns, so the bearing stiffness pulses
    // at the ball-pass frequency; averaged over whole ball-pass periods of the steady state, each
    // bearing's contact force must carry its journal plus half the disk.
    let cfg = Config::from_overrides("test", "[rotor]\ne = 0.0").unwrap();
    let balls = Balls::<f64>::new(cfg.bearing.n_b);
    let omega = 2000.0;
    let c = Consts::<f64>::new(
        &ModelParams {
            e: 0.0,
            ..cfg.params()
        },
        omega,
    );
    let ratio = cfg.cage_ratio();
    let mut y0 = [0.0; DIM + 3];
    y0[..DIM].copy_from_slice(&static_equilibrium(&cfg, &balls));
    // Augmented with ∫f_yR dt, ∫f_yL dt, ∫f_xR dt.
    let f = |t: f64, y: &[f64; DIM + 3]| {
        let ph = model::phase_at(omega, ratio, 0.0, t);
        let s: [f64; DIM] = y[..DIM].try_into().unwrap();
        let d = model::deriv(&c, &balls, &ph, &s);
        let [(fxr, fyr), (_, fyl)] =
            model::bearing_forces(&c, &balls, ph.cc, ph.cs, [(s[0], s[1]), (s[4], s[5])]);
        let mut out = [0.0; DIM + 3];
        out[..DIM].copy_from_slice(&d);
        out[DIM] = fyr;
        out[DIM + 1] = fyl;
        out[DIM + 2] = fxr;
        out
    };
    let dop = Dop853 {
        rtol: 1e-12,
        atol: 1e-18,
        max_steps: 10_000_000,
    };
    let mut st = StepStats::default();
    let t_vc = TAU / (cfg.bearing.n_b as f64 * ratio * omega);
    let t0 = 1000.0 * t_vc; // ~2.4 s: the transient from the static state is long gone
    let (y1, h) = dop.integrate(f, 0.0, y0, t0, 0.0, &mut st, None).unwrap();
    let mut y1 = y1;
    y1[DIM..].fill(0.0);
    let window = 50.0 * t_vc;
    let (y2, _) = dop
        .integrate(f, t0, y1, t0 + window, h, &mut st, None)
        .unwrap();
    let r = &cfg.rotor;
    let share = (r.m_r + 0.5 * r.m_p) * cfg.environment.g;
    let (fyr, fyl, fxr) = (y2[DIM] / window, y2[DIM + 1] / window, y2[DIM + 2] / window);
    let rel_r = (fyr - share).abs() / share;
    let rel_l = (fyl - (r.m_l + 0.5 * r.m_p) * cfg.environment.g).abs() / share;
    println!(
        "mean f_yR {fyr:.9} N, f_yL {fyl:.9} N, f_xR {fxr:.3e} N, share {share:.9} N: rel \
            {rel_r:.2e}, {rel_l:.2e}"
    );
    assert!(rel_r < 1e-6 && rel_l < 1e-6, "rel {rel_r:e} {rel_l:e}");
    assert!(fxr.abs() < 1e-6 * share);
}

#[test]
fn energy_balance_closes() {
    // E = kinetic + shaft + contact + gravitational potential. The contact potential depends on
    // time through the turning cage, so dE/dt = P_unbalance − P_damping + ω_c ∂V_c/∂θ.
    let cfg = Config::preset();
    let balls = Balls::<f64>::new(cfg.bearing.n_b);
    let omega = 2060.0;
    let c = Consts::<f64>::new(&cfg.params(), omega);
    let ratio = cfg.cage_ratio();
    let r = cfg.rotor.clone();
    let f = |t: f64, y: &[f64; DIM + 3]| {
        let ph = model::phase_at(omega, ratio, 0.0, t);
        let s: [f64; DIM] = y[..DIM].try_into().unwrap();
        let d = model::deriv(&c, &balls, &ph, &s);
        let mut out = [0.0; DIM + 3];
        out[..DIM].copy_from_slice(&d);
        let v = &s[6..];
        out[DIM] = r.m_p * r.e * omega * omega * (ph.fc * v[2] + ph.fs * v[3]);
        out[DIM + 1] = r.c_b * (v[0] * v[0] + v[1] * v[1] + v[4] * v[4] + v[5] * v[5])
            + r.c_p * (v[2] * v[2] + v[3] * v[3]);
        out[DIM + 2] = ratio
            * omega
            * model::contact_phase_derivative(
                cfg.bearing.k_b,
                cfg.bearing.gamma,
                &balls,
                ph.cc,
                ph.cs,
                &s,
            );
        out
    };
    let energy = |t: f64, y: &[f64; DIM + 3]| {
        let ph = model::phase_at(omega, ratio, 0.0, t);
        let s: [f64; DIM] = y[..DIM].try_into().unwrap();
        model::energies(&cfg, cfg.bearing.gamma, &balls, ph.cc, ph.cs, &s)
            .iter()
            .sum::<f64>()
    };
    let dop = Dop853 {
        rtol: 1e-11,
        atol: 1e-18,
        max_steps: 10_000_000,
    };
    let mut st = StepStats::default();
    let y0 = [0.0; DIM + 3];
    let t1 = 60.0 * TAU / omega; // run-up from rest: energy changes a lot
    let (y1, _) = dop.integrate(f, 0.0, y0, t1, 0.0, &mut st, None).unwrap();
    let de = energy(t1, &y1) - energy(0.0, &y0);
    let (w_unb, diss, w_cage) = (y1[DIM], y1[DIM + 1], y1[DIM + 2]);
    let residual = de - (w_unb - diss + w_cage);
    let scale = w_unb.abs().max(diss).max(de.abs());
    println!(
        "ΔE {de:.6e} J, W_unb {w_unb:.6e} J, D {diss:.6e} J, W_cage {w_cage:.3e} J, residual \
            {residual:.3e} J ({:.2e} rel)",
        residual / scale
    );
    assert!(w_unb > 0.0 && diss > 0.0);
    assert!(
        w_cage.abs() > 1e-9 * scale,
        "the cage term must be exercised"
    );
    assert!(
        residual.abs() < 1e-8 * scale,
        "residual {residual:e} of {scale:e}"
    );
}

fn max_xp_diff(a: &InstanceResult, b: &InstanceResult) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| (x[XP] - y[XP]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_agrees_with_adaptive_reference_at_2060_and_2200() {
    let cfg = Config::preset();
    let p = AtomicU64::new(0);
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 100,
    };
    for omega in [2060.0, 2200.0] {
        let inst = instance(&cfg, omega);
        let reference = reference::integrate_instance(&inst, sched, REF, &p);
        assert!(reference.status.is_ok());
        let r64 = &fixed::run::<f64>(std::slice::from_ref(&inst), sched, &p)[0];
        let r32 = &fixed::run::<f32>(std::slice::from_ref(&inst), sched, &p)[0];
        let (d64, d32) = (max_xp_diff(r64, &reference), max_xp_diff(r32, &reference));
        println!(
            "ω = {omega} rad/s: max |Δx_p| over n = 0..99: RK4 f64 {:.3} nm, RK4 f32 {:.3} nm",
            d64 * 1e9,
            d32 * 1e9
        );
        assert!(d64 < 1e-9, "f64 {d64:e} m");
        assert!(d32 < 2e-9, "f32 {d32:e} m");
    }
}

#[test]
fn rk4_observed_order_on_the_model() {
    // The contact law's unbounded second derivative at contact onset costs RK4 its formal order
    // (MODEL.md saw ~2.5). Measure it against the tight reference and keep 256 steps/rev < 1 nm.
    let cfg = Config::preset();
    let p = AtomicU64::new(0);
    let sched = Schedule {
        steps_per_rev: 0,
        transient_revs: 300,
        record_revs: 50,
    };
    let inst = instance(&cfg, 2200.0);
    let reference =
        reference::integrate_instance(&inst, sched, Tolerances { rtol: 1e-12, ..REF }, &p);
    let errs: Vec<(u32, f64)> = [64u32, 128, 256, 512]
        .iter()
        .map(|&n| {
            (
                n,
                max_xp_diff(
                    &fixed::run::<f64>(
                        std::slice::from_ref(&inst),
                        Schedule {
                            steps_per_rev: n,
                            ..sched
                        },
                        &p,
                    )[0],
                    &reference,
                ),
            )
        })
        .collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0].1 / w[1].1).log2()).collect();
    let mean = orders.iter().sum::<f64>() / orders.len() as f64;
    println!("errors (steps/rev, m): {errs:?}; observed orders {orders:?}; mean {mean:.2}");
    // Every halving must gain at least two orders' worth (a factor 4): RK4 keeps its formal
    // order away from contact onsets (rk4_has_order_four_on_the_contact_free_rotor) and loses
    // at most that much at the onsets; a first-order slip anywhere would fail this.
    assert!(
        orders.iter().all(|&o| o > 2.0),
        "observed orders {orders:?}"
    );
    assert!(
        mean < 4.2,
        "mean observed order {mean}: above RK4's formal order"
    );
    assert!(errs[2].1 < 1e-9);
}

/// The periodic response of the rotor without bearing contacts (clearance far beyond any
/// displacement) and without gravity: a linear system M s'' + C s' + K s = F e^{iωt} per
/// direction, whose steady state solves (K − ω²M + iωC) X = F. Returns the state at every
/// whole revolution (forcing phase 0).
fn contact_free_steady_state(p: &ModelParams, omega: f64) -> [f64; DIM] {
    let (m, c, k) = ([p.m_r, p.m_p, p.m_l], [p.c_b, p.c_p, p.c_b], p.k);
    let stiff = [[k, -k, 0.0], [-k, 2.0 * k, -k], [0.0, -k, k]];
    // [A −B; B A] [Re X; Im X] = [F; 0] with A = K − ω²M, B = ωC.
    let mut a = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let aij = stiff[i][j] - if i == j { omega * omega * m[i] } else { 0.0 };
            a[(i, j)] = aij;
            a[(i + 3, j + 3)] = aij;
        }
        a[(i, i + 3)] = -omega * c[i];
        a[(i + 3, i)] = omega * c[i];
    }
    let mut f = SVector::<f64, 6>::zeros();
    f[1] = p.m_p * p.e * omega * omega;
    let x = a.lu().solve(&f).expect("the damped system is regular");
    let mut s = [0.0; DIM];
    for (body, slot) in [0usize, 1, 2].iter().zip([0usize, 2, 4]) {
        let (re, im) = (x[*body], x[*body + 3]);
        // x = Re(X e^{iωt}); y = Re(−iX e^{iωt}) for the sin ωt forcing.
        s[slot] = re;
        s[slot + 1] = im;
        s[slot + 6] = -omega * im;
        s[slot + 7] = omega * re;
    }
    s
}

#[test]
fn rk4_has_order_four_on_the_contact_free_rotor() {
    // Started on the exact periodic orbit, every stroboscopic sample of the exact solution is
    // the start state again, so the distance of each RK4 sample from it is RK4's own error.
    let cfg = Config::preset();
    let omega = 2200.0;
    let mut inst = instance(&cfg, omega);
    inst.params.gamma = 1.0;
    inst.params.g = 0.0;
    let exact = contact_free_steady_state(&inst.params, omega);
    inst.state0 = exact;
    let err = |n: u32| {
        let sched = Schedule {
            steps_per_rev: n,
            transient_revs: 20,
            record_revs: 20,
        };
        let r = fixed::run_scalar::<f64>(&inst, sched);
        assert!(r.status.is_ok());
        r.samples
            .iter()
            .flat_map(|s| (0..6).map(move |i| (s[i] - exact[i]).abs()))
            .fold(0.0, f64::max)
    };
    let errs: Vec<f64> = [32u32, 64, 128, 256].iter().map(|&n| err(n)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    let amplitude = exact[..6].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    println!(
        "contact-free rotor at {omega} rad/s (amplitude {amplitude:.3e} m): errors {errs:?} m; \
            orders {orders:?}"
    );
    assert!(
        amplitude > 1e-6,
        "the forced response must be resolved: {amplitude:e} m"
    );
    for o in &orders {
        assert!(
            (3.9..4.15).contains(o),
            "observed orders {orders:?}, RK4 has order 4"
        );
    }
}

#[test]
fn simd_ensemble_equals_scalar_path_bitwise() {
    let cfg = Config::preset();
    let p = AtomicU64::new(0);
    let sched = Schedule {
        steps_per_rev: 64,
        transient_revs: 20,
        record_revs: 5,
    };
    // Every other instance with a 20 μm clearance: lanes of one block carry different constants,
    // and their bearings lose contact part of the time (the load counters see both cases).
    let insts: Vec<Instance> = (0..19)
        .map(|i| {
            let mut inst = instance(&cfg, 1700.0 + 40.0 * i as f64);
            if i % 2 == 1 {
                inst.params.gamma = 20e-6;
            }
            inst
        })
        .collect();
    let ens64 = fixed::run::<f64>(&insts, sched, &p);
    let ens32 = fixed::run::<f32>(&insts, sched, &p);
    for (i, inst) in insts.iter().enumerate() {
        assert_eq!(
            ens64[i],
            fixed::run_scalar::<f64>(inst, sched),
            "f64 instance {i}"
        );
        assert_eq!(
            ens32[i],
            fixed::run_scalar::<f32>(inst, sched),
            "f32 instance {i}"
        );
    }
    let loss = |i: usize| ens64[i].loads.unwrap().bearings[0].contact_loss;
    assert!(
        loss(1) > 0.0 && loss(0) < loss(1),
        "γ = 20 μm must lose contact more: {} {}",
        loss(0),
        loss(1)
    );
}

#[test]
fn dense_window_passes_through_the_stroboscopic_samples() {
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 64,
        transient_revs: 5,
        record_revs: 4,
    };
    let inst = instance(&cfg, 2100.0);
    let strobe = fixed::run_scalar::<f64>(&inst, sched);
    let dense = fixed::dense(&inst, strobe.samples[0], 5, 3, 64);
    assert_eq!(dense.len(), 3 * 64 + 1);
    for n in 0..4 {
        assert_eq!(dense[n * 64], strobe.samples[n], "revolution {n}");
    }
}

/// The weight (N) of the whole rotor.
fn weight(cfg: &Config) -> f64 {
    let r = &cfg.rotor;
    (r.m_r + r.m_p + r.m_l) * cfg.environment.g
}

/// What the bearings' mean vertical force over the record window of `r` must be (N): integrating
/// the vertical equations of all three masses over the window T, the shaft springs cancel and the
/// unbalance averages out over whole revolutions, leaving
/// mean(f_yR + f_yL) = W + [Σ m Δv_y + c_b Δ(y_R + y_L) + c_p Δy_p] / T.
fn vertical_balance(cfg: &Config, r: &InstanceResult, window_s: f64) -> f64 {
    let (s0, s1) = (r.samples[0], *r.samples.last().unwrap());
    let d = |i: usize| s1[i] - s0[i];
    let ro = &cfg.rotor;
    let momentum = ro.m_r * d(7) + ro.m_p * d(9) + ro.m_l * d(11);
    weight(cfg) + (momentum + ro.c_b * (d(1) + d(5)) + ro.c_p * d(3)) / window_s
}

#[test]
fn bearing_loads_agree_between_rk4_and_dop853_and_balance_the_weight() {
    // The balance law of `vertical_balance`, and the same law horizontally without the weight;
    // the mean over equally spaced step ends stands for the time mean. The preset at 2060 rad/s
    // keeps every bearing loaded; γ = 20 μm at 2060 rad/s loses contact a fifth of the time (both
    // cases follow the reference within 2 nm, so the instants see the same motion).
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 101,
    };
    let wide = Config::from_overrides("test", "[bearing]\ngamma = 20e-6").unwrap();
    for (cfg, omega) in [(Config::preset(), 2060.0), (wide, 2060.0)] {
        let inst = instance(&cfg, omega);
        let window = 100.0 * TAU / omega;
        let rk4 =
            fixed::run::<f64>(std::slice::from_ref(&inst), sched, &AtomicU64::new(0)).remove(0);
        let dop = reference::integrate_instance(&inst, sched, REF, &AtomicU64::new(0));
        let (a, b) = (
            rk4.loads.expect("rk4 loads"),
            dop.loads.expect("dop853 loads"),
        );
        assert_eq!((a.instants, b.instants), (100 * 256, 100 * 256));
        for (path, l, r) in [("rk4", &a, &rk4), ("dop853", &b, &dop)] {
            let fy = l.bearings[0].mean_force_n.1 + l.bearings[1].mean_force_n.1;
            let want = vertical_balance(&cfg, r, window);
            let rel = (fy - want) / weight(&cfg);
            println!(
                "γ {} μm, ω {omega}: {path} mean f_y {fy:.6} N, balance {want:.6} N (weight {:.3} \
                    N): off by {rel:.2e} of the weight",
                cfg.bearing.gamma * 1e6,
                weight(&cfg)
            );
            assert!(rel.abs() < 5e-5, "{path}: f_y {fy}, want {want}");
        }
        for k in 0..2 {
            let (p, q) = (&a.bearings[k], &b.bearings[k]);
            let d_peak = (p.peak_force_n - q.peak_force_n).abs() / q.peak_force_n;
            let d_ball = (p.peak_ball_n - q.peak_ball_n).abs() / q.peak_ball_n;
            let (d_n, d_loss) = (
                (p.mean_loaded - q.mean_loaded).abs(),
                (p.contact_loss - q.contact_loss).abs(),
            );
            println!(
                "  bearing {k}: peak {:.3} N (rel diff {d_peak:.1e}), ball {:.3} N ({d_ball:.1e}), \
                    loaded {:.5} ({d_n:.1e}), loss {:.5} ({d_loss:.1e})",
                q.peak_force_n, q.peak_ball_n, q.mean_loaded, q.contact_loss
            );
            assert!(d_peak < 1e-4 && d_ball < 1e-4 && d_n < 1e-3 && d_loss < 1e-3);
        }
    }
}

#[test]
fn journals_that_never_touch_report_total_contact_loss() {
    // Without gravity and unbalance a centred rotor at rest stays there: no ball is ever loaded.
    let cfg = Config::from_overrides("test", "[rotor]\ne = 0.0\n[environment]\ng = 0.0").unwrap();
    let sched = Schedule {
        steps_per_rev: 64,
        transient_revs: 2,
        record_revs: 5,
    };
    let inst = instance(&cfg, 2000.0);
    let p = AtomicU64::new(0);
    let one = std::slice::from_ref(&inst);
    for r in [
        fixed::run::<f64>(one, sched, &p).remove(0),
        fixed::run::<f32>(one, sched, &p).remove(0),
        reference::integrate_instance(&inst, sched, REF, &p),
    ] {
        let l = r.loads.expect("loads");
        assert_eq!(l.instants, 4 * 64);
        for b in l.bearings {
            assert_eq!(
                (b.peak_force_n, b.peak_ball_n, b.mean_loaded, b.contact_loss),
                (0.0, 0.0, 0.0, 1.0)
            );
        }
    }
    // One sample has no record window, hence no loads.
    let short = Schedule {
        record_revs: 1,
        ..sched
    };
    assert_eq!(fixed::run_scalar::<f64>(&inst, short).loads, None);
}
