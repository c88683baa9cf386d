//! Motion classification and Lyapunov exponents on systems with known answers: a forced linear
//! oscillator, the forced double-well Duffing oscillator at its textbook parameters, Ueda's
//! chaotic Duffing system against a variational estimate, the Lorenz system's published exponent,
//! and a two-frequency signal.

use gpusweep::analysis::classify::{
    DecidedBy, Evidence, Motion, Psi, Thresholds, classify, detect_period, forcing_repeat,
};
use gpusweep::analysis::lyapunov::{LyapunovEstimate, benettin};
use gpusweep::integrate::rk4::{RK4_C, rk4_step};
use std::convert::Infallible;
use std::f64::consts::TAU;

/// x'' + δx' + αx + βx³ = γ cos ωt, integrated with RK4 over whole forcing periods; the phase
/// comes from the step index within the period, never from an accumulated time.
#[derive(Clone, Copy)]
struct Duffing {
    delta: f64,
    alpha: f64,
    beta: f64,
    gamma: f64,
    omega: f64,
}

const STEPS: usize = 400;

impl Duffing {
    fn period(&self) -> f64 {
        TAU / self.omega
    }
    fn advance(&self, y: &mut [f64; 2]) {
        let h = self.period() / STEPS as f64;
        for j in 0..STEPS {
            *y = rk4_step(h, y, |s, v| {
                let t = (j as f64 + RK4_C[s]) * h;
                [
                    v[1],
                    self.gamma * (self.omega * t).cos()
                        - self.delta * v[1]
                        - self.alpha * v[0]
                        - self.beta * v[0].powi(3),
                ]
            });
        }
    }
    /// Samples after `transient` periods, then λ1 from `lyap` more periods.
    fn run(
        &self,
        y0: [f64; 2],
        transient: usize,
        record: usize,
        lyap: u32,
    ) -> (Vec<[f64; 2]>, LyapunovEstimate) {
        let mut y = y0;
        for _ in 0..transient {
            self.advance(&mut y);
        }
        let mut samples = vec![];
        for _ in 0..record {
            samples.push(y);
            self.advance(&mut y);
        }
        let est = benettin::<2, Infallible>(&[y], &[[1.0, 1.0]], 1e-8, lyap, |b, _| {
            b.iter_mut().for_each(|s| self.advance(s));
            Ok(())
        })
        .unwrap()[0]
            .expect("finite");
        (samples, est)
    }
}

/// The class of a system forced at one frequency (no ball-pass phase), from λ1 alone.
fn one_frequency(s: &[[f64; 2]], l: LyapunovEstimate) -> Motion {
    let ev = Evidence {
        lyap: Some(l),
        k01: f64::NAN,
        psi: None,
    };
    classify(s, &ev, &th()).motion
}

fn th() -> Thresholds {
    Thresholds {
        abs_tol: 1e-6,
        ..Thresholds::default()
    }
}

#[test]
fn forced_linear_oscillator_is_period_1_with_exponent_minus_zeta() {
    // Both exponents of x'' + 2ζx' + x = F cos Ωt are −ζ (underdamped): λ1 = −0.1 per unit time.
    let sys = Duffing {
        delta: 0.2,
        alpha: 1.0,
        beta: 0.0,
        gamma: 1.0,
        omega: 1.3,
    };
    let (s, l) = sys.run([1.0, 0.0], 200, 64, 200);
    let lam = l.per_second(sys.period());
    println!(
        "linear: λ1 = {lam:.5} ± {:.5} per unit time",
        l.std_err / sys.period()
    );
    assert!((lam + 0.1).abs() < 0.002, "{lam}");
    assert_eq!(one_frequency(&s, l), Motion::Periodic(1));
}

#[test]
fn double_well_duffing_period_doubling_cascade() {
    // δ = 0.3, α = −1, β = 1, ω = 1.2 (Guckenheimer & Holmes; the standard cascade), x(0) = 1,
    // ẋ(0) = 0: γ = 0.20 period-1, 0.28 period-2, 0.29 period-4, 0.37 period-5, 0.50 chaotic.
    for (gamma, want) in [
        (0.20, Motion::Periodic(1)),
        (0.28, Motion::Periodic(2)),
        (0.29, Motion::Periodic(4)),
        (0.37, Motion::Periodic(5)),
        (0.50, Motion::Chaotic),
    ] {
        let sys = Duffing {
            delta: 0.3,
            alpha: -1.0,
            beta: 1.0,
            gamma,
            omega: 1.2,
        };
        let (s, l) = sys.run([1.0, 0.0], 600, 128, 400);
        let got = one_frequency(&s, l);
        println!(
            "Duffing γ = {gamma}: {} (λ1 = {:.4} ± {:.4} per period)",
            got.label(),
            l.per_rev,
            l.std_err
        );
        assert_eq!(got, want, "γ = {gamma}");
        // What summary.csv writes of it: the motion's label and its period column (0 unless
        // periodic).
        match want {
            Motion::Periodic(k) => {
                assert!(l.per_rev < 0.0);
                assert_eq!((got.label(), got.period()), (format!("period-{k}"), k));
            }
            _ => assert_eq!((got.label().as_str(), got.period()), ("chaotic", 0)),
        }
    }
}

