//! The WGSL kernel against its CPU twin and the adaptive reference, on whatever Vulkan adapter
//! exists (lavapipe in CI). Without an adapter these tests skip with a notice, except under
//! CI=true, where a missing adapter is a failure.

use gpusweep::analysis::compare::{attractor_distance, max_pointwise};
use gpusweep::engine::backend::Engine;
use gpusweep::engine::gpu::device::Gpu;
use gpusweep::engine::gpu::engine::GpuEngine;
use gpusweep::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::integrate::reference::{self, Tolerances};
use gpusweep::model::config::Config;
use gpusweep::model::equations::{DIM, XP};
use std::sync::atomic::AtomicU64;

fn gpu(need_f64: bool) -> Option<Gpu> {
    match Gpu::open(need_f64) {
        Ok(g) => {
            eprintln!("GPU test on {}", g.describe());
            Some(g)
        }
        Err(e) => {
            if std::env::var("CI").as_deref() == Ok("true") && !need_f64 {
                panic!("CI=true but no GPU adapter: {e}");
            }
            eprintln!("NOTICE: GPU test skipped: {e}");
            None
        }
    }
}

fn inst(cfg: &Config, omega: f64) -> Instance {
    Instance::new(cfg, omega, 0, [0.0; DIM])
}

fn run_gpu(g: Gpu, p: Precision, sched: Schedule, insts: &[Instance]) -> Vec<InstanceResult> {
    let mut e = GpuEngine::new(g, p, sched, "test".into()).unwrap();
    e.run_chunk(insts, &AtomicU64::new(0)).unwrap()
}

fn xp(r: &InstanceResult) -> Vec<f64> {
    r.samples.iter().map(|s| s[XP]).collect()
}

#[test]
fn f32_kernel_matches_its_cpu_twin() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 256, transient_revs: 10, record_revs: 50 };
    let insts: Vec<Instance> = [1800.0, 2060.0, 2400.0].iter().map(|&w| inst(&cfg, w)).collect();
    let res = run_gpu(g, Precision::F32, sched, &insts);
    for (i, r) in insts.iter().zip(&res) {
        let twin = fixed::run_scalar::<f32>(i, sched);
        assert!(r.status.is_ok() && r.samples.len() == 50);
        // Displacements and velocities judged against their own scale, in f32 ulps (2^-23).
        let mut worst: f64 = 0.0;
        for (range, name) in [(0..6, "displacement"), (6..12, "velocity")] {
            let scale = twin.samples.iter().flat_map(|s| s[range.clone()].iter().map(|v| v.abs())).fold(0.0, f64::max);
            let diff = r
                .samples
                .iter()
                .zip(&twin.samples)
                .flat_map(|(a, b)| range.clone().map(move |c| (a[c] - b[c]).abs()))
                .fold(0.0, f64::max);
            let ulps = diff / (scale * f32::EPSILON as f64);
            println!("ω {} rad/s: {name} max diff {diff:.3e} (scale {scale:.3e}) = {ulps:.1} f32 ulps of scale", i.omega);
            worst = worst.max(ulps);
        }
        assert!(worst < 64.0, "ω {}: {worst} ulps", i.omega);
        assert_loads_match(r, &twin, 1e-5, 2e-3);
    }
}

/// The kernel's bearing loads against the CPU twin's: peaks and mean forces within `rel` of the
/// peak force, loaded-ball means and contact-loss fractions within `count` (a ball whose
/// penetration is a rounding error from zero may count on one side only).
fn assert_loads_match(gpu: &InstanceResult, twin: &InstanceResult, rel: f64, count: f64) {
    let (a, b) = (gpu.loads.expect("gpu loads"), twin.loads.expect("twin loads"));
    assert_eq!(a.instants, b.instants);
    for (p, q) in a.bearings.iter().zip(&b.bearings) {
        let scale = q.peak_force_n;
        let d = [p.peak_force_n - q.peak_force_n, p.peak_ball_n - q.peak_ball_n, p.mean_force_n.0 - q.mean_force_n.0, p.mean_force_n.1 - q.mean_force_n.1]
            .map(|v| v.abs() / scale);
        let (dn, dl) = ((p.mean_loaded - q.mean_loaded).abs(), (p.contact_loss - q.contact_loss).abs());
        println!("  loads: peak {:.3} N, ball {:.3} N, loaded {:.4}, loss {:.4}; rel diffs {}, counts {dn:.1e} {dl:.1e}", q.peak_force_n, q.peak_ball_n, q.mean_loaded, q.contact_loss, d.map(|v| format!("{v:.1e}")).join(" "));
        assert!(d.iter().all(|v| *v <= rel) && dn <= count && dl <= count, "{p:?} vs {q:?}");
    }
}

