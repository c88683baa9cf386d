//! The model's Lyapunov spectrum from its variational equations (analysis::lyapunov_spectrum):
//! the sum of all 12 exponents is fixed by the damping, and λ1 agrees with the two-trajectory
//! estimate the classes use.

use gpusweep::analysis::lyapunov::benettin;
use gpusweep::analysis::lyapunov_spectrum::model_spectrum;
use gpusweep::analysis::summary::scale;
use gpusweep::integrate::ensemble::{Instance, Precision, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::model::config::Config;
use gpusweep::model::equations::jacobian_trace;
use std::convert::Infallible;
use std::f64::consts::TAU;
use std::path::Path;

fn settled(cfg: &Config, omega: f64, steps: u32) -> (Instance, [f64; 12], u64) {
    let inst = Instance::new(cfg, omega, 0, [0.0; 12]);
    let sched = Schedule {
        steps_per_rev: steps,
        transient_revs: 500,
        record_revs: 1,
    };
    let r = fixed::run_scalar::<f64>(&inst, sched);
    (inst, r.samples[0], sched.total_revs())
}

#[test]
fn all_twelve_exponents_sum_to_the_damping_trace() {
    // Σλ_i = time mean of tr J = −2(c_b/m_R + c_p/m_p + c_b/m_L): the contacts and the shaft
    // only move phase volume around. −1180.8 1/s for the preset.
    let cfg = Config::preset();
    let (inst, start, rev0) = settled(&cfg, 2000.0, 256);
    let est = model_spectrum(&inst, start, rev0, 12, 40, 256, &scale(&inst)).expect("finite");
    let period = TAU / inst.omega;
    let (l, _) = est.per_second(period);
    let sum: f64 = l.iter().sum();
    let trace = jacobian_trace(&inst.params);
    println!("sum of 12 exponents {sum:.6} 1/s, damping trace {trace:.6} 1/s; spectrum {l:?}");
    assert!((trace + 1180.841).abs() < 0.01, "{trace}");
    assert!((sum - trace).abs() < 1e-6 * trace.abs(), "{sum} vs {trace}");
}

#[test]
fn spectrum_lambda1_agrees_with_the_two_trajectory_estimate() {
    // A locked cell (paper-like 2060 rad/s, λ1 ≈ −13 1/s) and a chaotic one (2120 rad/s,
    // λ1 ≈ +20 1/s): the variational λ1 and Benettin's, over the same 400 revolutions from the
    // same state, within three combined standard errors.
    let cfg = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-like.toml"))
        .unwrap();
    for omega in [2060.0, 2120.0] {
        let (inst, start, rev0) = settled(&cfg, omega, 256);
        let sc = scale(&inst);
        let spec = model_spectrum(&inst, start, rev0, 3, 400, 256, &sc).expect("finite");
        let one = std::slice::from_ref(&inst);
        let two = [inst.clone(), inst.clone()];
        let b = benettin::<12, Infallible>(&[start], &[sc], 1e-6, 400, |batch, k| {
            fixed::advance::<f64>(&two, batch, rev0 + k as u64, 256);
            Ok(())
        })
        .unwrap()[0]
            .expect("finite");
        let _ = (one, Precision::F64);
        let period = TAU / omega;
        let (l, e) = spec.per_second(period);
        let (bl, be) = (b.per_rev / period, b.std_err / period);
        println!(
            "{omega} rad/s: spectrum {:.2} ± {:.2}, {:.2} ± {:.2}, {:.2} ± {:.2} 1/s; Benettin λ1 \
                {bl:.2} ± {be:.2} 1/s",
            l[0], e[0], l[1], e[1], l[2], e[2]
        );
        assert!(
            (l[0] - bl).abs() < 3.0 * (e[0] * e[0] + be * be).sqrt() + 0.5,
            "{omega}: {} vs {bl}",
            l[0]
        );
    }
}