/// λ1 of Ueda's oscillator from the variational equations δx' = δv, δv' = −0.05δv − 3x²δx
/// integrated beside the orbit (RK4, STEPS per period), renormalised every period: an estimator
/// independent of Benettin's finite separation.
fn ueda_tangent_exponent(y0: [f64; 2], transient: usize, periods: usize) -> f64 {
    let h = TAU / STEPS as f64;
    let mut y = [y0[0], y0[1], 1.0, 0.0];
    let mut sum = 0.0;
    for p in 0..transient + periods {
        for j in 0..STEPS {
            y = rk4_step(h, &y, |s, v| {
                let t = (j as f64 + RK4_C[s]) * h;
                [
                    v[1],
                    7.5 * t.cos() - 0.05 * v[1] - v[0].powi(3),
                    v[3],
                    -0.05 * v[3] - 3.0 * v[0] * v[0] * v[2],
                ]
            });
        }
        let d = (y[2] * y[2] + y[3] * y[3]).sqrt();
        if p >= transient {
            sum += d.ln();
        }
        (y[2], y[3]) = (y[2] / d, y[3] / d);
    }
    sum / (periods as f64 * TAU)
}

#[test]
fn ueda_oscillator_exponent_agrees_with_the_variational_estimate() {
    // x'' + 0.05x' + x³ = 7.5 cos t (Ueda 1979). The widely quoted λ1 = 0.0999 is 3.9 % (6.5
    // standard errors) below what Benettin's method gives here; the variational estimate, a
    // different method, agrees with Benettin to well within 1 % (measured 0.1038 ± 0.0006 against
    // 0.1039), and Benettin reproduces Lorenz's 0.9056 to 0.1 % (test below). So the gap is in the
    // quoted value, not a bias of the estimator; both methods are held to each other here.
    let sys = Duffing {
        delta: 0.05,
        alpha: 0.0,
        beta: 1.0,
        gamma: 7.5,
        omega: 1.0,
    };
    let (s, l) = sys.run([2.5, 0.0], 200, 64, 20000);
    let lam = l.per_second(sys.period());
    let tangent = ueda_tangent_exponent([2.5, 0.0], 200, 20000);
    println!(
        "Ueda: Benettin λ1 = {lam:.4} ± {:.4}, variational {tangent:.4} per unit time (quoted \
            0.0999)",
        l.std_err / sys.period()
    );
    assert!(
        (lam - tangent).abs() < 0.01 * tangent,
        "Benettin {lam} vs variational {tangent}"
    );
    assert!((tangent - 0.1035).abs() < 0.005, "variational {tangent}");
    assert_eq!(one_frequency(&s, l), Motion::Chaotic);
}

#[test]
fn a_curve_covering_psi_twice_is_a_doubled_torus_of_one_piece_not_a_period_2() {
    // x = F(θ) with θ advancing by (ρ + 1)/2 a sample: a response at half the ball-pass
    // frequency, its two sheets swapped at every sample. One closed curve in the map: a doubled
    // torus with one piece, which the double section draws in one colour.
    let rho = (5f64.sqrt() - 1.0) / 2.0;
    let s: Vec<[f64; 2]> = (0..400)
        .map(|n| {
            let half = TAU * (rho + 1.0) * n as f64 / 2.0;
            [half.cos(), (2.0 * half).sin() + 0.2 * half.sin()]
        })
        .collect();
    let x: Vec<f64> = s.iter().map(|v| v[0]).collect();
    let ev = Evidence {
        lyap: Some(LyapunovEstimate {
            per_rev: -0.3,
            std_err: 1e-3,
            revs: 400,
        }),
        k01: f64::NAN,
        psi: Some(Psi {
            rotation: rho,
            observable: &x,
        }),
    };
    let v = classify(&s, &ev, &th());
    assert_eq!(
        (v.motion, v.decided_by, v.psi_cover),
        (Motion::Doubled(1), DecidedBy::CurveLyapunov, 2)
    );
    assert_eq!(v.motion.label(), "doubled-torus-1");
    assert_eq!(v.motion.pieces(&s), 1);
    // Every other sample runs over both sheets: the order of visits finds one piece.
    assert_eq!(gpusweep::analysis::indicators::order_of_visits(&s), 1);
}