#[test]
fn f32_kernel_agrees_with_adaptive_reference() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 256, transient_revs: 300, record_revs: 100 };
    let insts = vec![inst(&cfg, 2060.0), inst(&cfg, 2200.0)];
    let res = run_gpu(g, Precision::F32, sched, &insts);
    let tol = Tolerances { rtol: 1e-11, atol: 1e-16, max_steps_per_rev: 200_000 };
    for (i, r) in insts.iter().zip(&res) {
        let reference = reference::integrate_instance(i, sched, tol, &AtomicU64::new(0));
        let d = max_pointwise(&xp(r), &xp(&reference));
        println!("GPU f32 vs DOP853 (rtol 1e-11) at {} rad/s: max |Δx_p| = {:.3} nm", i.omega, d * 1e9);
        assert!(d < 20e-9, "{d:e} m");
    }
}

#[test]
fn f64_kernel_matches_twin_and_reference() {
    let Some(g) = gpu(true) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 256, transient_revs: 300, record_revs: 100 };
    let insts = vec![inst(&cfg, 2060.0), inst(&cfg, 2200.0)];
    let res = run_gpu(g, Precision::F64, sched, &insts);
    let tol = Tolerances { rtol: 1e-11, atol: 1e-16, max_steps_per_rev: 200_000 };
    for (i, r) in insts.iter().zip(&res) {
        let twin = fixed::run_scalar::<f64>(i, sched);
        let dt = max_pointwise(&xp(r), &xp(&twin));
        let reference = reference::integrate_instance(i, sched, tol, &AtomicU64::new(0));
        let d = max_pointwise(&xp(r), &xp(&reference));
        println!("GPU f64 at {} rad/s: vs CPU twin {:.3e} m, vs DOP853 {:.4} nm", i.omega, dt, d * 1e9);
        // The f64 kernel's phases come from host tables; garbage trig would show here at once.
        assert!(dt < 1e-15, "{dt:e}");
        assert!(d < 1e-9, "{d:e}");
        assert_loads_match(r, &twin, 1e-12, 0.0);
    }
}

#[test]
fn result_does_not_depend_on_chunking_or_order() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 64, transient_revs: 20, record_revs: 6 };
    let insts: Vec<Instance> = (0..70).map(|i| inst(&cfg, 1700.0 + 11.0 * i as f64)).collect();
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let whole = e.run_chunk(&insts, &AtomicU64::new(0)).unwrap();
    e.max_chunk = 16;
    e.steps_per_dispatch = 64 * 3 * 16; // several dispatches per revolution window
    let mut rev = insts.clone();
    rev.reverse();
    let mut parts = e.run_chunk(&rev, &AtomicU64::new(0)).unwrap();
    parts.reverse();
    assert_eq!(whole, parts);
}

#[test]
fn gpu_sweep_matches_cpu_sweep() {
    // Pointwise for every speed where the motion is regular; by attractor where the CPU path is
    // itself sensitive (its samples move by more than 20 nm when the step is halved).
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 256, transient_revs: 300, record_revs: 60 };
    let insts: Vec<Instance> = (0..17).map(|i| inst(&cfg, 1700.0 + 50.0 * i as f64)).collect();
    let gpu_res = run_gpu(g, Precision::F32, sched, &insts);
    let p = AtomicU64::new(0);
    let cpu = fixed::run::<f64>(&insts, sched, &p);
    let cpu_fine = fixed::run::<f64>(&insts, Schedule { steps_per_rev: 512, ..sched }, &p);
    for i in 0..insts.len() {
        let (a, b) = (xp(&gpu_res[i]), xp(&cpu[i]));
        let sensitive = max_pointwise(&b, &xp(&cpu_fine[i])) > 20e-9;
        if sensitive {
            let d = attractor_distance(&a, &b);
            println!("{} rad/s sensitive: bbox {:.2e} m, W1 {:.2e} m of extent {:.2e} m", insts[i].omega, d.bbox, d.wasserstein, d.extent);
            assert!(d.bbox < 0.05 * d.extent && d.wasserstein < 0.05 * d.extent);
        } else {
            let d = max_pointwise(&a, &b);
            println!("{} rad/s: max |Δx_p| GPU f32 vs CPU f64 = {:.3} nm", insts[i].omega, d * 1e9);
            assert!(d < 20e-9);
        }
    }
}

