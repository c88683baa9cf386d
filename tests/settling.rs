//! Settling (analysis::settle, commands::settling) on the CPU engine: a record that has not
//! settled continues until it has, one that cannot by --max-transient-revs is flagged, and an
//! orbit's verdict is the sweep's at the same speed.

use crate::settling_check::{check_two_slow_speeds, default_engine};
use gpusweep::cli::values::parse_speeds;
use gpusweep::commands::orbit::{OrbitSpec, SpectrumBackend, run_orbit};
use gpusweep::commands::spec::SweepSpec;
use gpusweep::commands::sweep::run_sweep;
use gpusweep::engine::backend::BackendChoice;
use gpusweep::integrate::ensemble::Precision;
use gpusweep::model::config::Config;
use gpusweep::model::equations::DIM;
use std::path::Path;

#[test]
fn a_record_that_has_not_settled_continues_and_one_that_cannot_is_flagged() {
    check_two_slow_speeds(default_engine(BackendChoice::Cpu, Precision::F64));
}

#[test]
fn an_orbit_agrees_with_the_sweep_it_drills_into_at_twenty_speeds() {
    let cfg = Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-like.toml"))
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let engine = default_engine(BackendChoice::Cpu, Precision::F64);
    let spec = SweepSpec::analysed(
        parse_speeds("1700:2460:40").unwrap(),
        vec![[0.0; DIM]],
        Vec::new(),
        engine,
        (200, 3200),
        dir.path().join("sweep"),
        true,
    );
    let sweep = run_sweep(&cfg, &spec, vec!["gpusweep".into()]).unwrap();
    assert_eq!(sweep.summaries.len(), 20);
    // The orbits on two threads (each is independent, about a second of CPU).
    let orbit_of = |i: usize, omega: f64| {
        run_orbit(
            &cfg,
            &OrbitSpec {
                omega,
                ic: [0.0; DIM],
                sched: engine.sched,
                dense_revs: 1,
                plot_revs: 1,
                spectrum_db: true,
                lyapunov_revs: 200,
                lyapunov_max_revs: 3200,
                max_transient_revs: spec.max_transient_revs,
                lyapunov_spectrum: 0,
                spectrum_backend: SpectrumBackend::Cpu,
                gpu_api: Default::default(),
                out: dir.path().join(format!("orbit-{i}")),
                force: false,
                reads: Vec::new(),
                quiet: true,
            },
        )
        .unwrap()
    };
    let rows = &sweep.summaries;
    let orbits: Vec<_> = std::thread::scope(|s| {
        let halves: Vec<_> = [0..10, 10..20]
            .into_iter()
            .map(|r| s.spawn(|| r.map(|i| orbit_of(i, rows[i].omega)).collect::<Vec<_>>()))
            .collect();
        halves.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let mut differ = Vec::new();
    for (row, orbit) in rows.iter().zip(orbits) {
        let s = row.settling.unwrap();
        let a = (
            row.motion.label(),
            row.pieces,
            s.transient_revs,
            s.settled(),
        );
        let b = (
            orbit.motion,
            orbit.pieces,
            orbit.transient_revs,
            orbit.settled,
        );
        if a != b {
            differ.push(format!("{} rad/s: sweep {a:?}, orbit {b:?}", row.omega));
        }
    }
    assert!(differ.is_empty(), "{differ:#?}");
}