#[test]
fn two_frequency_signal_is_quasi_periodic_not_periodic() {
    let rho = (5f64.sqrt() - 1.0) / 2.0;
    let s: Vec<[f64; 2]> = (0..200)
        .map(|n| [(TAU * rho * n as f64).cos(), (TAU * rho * n as f64).sin()])
        .collect();
    assert_eq!(detect_period(&s, &th()), None);
    let neutral = LyapunovEstimate {
        per_rev: 1e-4,
        std_err: 1e-3,
        revs: 200,
    };
    assert_eq!(one_frequency(&s, neutral), Motion::QuasiPeriodic);
    // Were the system forced at a second frequency whose phase advances by ρ a sample, the same
    // circle would be a function of that phase: locked (period-1), not a 3-torus; λ1 near zero
    // does not contradict a lock (a finite run cannot tell it from slightly negative), a
    // positive one does.
    let x: Vec<f64> = s.iter().map(|v| v[0]).collect();
    let forced = |lyap| Evidence {
        lyap: Some(lyap),
        k01: f64::NAN,
        psi: Some(Psi {
            rotation: rho,
            observable: &x,
        }),
    };
    let locked = LyapunovEstimate {
        per_rev: -0.3,
        ..neutral
    };
    let v = classify(&s, &forced(locked), &th());
    assert_eq!(
        (v.motion, v.decided_by, v.psi_cover),
        (Motion::Periodic(1), DecidedBy::CurveLyapunov, 1)
    );
    let v = classify(&s, &forced(neutral), &th());
    assert_eq!(
        (v.motion, v.decided_by),
        (Motion::Periodic(1), DecidedBy::Curve)
    );
    let growing = LyapunovEstimate {
        per_rev: 0.2,
        ..neutral
    };
    let v = classify(&s, &forced(growing), &th());
    assert_eq!(
        (v.motion, v.decided_by),
        (Motion::Undetermined, DecidedBy::CurveVsLyapunov)
    );
    // The same set with a significantly positive exponent is chaotic.
    let positive = LyapunovEstimate {
        per_rev: 0.2,
        std_err: 0.01,
        revs: 200,
    };
    assert_eq!(one_frequency(&s, positive), Motion::Chaotic);
    // A rational rotation number 3/7 is period-7.
    let s7: Vec<[f64; 2]> = (0..200)
        .map(|n| {
            [
                (TAU * 3.0 / 7.0 * n as f64).cos(),
                (TAU * 3.0 / 7.0 * n as f64).sin(),
            ]
        })
        .collect();
    assert_eq!(detect_period(&s7, &th()), Some(7));
    // A period needs a repeat to be seen: one sample (or none) shows none; two equal ones are
    // period-1 and two different ones are not.
    assert_eq!(detect_period::<2>(&[], &th()), None);
    assert_eq!(detect_period(&s7[..1], &th()), None);
    assert_eq!(detect_period(&[s7[0], s7[0]], &th()), Some(1));
    assert_eq!(detect_period(&s7[..2], &th()), None);
}

/// Hardening Duffing x'' + 0.1x' + x + 0.05x³ = 0.5 cos Ωt: harmonic balance gives the branch
/// A²[(1 − Ω² + ¾βA²)² + (δΩ)²] = F², bistable between its two folds.
const HYST: Duffing = Duffing {
    delta: 0.1,
    alpha: 1.0,
    beta: 0.05,
    gamma: 0.5,
    omega: 1.0,
};

/// The fold frequencies (jump-up on a down-sweep, jump-down on an up-sweep) from harmonic balance.
fn harmonic_balance_folds() -> (f64, f64) {
    let (d, b, f) = (HYST.delta, HYST.beta, HYST.gamma);
    // Ω₊(A): the larger root u = Ω² of u² − (2(1+k) − δ²)u + (1+k)² − F²/A² = 0, k = ¾βA².
    let upper = |a: f64| {
        let k = 0.75 * b * a * a;
        let p = 2.0 * (1.0 + k) - d * d;
        let q = (1.0 + k).powi(2) - f * f / (a * a);
        let disc = p * p - 4.0 * q;
        (disc >= 0.0).then(|| ((p + disc.sqrt()) / 2.0).sqrt())
    };
    let curve: Vec<(f64, f64)> = (1..200_000)
        .map(|i| i as f64 * 1e-4)
        .filter_map(|a| upper(a).map(|w| (a, w)))
        .collect();
    // Ω₊ falls along the lower branch to the lower fold (a local minimum), then rises along the
    // unstable branch to the upper fold (its maximum beyond that point).
    let i = (1..curve.len() - 1)
        .find(|&i| curve[i].1 < curve[i - 1].1 && curve[i].1 < curve[i + 1].1)
        .expect("a lower fold");
    let fold = curve[i].1;
    let peak = curve[i..]
        .iter()
        .cloned()
        .fold((0.0, 0.0), |m, p| if p.1 > m.1 { p } else { m });
    (fold, peak.1)
}