#[test]
fn lyapunov_exponent_on_gpu_matches_cpu() {
    use gpusweep::analysis::summary::{AnalysisSettings, analyze_chunk};
    use gpusweep::engine::cpu::CpuEngine;
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule { steps_per_rev: 256, transient_revs: 300, record_revs: 40 };
    let insts: Vec<Instance> = [1800.0, 2060.0, 2400.0].iter().map(|&w| inst(&cfg, w)).collect();
    let set = AnalysisSettings::for_precision(Precision::F32, 200);
    let p = AtomicU64::new(0);
    let mut gpu_e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let gres = gpu_e.run_chunk(&insts, &p).unwrap();
    let gsum = analyze_chunk(&mut gpu_e, &insts, &gres, sched.total_revs(), &set, &p).unwrap();
    let tol = Tolerances { rtol: 1e-10, atol: 1e-15, max_steps_per_rev: 100_000 };
    let mut cpu_e = CpuEngine { method: gpusweep::engine::backend::Method::Rk4, precision: Precision::F32, sched, tol, reason: String::new() };
    let cres = cpu_e.run_chunk(&insts, &p).unwrap();
    let csum = analyze_chunk(&mut cpu_e, &insts, &cres, sched.total_revs(), &set, &p).unwrap();
    for (g, c) in gsum.iter().zip(&csum) {
        let t = std::f64::consts::TAU / g.omega;
        let (lg, lc) = (g.lyapunov.unwrap(), c.lyapunov.unwrap());
        let (a, b) = (lg.per_second(t), lc.per_second(t));
        let se = (lg.std_err.powi(2) + lc.std_err.powi(2)).sqrt() / t;
        println!("{} rad/s: λ1 GPU {a:.3} 1/s, CPU {b:.3} 1/s (combined std err {se:.3}); {} vs {}", g.omega, g.motion.label(), c.motion.label());
        assert!((a - b).abs() < (4.0 * se).max(1.0), "{a} vs {b}");
        assert_eq!(g.motion, c.motion);
    }
}

#[test]
fn basin_labels_on_gpu_match_cpu() {
    // 2400 rad/s: the small VC-modulated torus and the large whirl coexist. Same grid, same
    // schedule, f32 on both: the labels may differ only next to the basin boundary.
    use gpusweep::cli::values::parse_axis;
    use gpusweep::commands::basin::{BasinSpec, run_basin};
    use gpusweep::commands::spec::{SpeedGrid, SweepSpec};
    use gpusweep::engine::backend::{BackendChoice, EngineSpec, Method};
    if gpu(false).is_none() {
        return;
    }
    let cfg = Config::preset();
    let dir = tempfile::tempdir().unwrap();
    let run = |backend: BackendChoice, sub: &str| {
        let sched = Schedule { steps_per_rev: 256, transient_revs: 300, record_revs: 32 };
        let engine = EngineSpec { backend, method: Method::Rk4, precision: Some(Precision::F32), sched, tol: Tolerances::DEFAULT };
        let sweep = SweepSpec::analysed(SpeedGrid::single(2400.0), vec![[0.0; DIM]], Vec::new(), engine, (20, 3200), dir.path().join(sub), true);
        let x = parse_axis("--x", "x_p=-80e-6..20e-6:12").unwrap();
        let y = parse_axis("--y", "y_p=-60e-6..40e-6:12").unwrap();
        run_basin(&cfg, &BasinSpec::new(sweep, x, y).unwrap()).unwrap()
    };
    let g = run(BackendChoice::Gpu, "gpu");
    let c = run(BackendChoice::Cpu, "cpu");
    assert_eq!(g.attractors.len(), 2, "{:?}", g.attractors);
    assert_eq!(c.attractors.len(), 2);
    let differ = g.labels.iter().zip(&c.labels).filter(|(a, b)| a != b).count();
    let boundary = g.boundary_fractions[0].1 * 144.0;
    println!(
        "basin 12×12 at 2400 rad/s: shares GPU {:?} CPU {:?}; {differ} labels differ, {boundary:.0} boundary points",
        g.attractors.iter().map(|a| a.share).collect::<Vec<_>>(),
        c.attractors.iter().map(|a| a.share).collect::<Vec<_>>()
    );
    assert!(differ as f64 <= 0.1 * boundary.max(1.0), "{differ} labels differ");
}
