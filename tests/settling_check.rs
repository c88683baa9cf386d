//! What settling must give on any engine (tests/settling.rs on the CPU, tests/gpu.rs on the
//! GPU): a record that has not settled continues, one that cannot is flagged.

use gpusweep::analysis::classify::Motion;
use gpusweep::analysis::settle::Verdict;
use gpusweep::cli::values::parse_speeds;
use gpusweep::commands::spec::SweepSpec;
use gpusweep::commands::sweep::run_sweep;
use gpusweep::engine::backend::{BackendChoice, EngineSpec, Method};
use gpusweep::integrate::ensemble::{Precision, Schedule};
use gpusweep::integrate::reference::Tolerances;
use gpusweep::model::config::Config;
use gpusweep::model::equations::DIM;
use std::path::Path;

/// The sweep defaults (500 transient, 200 recorded revolutions, λ1 from 200) on `backend`.
pub fn default_engine(backend: BackendChoice, precision: Precision) -> EngineSpec {
    EngineSpec {
        backend,
        method: Method::Rk4,
        precision: Some(precision),
        sched: Schedule {
            steps_per_rev: 256,
            transient_revs: 500,
            record_revs: 200,
        },
        tol: Tolerances::DEFAULT,
        dispatch_steps: None,
        devices: None,
        gpu_api: Default::default(),
    }
}

/// The default preset at 2216 rad/s (a lock whose λ1, −3.5 1/s, leaves it a period-2 after 500
/// revolutions) and 2394.5 rad/s (a transient 3 μm across that collapses onto a 0.1 μm orbit),
/// each with the schedule's defaults and `max_transient_revs`: summaries in speed order and the
/// report's first paragraph.
pub fn two_slow_speeds(
    engine: EngineSpec,
    max_transient_revs: u64,
    out: &Path,
) -> (Vec<gpusweep::analysis::summary::Summary>, String) {
    let mut spec = SweepSpec::analysed(
        parse_speeds("2216:2394.5:178.5").unwrap(),
        vec![[0.0; DIM]],
        Vec::new(),
        engine,
        (200, 3200),
        out.to_path_buf(),
        true,
    );
    spec.max_transient_revs = max_transient_revs;
    let o = run_sweep(&Config::preset(), &spec, vec!["gpusweep".into()]).unwrap();
    (o.summaries, o.context.unwrap_or_default())
}

/// What `two_slow_speeds` must give: with room, both continue past 500 revolutions, settle and
/// are period-1 (the 2394.5 rad/s set under 0.2 μm across); without, both are flagged.
pub fn check_two_slow_speeds(engine: EngineSpec) {
    let dir = tempfile::tempdir().unwrap();
    let (rows, context) = two_slow_speeds(engine, 4000, &dir.path().join("room"));
    for r in &rows {
        let s = r.settling.expect("every analysed row is judged");
        println!(
            "{} rad/s: {} after {} revolutions ({}, drift {:.3e} m, decay {:.0} revolutions)",
            r.omega,
            r.motion.label(),
            s.transient_revs,
            s.evidence.verdict.label(),
            s.drift_m,
            s.evidence.decay_revs
        );
        assert!(s.transient_revs > 500, "{} rad/s did not continue", r.omega);
        assert!(s.settled(), "{} rad/s: {:?}", r.omega, s);
        assert_eq!(r.motion, Motion::Periodic(1), "{} rad/s", r.omega);
    }
    assert!(rows[1].x_p().size() < 0.2e-6, "{:?}", rows[1].x_p());
    assert!(
        context.contains("2 of 2 instances had not settled after 500"),
        "{context}"
    );
    let (rows, context) = two_slow_speeds(engine, 500, &dir.path().join("none"));
    for r in &rows {
        let s = r.settling.unwrap();
        assert_eq!(s.transient_revs, 500);
        assert!(!s.settled(), "{} rad/s: {:?}", r.omega, s);
        assert_ne!(s.evidence.verdict, Verdict::Settled);
    }
    assert!(
        context.contains("2 of 2 instances had still not settled"),
        "{context}"
    );
}