fn amplitude_after(sys: &Duffing, y: &mut [f64; 2], transient: usize) -> f64 {
    for _ in 0..transient {
        sys.advance(y);
    }
    // Largest |x| over one more period, sampled at 40 points.
    let mut amp: f64 = 0.0;
    let part = Duffing {
        omega: sys.omega,
        ..*sys
    };
    let h = part.period() / STEPS as f64;
    let mut s = *y;
    for j in 0..STEPS {
        s = rk4_step(h, &s, |st, v| {
            let t = (j as f64 + RK4_C[st]) * h;
            [
                v[1],
                sys.gamma * (sys.omega * t).cos()
                    - sys.delta * v[1]
                    - sys.alpha * v[0]
                    - sys.beta * v[0].powi(3),
            ]
        });
        amp = amp.max(s[0].abs());
    }
    *y = s;
    amp
}

#[test]
fn continuation_reproduces_the_hysteresis_band_of_a_hardening_duffing() {
    use gpusweep::analysis::continuation::jumps;
    let (fold_low, fold_high) = harmonic_balance_folds();
    let omegas: Vec<f64> = (0..=140).map(|i| 0.9 + 0.005 * i as f64).collect();
    let branch = |order: &[f64]| {
        let mut y = [0.0, 0.0];
        let amps: Vec<f64> = order
            .iter()
            .map(|&w| amplitude_after(&Duffing { omega: w, ..HYST }, &mut y, 300))
            .collect();
        jumps(order, &amps)
    };
    let up = branch(&omegas);
    let down_order: Vec<f64> = omegas.iter().rev().cloned().collect();
    let down = branch(&down_order);
    println!(
        "harmonic balance folds: {fold_low:.4}, {fold_high:.4}; up-sweep jumps {up:?}; down-sweep \
            jumps {down:?}"
    );
    assert_eq!(up.len(), 1, "{up:?}");
    assert_eq!(down.len(), 1, "{down:?}");
    // The up-sweep falls off the upper branch at the upper fold, the down-sweep jumps onto it at
    // the lower fold; each located to within the 0.005 step plus 2 % for harmonic balance.
    let mid = |j: &gpusweep::analysis::continuation::Jump| 0.5 * (j.from_param + j.to_param);
    assert!(up[0].from_amplitude > up[0].to_amplitude);
    assert!(down[0].from_amplitude < down[0].to_amplitude);
    assert!(
        (mid(&up[0]) - fold_high).abs() < 0.005 + 0.02 * fold_high,
        "{} vs {fold_high}",
        mid(&up[0])
    );
    assert!(
        (mid(&down[0]) - fold_low).abs() < 0.005 + 0.02 * fold_low,
        "{} vs {fold_low}",
        mid(&down[0])
    );
}

#[test]
fn initial_conditions_in_the_band_reach_two_attractors() {
    use gpusweep::analysis::attractors::{GroupTol, Grouper};
    let (lo, hi) = harmonic_balance_folds();
    let sys = Duffing {
        omega: 0.5 * (lo + hi),
        ..HYST
    };
    let mut g = Grouper::new(2, GroupTol::default());
    let mut amps = vec![];
    for i in 0..12 {
        for j in 0..12 {
            let y0 = [-6.0 + i as f64, -6.0 + j as f64];
            let (s, l) = sys.run(y0, 300, 32, 40);
            let m = one_frequency(&s, l);
            assert_eq!(m, Motion::Periodic(1));
            amps.push(s[0][0]);
            g.add(&s, m);
        }
    }
    let (labels, atts) = g.finish();
    println!(
        "Ω = {:.4}: {} attractors, shares {:?}",
        sys.omega,
        atts.len(),
        atts.iter().map(|a| a.members.len()).collect::<Vec<_>>()
    );
    assert_eq!(atts.len(), 2);
    assert!(atts.iter().all(|a| a.members.len() >= 5));
    assert_eq!(labels.len(), 144);
}

/// Lorenz (σ = 10, ρ = 28, β = 8/3), RK4 with h = 0.005 over unit-time "periods".
fn lorenz_advance(y: &mut [f64; 3]) {
    let h = 0.005;
    for _ in 0..200 {
        *y = rk4_step(h, y, |_, v| {
            [
                10.0 * (v[1] - v[0]),
                v[0] * (28.0 - v[2]) - v[1],
                v[0] * v[1] - 8.0 / 3.0 * v[2],
            ]
        });
    }
}

