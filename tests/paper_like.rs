//! The shipped configs/paper-like.toml keeps the signature cells of docs/paper-study: a response
//! locked to the forcing torus with seven curves at 1790 rad/s (the paper's period-7 character),
//! a locked period-2 at 2060 rad/s and chaos at 2120 rad/s, with the default sweep schedule from
//! rest. These are the study's own results (paper-like/sweep),
//! so a change to the model, the integrator or the classifier that moves them shows up here; if
//! such a change is intended, rerun `bash docs/paper-study/run.sh` and update the study with it.

use gpusweep::analysis::classify::{DecidedBy, Motion};
use gpusweep::analysis::summary::{AnalysisSettings, analyze_chunk};
use gpusweep::engine::cpu::CpuEngine;
use gpusweep::integrate::ensemble::{Instance, Precision, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::model::config::Config;
use std::path::Path;
use std::sync::atomic::AtomicU64;

#[test]
fn paper_like_preset_keeps_the_studys_tori_and_chaos() {
    let cfg = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-like.toml"))
        .expect("paper-like.toml is valid");
    assert_eq!((cfg.bearing.gamma, cfg.rotor.c_b), (10e-6, 459.2));
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 500,
        record_revs: 200,
    };
    let insts: Vec<Instance> = [1790.0, 2060.0, 2120.0]
        .iter()
        .map(|&w| Instance::new(&cfg, w, 0, [0.0; 12]))
        .collect();
    let p = AtomicU64::new(0);
    let results = fixed::run::<f64>(&insts, sched, &p);
    let mut engine = CpuEngine::rk4_f64(sched, "test");
    let set = AnalysisSettings::for_precision(Precision::F64, 200);
    let rows = analyze_chunk(&mut engine, &insts, &results, sched.total_revs(), &set, &p).unwrap();
    for r in &rows {
        let (l, e) = r.lyapunov_per_second();
        println!(
            "{} rad/s: {} ({}) with {} pieces, λ1 = {l:.2} ± {e:.2} 1/s, K = {:.3}, ψ roughness \
                {:.3}",
            r.omega,
            r.motion.label(),
            r.decided_by.label(),
            r.pieces,
            r.k01,
            r.psi_roughness
        );
    }
    // Locked: seven (two) curves over the ball-pass phase, and λ1 < 0 bears the lock out.
    assert_eq!(
        (rows[0].motion, rows[0].pieces, rows[0].decided_by),
        (Motion::Periodic(7), 7, DecidedBy::CurveLyapunov),
        "1790 rad/s"
    );
    assert_eq!(
        (rows[1].motion, rows[1].pieces, rows[1].decided_by),
        (Motion::Periodic(2), 2, DecidedBy::CurveLyapunov),
        "2060 rad/s"
    );
    assert_eq!(rows[2].motion, Motion::Chaotic, "2120 rad/s");
}
