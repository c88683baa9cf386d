//! Basins that stop early (commands::basin_points): a point started on an attractor stops at the
//! first chance with its label, the labels of a basin equal its full-length labels but on the
//! basin boundary, and an attractor first reached after another was confirmed is still
//! confirmed by a point at full length. At 2400 rad/s on the default preset, where the small
//! forced orbit (period-1) and the whirl (quasi-periodic) coexist. (tests/long_runs.rs resumes
//! and merges early-stopped basins.)

use gpusweep::cli::values::parse_axis;
use gpusweep::commands::basin::{BasinRecord, BasinSpec, run_basin};
use gpusweep::commands::basin_points::SETTLE_RETURNS;
use gpusweep::commands::spec::{SpeedGrid, SweepSpec};
use gpusweep::engine::backend::{BackendChoice, Engine, EngineSpec, Method};
use gpusweep::engine::cpu::CpuEngine;
use gpusweep::integrate::ensemble::{Instance, Precision, Schedule};
use gpusweep::integrate::reference::Tolerances;
use gpusweep::model::config::Config;
use gpusweep::model::equations::{DIM, State};
use std::path::Path;
use std::sync::atomic::AtomicU64;

const OMEGA: f64 = 2400.0;

/// The basin command's default schedule (300 transient, 64 recorded revolutions).
const SCHED: Schedule = Schedule {
    steps_per_rev: 256,
    transient_revs: 300,
    record_revs: 64,
};

fn basin(base: State<f64>, x: &str, y: &str, early: bool, out: &Path) -> BasinRecord {
    let engine = EngineSpec {
        backend: BackendChoice::Cpu,
        method: Method::Rk4,
        precision: Some(Precision::F64),
        sched: SCHED,
        tol: Tolerances::DEFAULT,
        dispatch_steps: None,
        devices: None,
        gpu_api: Default::default(),
    };
    let sweep = SweepSpec::analysed(
        SpeedGrid::single(OMEGA),
        vec![base],
        Vec::new(),
        engine,
        (100, 3200),
        out.to_path_buf(),
        true,
    );
    let (x, y) = (parse_axis("--x", x).unwrap(), parse_axis("--y", y).unwrap());
    let spec = BasinSpec {
        early_stop: early,
        ..BasinSpec::new(sweep, x, y).unwrap()
    };
    run_basin(&Config::preset(), &spec).unwrap()
}

/// Grid points whose label differs between `a` and `b` and that have no differently labelled
/// 8-neighbour in `b`: differences off the basin boundary.
fn off_boundary(a: &BasinRecord, b: &BasinRecord) -> Vec<usize> {
    let (nx, ny) = (b.nx as i64, b.ny as i64);
    (0..a.labels.len())
        .filter(|&k| a.labels[k] != b.labels[k])
        .filter(|&k| {
            let (i, j) = (k as i64 % nx, k as i64 / nx);
            let mut near = (-1..=1).flat_map(|di| (-1..=1).map(move |dj| (i + di, j + dj)));
            !near.any(|(p, q)| {
                (0..nx).contains(&p)
                    && (0..ny).contains(&q)
                    && b.labels[(q * nx + p) as usize] != b.labels[k]
            })
        })
        .collect()
}

#[test]
fn points_started_on_a_known_attractor_stop_at_the_first_chance_with_its_label() {
    // The whirl's state after 400 revolutions from rest (from rest the rotor whirls at this
    // speed); a 4 × 4 grid within 1 nm of it.
    let mut e = CpuEngine::rk4_f64(
        Schedule {
            transient_revs: 400,
            record_revs: 1,
            ..SCHED
        },
        "test",
    );
    let cfg = Config::preset();
    let rest = Instance::new(&cfg, OMEGA, 0, [0.0; DIM]);
    let on = *e.run_chunk(&[rest], &AtomicU64::new(0)).unwrap()[0]
        .samples
        .last()
        .unwrap();
    let (xp, yp) = (on[2], on[3]);
    let (x, y) = (
        format!("x_p={}..{}:4", xp - 1e-9, xp + 1e-9),
        format!("y_p={}..{}:4", yp - 1e-9, yp + 1e-9),
    );
    let dir = tempfile::tempdir().unwrap();
    let r = basin(on, &x, &y, true, &dir.path().join("early"));
    // One point confirms the attractor at full length; the other 15 stop as soon as they hold
    // SETTLE_RETURNS returns, all on it.
    assert_eq!(r.attractors.len(), 1, "{:?}", r.attractors);
    assert_eq!(r.attractors[0].motion, "quasi-periodic");
    assert_eq!(r.attractors[0].ics, 16);
    let e = &r.early_stop;
    assert!(e.enabled);
    assert_eq!((e.points_full_length, e.points_stopped), (1, 15), "{e:?}");
    let stops: Vec<u64> = r.stop_revs.iter().flatten().copied().collect();
    assert_eq!(stops, vec![SETTLE_RETURNS as u64; 15]);
    assert_eq!(e.mean_stop_rev, Some(SETTLE_RETURNS as f64));
    assert!(r.labels.iter().all(|&l| l == 0));
    // The work done: the windows and one full-length point, far below 16 at full length.
    assert!(
        e.revs_in_windows + e.revs_full_length < e.revs_all_full_length / 2,
        "{e:?}"
    );
}