#[test]
fn lorenz_exponent_is_0_906_within_one_percent() {
    // λ1 = 0.9056 (Sprott, Chaos and Time-Series Analysis, 2001; Wolf et al. 1985 give 0.90).
    let mut y = [1.0, 1.0, 1.0];
    for _ in 0..100 {
        lorenz_advance(&mut y);
    }
    let est = benettin::<3, Infallible>(&[y], &[[1.0; 3]], 1e-8, 20000, |b, _| {
        b.iter_mut().for_each(lorenz_advance);
        Ok(())
    })
    .unwrap()[0]
        .unwrap();
    println!(
        "Lorenz: λ1 = {:.4} ± {:.4} (published 0.9056)",
        est.per_rev, est.std_err
    );
    assert!((est.per_rev - 0.9056).abs() < 0.01 * 0.9056, "{est:?}");
}

#[test]
fn oscillator_forced_on_a_torus_is_locked_period_3() {
    // x'' + 0.2x' + x = cos(t/3) + 0.1 cos(√2 t), strobed every 2π: the steady state is
    // a₁cos(t/3 + φ₁) + a₂cos(√2 t + φ₂); the first term cycles through three values from one
    // sample to the next and the second is incommensurate, so the Poincaré set is three closed
    // curves visited in turn (small enough, with this second amplitude, not to overlap). Each is
    // a function of the second forcing's phase ψ (it advances by frac(√2) a sample): the response
    // is locked to the forcing torus, period-3 in the rotor's terms, and both exponents are −0.1.
    use gpusweep::analysis::indicators::zero_one_k;
    let h = TAU / STEPS as f64;
    let f = |t: f64, v: &[f64; 2]| {
        [
            v[1],
            (t / 3.0).cos() + 0.1 * (2f64.sqrt() * t).cos() - 0.2 * v[1] - v[0],
        ]
    };
    let mut y = [0.0, 0.0];
    let mut samples = Vec::new();
    for p in 0..600 {
        if p >= 300 {
            samples.push(y);
        }
        for j in 0..STEPS {
            let t0 = p as f64 * TAU + j as f64 * h;
            y = rk4_step(h, &y, |s, v| f(t0 + RK4_C[s] * h, v));
        }
    }
    let damped = LyapunovEstimate {
        per_rev: -0.1 * TAU,
        std_err: 1e-3,
        revs: 300,
    };
    let x: Vec<f64> = samples.iter().map(|s| s[0]).collect();
    let k = zero_one_k(&x);
    println!("three-piece torus: K = {k:.3}");
    assert!(k < 0.2, "{k}");
    let ev = Evidence {
        lyap: Some(damped),
        k01: k,
        psi: Some(Psi {
            rotation: 2f64.sqrt().fract(),
            observable: &x,
        }),
    };
    let v = classify(&samples, &ev, &th());
    assert_eq!(
        (v.motion, v.decided_by, v.psi_cover),
        (Motion::Periodic(3), DecidedBy::CurveLyapunov, 1)
    );
    assert_eq!(v.motion.pieces(&samples), 3);
    // A locked class has the pieces of its k whatever the samples; chaos has none.
    assert_eq!(Motion::Periodic(7).pieces(&samples), 7);
    assert_eq!(Motion::Doubled(2).pieces(&samples), 2);
    assert_eq!(Motion::Chaotic.pieces(&samples), 0);
    // Read without the second forcing's phase, the three curves are a torus with λ1 < 0: a
    // contradiction the class says, not a guess.
    let blind = classify(&samples, &Evidence { psi: None, ..ev }, &th());
    assert_eq!(
        (blind.motion, blind.decided_by),
        (Motion::Undetermined, DecidedBy::NegativeNoCurve)
    );
}

#[test]
fn a_contracting_set_that_repeats_with_the_forcing_is_locked_with_the_pieces_of_its_map() {
    // The 6306's rotation 11/130: ψ returns after 130 revolutions and the forcing is periodic.
    // Five pieces visited in turn, each varying over ψ faster than 26 samples resolve (a 37th
    // harmonic): no ψ-curve at any k, yet with λ1 < 0 and an exact repeat after 130 samples the
    // set is a periodic orbit of the forcing, and its map shows five pieces.
    use gpusweep::analysis::indicators::order_of_visits;
    let r = 11.0 / 130.0;
    let set = |n: usize, drift: f64| -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let psi = TAU * r * i as f64;
                // The pieces' centres on a circle, stepped 2/5 of a turn a revolution.
                let c = TAU * 0.4 * (i % 5) as f64;
                let w = 0.4 * (37.0 * psi).cos() + drift * i as f64;
                [5.0 * c.cos() + w, 5.0 * c.sin() + 0.4 * (23.0 * psi).sin()]
            })
            .collect()
    };
    let damped = LyapunovEstimate {
        per_rev: -0.05,
        std_err: 0.002,
        revs: 400,
    };
    let verdict = |s: &[[f64; 2]], rotation: f64| {
        let x: Vec<f64> = s.iter().map(|v| v[0]).collect();
        let ev = Evidence {
            lyap: Some(damped),
            k01: f64::NAN,
            psi: Some(Psi {
                rotation,
                observable: &x,
            }),
        };
        classify(s, &ev, &th())
    };
    let s = set(400, 0.0);
    assert_eq!(order_of_visits(&s), 5);
    let v = verdict(&s, r);
    assert_eq!(
        (v.motion, v.decided_by),
        (Motion::Periodic(5), DecidedBy::ForcingRepeat),
        "{v:?}"
    );
    // Still drifting (by 0.13 over 130 samples, 1.3 % of the set): no repeat, no class.
    let v = verdict(&set(400, 1e-3), r);
    assert_eq!(v.decided_by, DecidedBy::NegativeNoCurve, "{v:?}");
    // With an irrational rotation ψ never returns: the same samples are no repeat of the
    // forcing. (The test asks the rule itself: what the ψ-curve test makes of these samples with
    // the golden mean is beside the point, since two unrelated rotations, 2/5 for the pieces and
    // the golden mean for ψ, alias into a rough curve at some k.)
    let x: Vec<f64> = s.iter().map(|v| v[0]).collect();
    let repeats = |rotation| {
        let psi = Psi {
            rotation,
            observable: &x,
        };
        forcing_repeat(&psi, &th())
    };
    assert!(repeats(r));
    assert!(!repeats((5f64.sqrt() - 1.0) / 2.0));
    assert!(!repeats(r + 1e-6));
    // A periodic orbit that closes only after three forcing periods (390 revolutions): a repeat
    // once the observable holds two of them, none over fewer samples or after one period alone.
    let slow = |n: usize| -> Vec<f64> {
        set(n, 0.0)
            .iter()
            .enumerate()
            .map(|(i, v)| v[0] + 0.3 * (TAU * i as f64 / 390.0).cos())
            .collect()
    };
    let three = |n: usize| {
        let x = slow(n);
        let psi = Psi {
            rotation: r,
            observable: &x,
        };
        forcing_repeat(&psi, &th())
    };
    assert!(three(800));
    assert!(!three(700));
    // Fewer samples than two forcing periods cannot show the repeat.
    let v = verdict(&set(250, 0.0), r);
    assert_eq!(v.decided_by, DecidedBy::NegativeNoCurve, "{v:?}");
}

#[test]
fn van_der_pol_forced_on_a_torus_is_a_three_torus() {
    // x'' − 0.3(1 − x²)x' + x = 0.2 cos(Ω₁t) + 0.2 cos(Ω₂t), Ω₁ = 3.3 (strobed), Ω₂ = ρΩ₁ with ρ
    // the golden mean: the limit cycle near frequency 1 locks to neither forcing, so the response
    // carries a frequency of its own. Its Poincaré set is a band over ψ, λ1 = 0 (the cycle's
    // phase is neutral) and K is regular: quasi-periodic in the strict sense.
    use gpusweep::analysis::indicators::zero_one_k;
    let (w1, rho) = (3.3, (5f64.sqrt() - 1.0) / 2.0);
    let h = TAU / w1 / STEPS as f64;
    let advance = |y: &mut [f64; 2], period: usize| {
        for j in 0..STEPS {
            *y = rk4_step(h, y, |s, v| {
                let tau = (j as f64 + RK4_C[s]) * h;
                // Ω₂t = 2πρ·period + Ω₂τ, reduced each period.
                let psi = TAU * (rho * period as f64).fract() + rho * w1 * tau;
                [
                    v[1],
                    0.3 * (1.0 - v[0] * v[0]) * v[1] - v[0]
                        + 0.2 * (w1 * tau).cos()
                        + 0.2 * psi.cos(),
                ]
            });
        }
    };
    let mut y = [2.0, 0.0];
    let (transient, record) = (300, 600);
    let mut samples = Vec::new();
    for p in 0..transient + record {
        if p >= transient {
            samples.push(y);
        }
        advance(&mut y, p);
    }
    let start = transient + record;
    let l = benettin::<2, Infallible>(&[y], &[[1.0, 1.0]], 1e-8, 2000, |b, k| {
        b.iter_mut().for_each(|s| advance(s, start + k as usize));
        Ok(())
    })
    .unwrap()[0]
        .unwrap();
    let x: Vec<f64> = samples.iter().map(|s| s[0]).collect();
    let k01 = zero_one_k(&x);
    let ev = Evidence {
        lyap: Some(l),
        k01,
        psi: Some(Psi {
            rotation: rho,
            observable: &x,
        }),
    };
    let v = classify(&samples, &ev, &th());
    println!(
        "forced van der Pol: λ1 = {:.5} ± {:.5} per period, K = {k01:.3}, ψ roughness {:.3}: {}",
        l.per_rev,
        l.std_err,
        v.psi_roughness,
        v.motion.label()
    );
    assert!(
        v.psi_roughness > gpusweep::analysis::torus::ROUGHNESS,
        "{v:?}"
    );
    assert_eq!(
        (v.motion, v.decided_by),
        (Motion::QuasiPeriodic, DecidedBy::LyapunovZeroOne)
    );
}