#[test]
fn early_stopped_labels_equal_full_length_labels_but_on_the_boundary() {
    // The README's basin region on a 20 × 16 grid: both attractors, a boundary across it.
    let (x, y) = ("x_p=-80e-6..20e-6:20", "y_p=-60e-6..40e-6:16");
    let dir = tempfile::tempdir().unwrap();
    let early = basin([0.0; DIM], x, y, true, &dir.path().join("early"));
    let full = basin([0.0; DIM], x, y, false, &dir.path().join("full"));
    let n = early.labels.len();
    assert_eq!(full.labels.len(), n);
    assert_eq!(early.attractors.len(), 2, "{:?}", early.attractors);
    assert_eq!(full.attractors.len(), 2, "{:?}", full.attractors);
    for (a, b) in early.attractors.iter().zip(&full.attractors) {
        assert_eq!(a.motion, b.motion);
    }
    let differ = (0..n)
        .filter(|&k| early.labels[k] != full.labels[k])
        .count();
    assert!(differ * 200 <= n, "{differ} of {n} labels differ");
    assert!(
        off_boundary(&early, &full).is_empty(),
        "labels differ off the boundary at {:?}",
        off_boundary(&early, &full)
    );
    // Most points stopped early, well inside the transient; the full-length run stopped none.
    let e = &early.early_stop;
    assert_eq!(e.points_stopped + e.points_full_length, n as u64);
    assert!(e.points_stopped as usize * 10 >= n * 9, "{e:?}");
    assert!(e.mean_stop_rev.unwrap() < SCHED.transient_revs as f64 / 2.0);
    assert!(!full.early_stop.enabled);
    assert_eq!(full.early_stop.points_stopped, 0);
    assert!(full.stop_revs.iter().all(Option::is_none));
}

#[test]
fn an_attractor_reached_after_another_was_confirmed_is_confirmed_at_full_length() {
    // On this grid the whirl recurs first (its points are confirmed within 64 revolutions) and
    // the small orbit only later: its points must not stop on the whirl, and one of them runs at
    // full length to confirm it, with the class and λ1 of a full-length run.
    let (x, y) = ("x_p=-60e-6..0:12", "y_p=-40e-6..20e-6:8");
    let dir = tempfile::tempdir().unwrap();
    let early = basin([0.0; DIM], x, y, true, &dir.path().join("early"));
    let full = basin([0.0; DIM], x, y, false, &dir.path().join("full"));
    assert_eq!(early.attractors.len(), 2, "{:?}", early.attractors);
    let (small, whirl) = (&early.attractors[0], &early.attractors[1]);
    assert_eq!(
        (small.motion.as_str(), whirl.motion.as_str()),
        ("period-1", "quasi-periodic")
    );
    let first_stop = |label: usize| {
        (0..early.labels.len())
            .filter(|&k| early.labels[k] == label)
            .filter_map(|k| early.stop_revs[k])
            .min()
    };
    let (s, w) = (first_stop(0).unwrap(), first_stop(1).unwrap());
    assert!(
        s > w,
        "the small orbit's first stop {s} is not after the whirl's {w}"
    );
    let small_full = (0..early.labels.len())
        .filter(|&k| early.labels[k] == 0 && early.stop_revs[k].is_none())
        .count();
    assert!(
        small_full >= 1,
        "no point of the small orbit ran at full length"
    );
    assert!(off_boundary(&early, &full).is_empty());
    let (a, b) = (&full.attractors[0], small);
    assert_eq!(a.motion, b.motion);
    assert!(b.lyapunov_1_s.is_finite() && b.lyapunov_1_s < 0.0, "{b:?}");
    assert!((a.lyapunov_1_s - b.lyapunov_1_s).abs() < 0.1 * a.lyapunov_1_s.abs());
}