#[test]
fn lorenz_spectrum_is_0_906_0_minus_14_57() {
    // Sprott (2001): 0.9056, 0, −14.5723; the sum is the trace, −(σ + 1 + β) = −13.667.
    use gpusweep::analysis::lyapunov_spectrum::spectrum;
    let f = |v: &[f64; 3]| {
        [
            10.0 * (v[1] - v[0]),
            v[0] * (28.0 - v[2]) - v[1],
            v[0] * v[1] - 8.0 / 3.0 * v[2],
        ]
    };
    let jv = |s: &[f64; 3], d: &[f64; 3]| {
        [
            10.0 * (d[1] - d[0]),
            (28.0 - s[2]) * d[0] - d[1] - s[0] * d[2],
            s[1] * d[0] + s[0] * d[1] - 8.0 / 3.0 * d[2],
        ]
    };
    let mut y = [1.0, 1.0, 1.0];
    for _ in 0..100 {
        lorenz_advance(&mut y);
    }
    let est = spectrum(y, 3, &[1.0; 3], 5000, |y, vs, _| {
        let h = 0.005;
        for _ in 0..200 {
            // State and tangent vectors through the same RK4 stages.
            let mut aug = [0.0; 12];
            aug[..3].copy_from_slice(y);
            for (i, v) in vs.iter().enumerate() {
                aug[3 + 3 * i..6 + 3 * i].copy_from_slice(v);
            }
            aug = rk4_step(h, &aug, |_, a| {
                let s = [a[0], a[1], a[2]];
                let mut out = [0.0; 12];
                out[..3].copy_from_slice(&f(&s));
                for i in 0..3 {
                    let d = [a[3 + 3 * i], a[4 + 3 * i], a[5 + 3 * i]];
                    out[3 + 3 * i..6 + 3 * i].copy_from_slice(&jv(&s, &d));
                }
                out
            });
            y.copy_from_slice(&aug[..3]);
            for (i, v) in vs.iter_mut().enumerate() {
                v.copy_from_slice(&aug[3 + 3 * i..6 + 3 * i]);
            }
        }
    })
    .expect("finite");
    println!(
        "Lorenz spectrum: {:?} ± {:?} (published 0.9056, 0, −14.5723)",
        est.per_rev, est.std_err
    );
    assert!((est.per_rev[0] - 0.9056).abs() < 0.02, "{est:?}");
    assert!(est.per_rev[1].abs() < 0.01, "{est:?}");
    assert!((est.per_rev[2] + 14.5723).abs() < 0.03, "{est:?}");
    // RK4's one-step propagator has determinant e^{h·tr J} only to O((h·tr J)⁵/120) a step:
    // 2.5e-6 per unit time here, measured 6e-6.
    let sum: f64 = est.per_rev.iter().sum();
    assert!((sum + 41.0 / 3.0).abs() < 2e-5, "sum {sum}");
}

#[test]
fn a_response_still_settling_is_classified_by_what_it_settles_to() {
    // A curve over ψ plus a decaying transient of its own frequency (e-fold every 40 samples),
    // as a lock with λ1 of a few 1/s leaves after a short transient: rough over the whole
    // record, a curve over its later half. The class is the lock it settles to, period-1.
    use gpusweep::analysis::torus::locking;
    let rho = 11.0 / 130.0;
    let x: Vec<f64> = (0..400)
        .map(|n| {
            let psi = TAU * rho * n as f64;
            psi.cos()
                + 0.2 * (2.0 * psi).sin()
                + 0.3 * (-(n as f64) / 40.0).exp() * (TAU * 0.37 * n as f64).cos()
        })
        .collect();
    let whole: Vec<[f64; 1]> = x.iter().map(|&v| [v]).collect();
    let w = locking(&whole, rho);
    assert_ne!(w.lock.map(|l| (l.k, l.cover)), Some((1, 1)), "{w:?}");
    let s: Vec<[f64; 2]> = x.iter().map(|&v| [v, 0.0]).collect();
    let ev = Evidence {
        lyap: Some(LyapunovEstimate {
            per_rev: -0.1,
            std_err: 0.005,
            revs: 200,
        }),
        k01: 0.02,
        psi: Some(Psi {
            rotation: rho,
            observable: &x,
        }),
    };
    let v = classify(&s, &ev, &th());
    assert_eq!(
        (v.motion, v.decided_by),
        (Motion::Periodic(1), DecidedBy::CurveLyapunov),
        "{v:?}"
    );
}

#[test]
fn a_small_exponent_with_a_large_error_is_open_not_near_zero() {
    use gpusweep::analysis::classify::{Sign, lyapunov_sign};
    let th = Thresholds::default();
    let at = |per_rev, std_err| {
        lyapunov_sign(
            &LyapunovEstimate {
                per_rev,
                std_err,
                revs: 200,
            },
            &th,
        )
    };
    // 0.77 ± 5.12 1/s at 1795 rad/s (paper-like, 200 revolutions) is 0.0027 ± 0.018 a rev.
    assert_eq!(at(0.0027, 0.018), Sign::Open);
    assert_eq!(at(0.0027, 0.002), Sign::NearZero);
    assert_eq!(at(-0.05, 0.005), Sign::Negative);
    assert_eq!(at(0.05, 0.005), Sign::Positive);
}

#[test]
fn a_lock_of_many_loops_needs_a_negative_exponent_to_count() {
    // Three curves over ψ visited in turn (three ψ-loops): period-3 with λ1 < 0; with λ1 near
    // zero the same lock alone is not enough (a 3-torus passes at some candidate now and then),
    // and the set is read by λ1 and K: quasi-periodic. One curve (one loop) stays locked alone.
    use gpusweep::analysis::classify::LONE_LOOPS;
    let rho = (5f64.sqrt() - 1.0) / 2.0;
    let curves = |k: usize| -> Vec<[f64; 2]> {
        (0..600)
            .map(|n| {
                let (psi, c) = (TAU * rho * n as f64, TAU * (n % k) as f64 / k as f64);
                [
                    3.0 * c.cos() + psi.cos(),
                    3.0 * c.sin() + 0.5 * (2.0 * psi).sin(),
                ]
            })
            .collect()
    };
    let verdict = |s: &[[f64; 2]], per_rev: f64| {
        let x: Vec<f64> = s.iter().map(|v| v[0]).collect();
        let ev = Evidence {
            lyap: Some(LyapunovEstimate {
                per_rev,
                std_err: 1e-3,
                revs: 1600,
            }),
            k01: 0.02,
            psi: Some(Psi {
                rotation: rho,
                observable: &x,
            }),
        };
        let v = classify(s, &ev, &th());
        (v.motion, v.decided_by)
    };
    const { assert!(LONE_LOOPS < 3) };
    let three = curves(3);
    assert_eq!(
        verdict(&three, -0.05),
        (Motion::Periodic(3), DecidedBy::CurveLyapunov)
    );
    assert_eq!(
        verdict(&three, 0.002),
        (Motion::QuasiPeriodic, DecidedBy::LyapunovZeroOne)
    );
    assert_eq!(
        verdict(&curves(1), 0.002),
        (Motion::Periodic(1), DecidedBy::Curve)
    );
}

#[test]
fn a_positive_exponent_beyond_doubt_decides_chaos_against_a_regular_k() {
    // A set that neither repeats nor lies on a curve (a logistic-map cloud); λ1 positive and K
    // regular, as on paper-like at 1977.5–2268 rad/s. λ1 decides only at 5 standard errors over
    // at least 1600 revolutions; short of either the class stays undetermined.
    use gpusweep::analysis::classify::{LYAPUNOV_DECIDES, LYAPUNOV_DECIDES_REVS};
    let mut x = 0.3f64;
    let s: Vec<[f64; 2]> = (0..400)
        .map(|_| {
            x = 3.9 * x * (1.0 - x);
            [x, 0.5 * x * x]
        })
        .collect();
    let verdict = |per_rev: f64, std_err: f64, revs: u32| {
        let ev = Evidence {
            lyap: Some(LyapunovEstimate {
                per_rev,
                std_err,
                revs,
            }),
            k01: 0.12,
            psi: None,
        };
        let v = classify(&s, &ev, &th());
        (v.motion, v.decided_by)
    };
    let full = LYAPUNOV_DECIDES_REVS;
    let over = (Motion::Chaotic, DecidedBy::LyapunovOverZeroOne);
    let vs = (Motion::Undetermined, DecidedBy::LyapunovVsZeroOne);
    assert_eq!(verdict(0.02, 0.0025, 2 * full), over);
    assert_eq!(verdict(0.02, 0.0199 / LYAPUNOV_DECIDES, full), over);
    assert_eq!(verdict(0.02, 0.0025, full / 2), vs);
    assert_eq!(verdict(0.02, 0.005, 2 * full), vs);
    // K chaotic as well: both agree, as before.
    let ev = Evidence {
        lyap: Some(LyapunovEstimate {
            per_rev: 0.02,
            std_err: 0.005,
            revs: 200,
        }),
        k01: 0.9,
        psi: None,
    };
    assert_eq!(
        classify(&s, &ev, &th()).decided_by,
        DecidedBy::LyapunovZeroOne
    );
}
