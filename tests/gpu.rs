//! The WGSL kernel against its CPU twin and the adaptive reference, on the first adapter the
//! APIs under test offer (lavapipe through Vulkan in CI, then llvmpipe through GL with
//! WGPU_BACKEND=gl, where the f64 tests skip: GL has no f64). Without an adapter these tests skip
//! with a notice, except under a non-empty CI, where a missing adapter is a failure
//! (tests/common/mod.rs).

mod common;

use common::compare::{attractor_distance, max_pointwise};
use common::{gpu, gpu_precisions};
use gpusweep::engine::backend::Engine;
use gpusweep::engine::gpu::device::Gpu;
use gpusweep::engine::gpu::engine::GpuEngine;
use gpusweep::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Status};
use gpusweep::integrate::fixed;
use gpusweep::integrate::reference::{self, Tolerances};
use gpusweep::model::config::Config;
use gpusweep::model::equations::{DIM, XP};
use std::sync::atomic::AtomicU64;

fn inst(cfg: &Config, omega: f64) -> Instance {
    Instance::new(cfg, omega, 0, [0.0; DIM])
}

fn run_gpu(g: Gpu, p: Precision, sched: Schedule, insts: &[Instance]) -> Vec<InstanceResult> {
    let mut e = GpuEngine::new(g, p, sched, "test".into()).unwrap();
    e.run_chunk(insts, &AtomicU64::new(0)).unwrap()
}

/// Runs `insts` on `e` with schedule `sched` and `dispatch` RK4 steps per invocation per
/// dispatch (None: automatic).
fn run_windows(
    e: &mut GpuEngine,
    sched: Schedule,
    insts: &[Instance],
    dispatch: Option<u32>,
) -> Vec<InstanceResult> {
    (e.sched, e.dispatch_steps) = (sched, dispatch);
    e.run_chunk(insts, &AtomicU64::new(0)).unwrap()
}

/// The largest difference between a GPU f32 result and its CPU f32 twin, in f32 ulps of the
/// displacement or velocity scale (whichever is worse).
fn twin_ulps(r: &InstanceResult, twin: &InstanceResult) -> f64 {
    assert!(r.status.is_ok() && r.samples.len() == twin.samples.len());
    let mut worst: f64 = 0.0;
    for range in [0..6, 6..12] {
        let scale = twin
            .samples
            .iter()
            .flat_map(|s| s[range.clone()].iter().map(|v| v.abs()))
            .fold(0.0, f64::max);
        let diff = r
            .samples
            .iter()
            .zip(&twin.samples)
            .flat_map(|(a, b)| range.clone().map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0, f64::max);
        worst = worst.max(diff / (scale * f32::EPSILON as f64));
    }
    worst
}

fn xp(r: &InstanceResult) -> Vec<f64> {
    r.samples.iter().map(|s| s[XP]).collect()
}

#[test]
fn f32_kernel_matches_its_cpu_twin() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 10,
        record_revs: 50,
    };
    let insts: Vec<Instance> = [1800.0, 2060.0, 2400.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let res = run_gpu(g, Precision::F32, sched, &insts);
    for (i, r) in insts.iter().zip(&res) {
        let twin = fixed::run_scalar::<f32>(i, sched);
        assert!(r.status.is_ok() && r.samples.len() == 50);
        // Displacements and velocities judged against their own scale, in f32 ulps (2^-23).
        let mut worst: f64 = 0.0;
        for (range, name) in [(0..6, "displacement"), (6..12, "velocity")] {
            let scale = twin
                .samples
                .iter()
                .flat_map(|s| s[range.clone()].iter().map(|v| v.abs()))
                .fold(0.0, f64::max);
            let diff = r
                .samples
                .iter()
                .zip(&twin.samples)
                .flat_map(|(a, b)| range.clone().map(move |c| (a[c] - b[c]).abs()))
                .fold(0.0, f64::max);
            let ulps = diff / (scale * f32::EPSILON as f64);
            println!(
                "ω {} rad/s: {name} max diff {diff:.3e} (scale {scale:.3e}) = {ulps:.1} f32 ulps \
                    of scale",
                i.omega
            );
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
    let (a, b) = (
        gpu.loads.expect("gpu loads"),
        twin.loads.expect("twin loads"),
    );
    assert_eq!(a.instants, b.instants);
    for (p, q) in a.bearings.iter().zip(&b.bearings) {
        let scale = q.peak_force_n;
        let d = [
            p.peak_force_n - q.peak_force_n,
            p.peak_ball_n - q.peak_ball_n,
            p.mean_force_n.0 - q.mean_force_n.0,
            p.mean_force_n.1 - q.mean_force_n.1,
        ]
        .map(|v| v.abs() / scale);
        let (dn, dl) = (
            (p.mean_loaded - q.mean_loaded).abs(),
            (p.contact_loss - q.contact_loss).abs(),
        );
        println!(
            "  loads: peak {:.3} N, ball {:.3} N, loaded {:.4}, loss {:.4}; rel diffs {}, counts \
                {dn:.1e} {dl:.1e}",
            q.peak_force_n,
            q.peak_ball_n,
            q.mean_loaded,
            q.contact_loss,
            d.map(|v| format!("{v:.1e}")).join(" ")
        );
        assert!(
            d.iter().all(|v| *v <= rel) && dn <= count && dl <= count,
            "{p:?} vs {q:?}"
        );
    }
}

#[test]
fn f32_kernel_agrees_with_adaptive_reference() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 100,
    };
    let insts = vec![inst(&cfg, 2060.0), inst(&cfg, 2200.0)];
    let res = run_gpu(g, Precision::F32, sched, &insts);
    let tol = Tolerances {
        rtol: 1e-11,
        atol: 1e-16,
        max_steps_per_rev: 200_000,
    };
    for (i, r) in insts.iter().zip(&res) {
        let reference = reference::integrate_instance(i, sched, tol, &AtomicU64::new(0));
        let d = max_pointwise(&xp(r), &xp(&reference));
        println!(
            "GPU f32 vs DOP853 (rtol 1e-11) at {} rad/s: max |Δx_p| = {:.3} nm",
            i.omega,
            d * 1e9
        );
        // Measured 0.11 and 0.09 nm; 1 nm still catches a phase drift (an accumulated f32 time
        // moves the samples by tens of nm within these 400 revolutions).
        assert!(d < 1e-9, "{d:e} m");
    }
}

#[test]
fn f64_kernel_matches_twin_and_reference() {
    let Some(g) = gpu(true) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 100,
    };
    let insts = vec![inst(&cfg, 2060.0), inst(&cfg, 2200.0)];
    let res = run_gpu(g, Precision::F64, sched, &insts);
    let tol = Tolerances {
        rtol: 1e-11,
        atol: 1e-16,
        max_steps_per_rev: 200_000,
    };
    for (i, r) in insts.iter().zip(&res) {
        let twin = fixed::run_scalar::<f64>(i, sched);
        let dt = max_pointwise(&xp(r), &xp(&twin));
        let reference = reference::integrate_instance(i, sched, tol, &AtomicU64::new(0));
        let d = max_pointwise(&xp(r), &xp(&reference));
        println!(
            "GPU f64 at {} rad/s: vs CPU twin {:.3e} m, vs DOP853 {:.4} nm",
            i.omega,
            dt,
            d * 1e9
        );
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
    let sched = Schedule {
        steps_per_rev: 64,
        transient_revs: 20,
        record_revs: 6,
    };
    let insts: Vec<Instance> = (0..70)
        .map(|i| inst(&cfg, 1700.0 + 11.0 * i as f64))
        .collect();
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
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 60,
    };
    let insts: Vec<Instance> = (0..17)
        .map(|i| inst(&cfg, 1700.0 + 50.0 * i as f64))
        .collect();
    let gpu_res = run_gpu(g, Precision::F32, sched, &insts);
    let p = AtomicU64::new(0);
    let cpu = fixed::run::<f64>(&insts, sched, &p);
    let cpu_fine = fixed::run::<f64>(
        &insts,
        Schedule {
            steps_per_rev: 512,
            ..sched
        },
        &p,
    );
    for i in 0..insts.len() {
        let (a, b) = (xp(&gpu_res[i]), xp(&cpu[i]));
        let sensitive = max_pointwise(&b, &xp(&cpu_fine[i])) > 20e-9;
        if sensitive {
            let d = attractor_distance(&a, &b);
            println!(
                "{} rad/s sensitive: bbox {:.2e} m, W1 {:.2e} m of extent {:.2e} m",
                insts[i].omega, d.bbox, d.wasserstein, d.extent
            );
            assert!(d.bbox < 0.05 * d.extent && d.wasserstein < 0.05 * d.extent);
        } else {
            let d = max_pointwise(&a, &b);
            println!(
                "{} rad/s: max |Δx_p| GPU f32 vs CPU f64 = {:.3} nm",
                insts[i].omega,
                d * 1e9
            );
            assert!(d < 20e-9);
        }
    }
}

#[test]
fn every_gpu_api_on_this_machine_gives_the_samples_of_the_cpu_path() {
    // The one WGSL kernel through each API wgpu reaches here (SPIR-V for Vulkan, GLSL for GL,
    // MSL for Metal, HLSL for DX12), f32, against the CPU f64 path at speeds where the motion is
    // regular (period-1 below 2100 rad/s), and against each other. CI installs lavapipe and
    // llvmpipe's EGL: there both Vulkan and GL must run.
    use gpusweep::engine::gpu::device::GpuApi;
    let apis: Vec<GpuApi> = [GpuApi::Vulkan, GpuApi::Metal, GpuApi::Dx12, GpuApi::Gl]
        .into_iter()
        .filter(|a| Gpu::best(*a, false).is_ok())
        .collect();
    if apis.len() < 2 {
        assert!(
            !common::ci(),
            "CI is set but only {apis:?} offer an adapter"
        );
        eprintln!("NOTICE: cross-API test skipped: only {apis:?} offer an adapter");
        return;
    }
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 200,
        record_revs: 20,
    };
    let insts: Vec<Instance> = (0..5)
        .map(|i| inst(&cfg, 1700.0 + 100.0 * i as f64))
        .collect();
    let cpu = fixed::run::<f64>(&insts, sched, &AtomicU64::new(0));
    let mut first: Option<(GpuApi, Vec<InstanceResult>)> = None;
    for api in apis {
        let g = Gpu::open_on(api, false).unwrap();
        let asked = match api {
            GpuApi::Vulkan => wgpu::Backend::Vulkan,
            GpuApi::Metal => wgpu::Backend::Metal,
            GpuApi::Dx12 => wgpu::Backend::Dx12,
            _ => wgpu::Backend::Gl,
        };
        assert_eq!(
            g.info.backend, asked,
            "{api:?} opened an adapter of another API"
        );
        let name = g.describe();
        let res = run_gpu(g, Precision::F32, sched, &insts);
        let worst = (0..insts.len())
            .map(|i| max_pointwise(&xp(&res[i]), &xp(&cpu[i])))
            .fold(0.0, f64::max);
        println!(
            "{api:?} on {name}: max |Δx_p| from the CPU f64 path {:.3} nm",
            worst * 1e9
        );
        assert!(worst < 20e-9, "{api:?}: {worst}");
        match &first {
            None => first = Some((api, res)),
            Some((a0, r0)) => {
                let d = (0..insts.len())
                    .map(|i| max_pointwise(&xp(&res[i]), &xp(&r0[i])))
                    .fold(0.0, f64::max);
                println!("  {api:?} against {a0:?}: max |Δx_p| {:.3} nm", d * 1e9);
                assert!(d < 20e-9, "{api:?} vs {a0:?}: {d}");
            }
        }
    }
}

#[test]
fn lyapunov_exponent_on_gpu_matches_cpu() {
    use gpusweep::analysis::summary::{AnalysisSettings, analyze_chunk};
    use gpusweep::engine::cpu::CpuEngine;
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 40,
    };
    let insts: Vec<Instance> = [1800.0, 2060.0, 2400.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let set = AnalysisSettings::for_precision(Precision::F32, 200);
    let p = AtomicU64::new(0);
    let mut gpu_e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let gres = gpu_e.run_chunk(&insts, &p).unwrap();
    let gsum = analyze_chunk(&mut gpu_e, &insts, &gres, sched.total_revs(), &set, &p).unwrap();
    let tol = Tolerances {
        rtol: 1e-10,
        atol: 1e-15,
        max_steps_per_rev: 100_000,
    };
    let mut cpu_e = CpuEngine {
        method: gpusweep::engine::backend::Method::Rk4,
        precision: Precision::F32,
        sched,
        tol,
        reason: String::new(),
    };
    let cres = cpu_e.run_chunk(&insts, &p).unwrap();
    let csum = analyze_chunk(&mut cpu_e, &insts, &cres, sched.total_revs(), &set, &p).unwrap();
    for (g, c) in gsum.iter().zip(&csum) {
        let t = std::f64::consts::TAU / g.omega;
        let (lg, lc) = (g.lyapunov.unwrap(), c.lyapunov.unwrap());
        let (a, b) = (lg.per_second(t), lc.per_second(t));
        let se = (lg.std_err.powi(2) + lc.std_err.powi(2)).sqrt() / t;
        println!(
            "{} rad/s: λ1 GPU {a:.3} 1/s, CPU {b:.3} 1/s (combined std err {se:.3}); {} vs {}",
            g.omega,
            g.motion.label(),
            c.motion.label()
        );
        // The two compute one estimator on trajectories within f32 rounding of each other
        // (twin test above), so they agree far inside the scatter of the block means (se):
        // measured on lavapipe 0.03–0.15 se, 0.09–0.37 1/s.
        assert!(
            (a - b).abs() < 0.3 * se,
            "{} rad/s: λ1 {a} vs {b} 1/s, se {se}",
            g.omega
        );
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
        let sched = Schedule {
            steps_per_rev: 256,
            transient_revs: 300,
            record_revs: 32,
        };
        let engine = EngineSpec {
            backend,
            method: Method::Rk4,
            precision: Some(Precision::F32),
            sched,
            tol: Tolerances::DEFAULT,
            dispatch_steps: None,
            devices: None,
            gpu_api: Default::default(),
        };
        let sweep = SweepSpec::analysed(
            SpeedGrid::single(2400.0),
            vec![[0.0; DIM]],
            Vec::new(),
            engine,
            (20, 3200),
            dir.path().join(sub),
            true,
        );
        let x = parse_axis("--x", "x_p=-80e-6..20e-6:12").unwrap();
        let y = parse_axis("--y", "y_p=-60e-6..40e-6:12").unwrap();
        run_basin(&cfg, &BasinSpec::new(sweep, x, y).unwrap()).unwrap()
    };
    let g = run(BackendChoice::Gpu, "gpu");
    let c = run(BackendChoice::Cpu, "cpu");
    assert_eq!(g.attractors.len(), 2, "{:?}", g.attractors);
    assert_eq!(c.attractors.len(), 2);
    let differ = g
        .labels
        .iter()
        .zip(&c.labels)
        .filter(|(a, b)| a != b)
        .count();
    let boundary = g.boundary_fractions[0].1 * 144.0;
    println!(
        "basin 12×12 at 2400 rad/s: shares GPU {:?} CPU {:?}; {differ} labels differ, \
            {boundary:.0} boundary points",
        g.attractors.iter().map(|a| a.share).collect::<Vec<_>>(),
        c.attractors.iter().map(|a| a.share).collect::<Vec<_>>()
    );
    assert!(
        differ as f64 <= 0.1 * boundary.max(1.0),
        "{differ} labels differ"
    );
}

#[test]
fn dispatch_windows_of_any_length_give_identical_results() {
    // The state stays on the device between dispatches and every step's phases come from its
    // global index, so windows shorter than a revolution, not dividing it, or of one step must
    // reproduce the default windows bit for bit: samples, statuses and bearing loads.
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let insts: Vec<Instance> = [1800.0, 2060.0, 2400.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 3,
        record_revs: 4,
    };
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let reference = run_windows(&mut e, sched, &insts, None);
    for w in [37, 100, 256, 300] {
        assert_eq!(
            run_windows(&mut e, sched, &insts, Some(w)),
            reference,
            "--dispatch-steps {w}"
        );
    }
    let short = Schedule {
        transient_revs: 1,
        record_revs: 2,
        ..sched
    };
    let one = run_windows(&mut e, short, &insts, Some(1));
    assert_eq!(
        one,
        run_windows(&mut e, short, &insts, None),
        "--dispatch-steps 1"
    );
    assert!(
        one.iter()
            .all(|r| r.samples.len() == 2 && r.loads.is_some())
    );
}

#[test]
fn a_diverging_instance_is_flagged_and_leaves_its_neighbours_alone() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 5,
        record_revs: 5,
    };
    let good: Vec<Instance> = [1900.0, 2000.0, 2100.0, 2200.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    // A contact 10^12 times stiffer than the preset's: RK4 at 256 steps/rev explodes within
    // the first revolutions of contact.
    let mut bad = inst(&cfg, 2050.0);
    bad.params.k_b *= 1e12;
    let mut mixed = good.clone();
    mixed.insert(2, bad);
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let res = run_windows(&mut e, sched, &mixed, None);
    let alone = run_windows(&mut e, sched, &good, None);
    match res[2].status {
        Status::Diverged { rev } => println!("diverged instance flagged in revolution {rev}"),
        s => panic!("expected divergence, got {s:?}"),
    }
    assert!(
        res[2].samples.is_empty() && res[2].loads.is_none(),
        "a failed instance reports no numbers"
    );
    let neighbours: Vec<InstanceResult> = res
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 2)
        .map(|(_, r)| r.clone())
        .collect();
    assert_eq!(neighbours, alone, "the neighbours must not notice");
}

#[test]
fn cage_phase_per_lane_parameters_and_ball_counts_match_the_twin() {
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 10,
        record_revs: 20,
    };
    let mut insts = Vec::new();
    // A carried cage phase, as continuation starts a speed from the previous one's end.
    let mut a = inst(&cfg, 2060.0);
    a.cage_phase0 = 1.234;
    insts.push(a);
    // Every model value different from the preset and from each other, in one dispatch.
    for (k, w) in [1850.0, 2150.0, 2350.0].iter().enumerate() {
        let mut b = inst(&cfg, *w);
        let f = 1.0 + 0.1 * (k as f64 + 1.0);
        let p = &mut b.params;
        (p.gamma, p.e, p.c_b, p.c_p, p.k, p.m_p, p.m_r, p.m_l, p.k_b) = (
            p.gamma * f,
            p.e * f,
            p.c_b / f,
            p.c_p * f,
            p.k * f,
            p.m_p / f,
            p.m_r * f,
            p.m_l / f,
            p.k_b * f,
        );
        insts.push(b);
    }
    // Other ball counts and another cage ratio: their own table groups.
    for (n_b, ratio) in [(9, 0.4), (12, 0.38)] {
        let mut c = inst(&cfg, 2000.0);
        (c.params.n_b, c.params.cage_ratio) = (n_b, ratio);
        insts.push(c);
    }
    let res = run_gpu(g, Precision::F32, sched, &insts);
    for (i, r) in insts.iter().zip(&res) {
        let twin = fixed::run_scalar::<f32>(i, sched);
        let ulps = twin_ulps(r, &twin);
        println!(
            "ω {} N_b {} cage phase {}: {ulps:.1} f32 ulps from the twin",
            i.omega, i.params.n_b, i.cage_phase0
        );
        assert!(ulps < 64.0, "{i:?}: {ulps} ulps");
        // The same instance with the preset's values would differ by far more than rounding.
        if i.params != cfg.params() || i.cage_phase0 != 0.0 {
            let plain = fixed::run_scalar::<f32>(
                &Instance {
                    params: cfg.params(),
                    cage_phase0: 0.0,
                    ..i.clone()
                },
                sched,
            );
            assert!(
                twin_ulps(&plain, &twin) > 1000.0,
                "the varied values must matter"
            );
        }
    }
}

#[test]
fn an_ensemble_too_large_for_a_revolution_a_dispatch_runs_in_shorter_windows() {
    // An H100 holds about 270 000 resident threads; above 262 144 instances the automatic
    // window (2^26 instance-steps per dispatch) drops below 256 steps, shorter than these
    // 300-step revolutions, so revolutions span two dispatches. A CPU driver's dispatches are
    // 16 times shorter (a stop request is seen within a second): there 16 385 instances are
    // past the same point, and more would only take longer.
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let on_cpu_driver = g.info.device_type == wgpu::DeviceType::Cpu;
    let per_dispatch = if on_cpu_driver {
        gpusweep::engine::gpu::window::CPU_DRIVER_DISPATCH
    } else {
        1 << 26
    };
    let n = (per_dispatch / 256 + 1) as usize;
    let sched = Schedule {
        steps_per_rev: 300,
        transient_revs: 0,
        record_revs: 2,
    };
    let insts: Vec<Instance> = (0..n)
        .map(|i| inst(&cfg, 1700.0 + 800.0 * i as f64 / n as f64))
        .collect();
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    assert_eq!(e.window_steps(n, 8), per_dispatch / n as u64);
    assert!(e.window_steps(n, 8) < 256);
    // One kernel run of them all, as on a GPU (lavapipe's device budget would split them).
    e.max_chunk = n;
    let res = e.run_chunk(&insts, &AtomicU64::new(0)).unwrap();
    assert!(
        res.iter()
            .all(|r| r.status.is_ok() && r.samples.len() == 2 && r.loads.is_some())
    );
    let mut worst: f64 = 0.0;
    let every = n / 64;
    for k in (0..n).step_by(every) {
        worst = worst.max(twin_ulps(
            &res[k],
            &fixed::run_scalar::<f32>(&insts[k], sched),
        ));
    }
    println!(
        "{n} instances: worst of {} sampled instances {worst:.1} f32 ulps from the twin",
        n.div_ceil(every)
    );
    assert!(worst < 64.0);
}

#[test]
fn an_invocation_the_driver_cuts_short_is_an_error_not_a_result() {
    // lavapipe ends every loop of an invocation, silently, after 65 535 iterations in all. The
    // step loop alone crosses that in one 65 536-step dispatch (the ball loop, with its trip
    // count a pipeline constant, may be unrolled and then does not count): the kernel must
    // notice (its step index stops short) and the engine refuse to report. A real GPU caps
    // nothing: there the same dispatch must run to its end and match the twin.
    let Some(g) = gpu(false) else { return };
    let capped = g.info.device_type == wgpu::DeviceType::Cpu;
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 260,
        record_revs: 2,
    };
    let mut c = inst(&cfg, 2000.0);
    c.params.n_b = 12;
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    e.dispatch_steps = Some(65536);
    let twin = fixed::run_scalar::<f32>(&c, sched);
    match e.run_chunk(std::slice::from_ref(&c), &AtomicU64::new(0)) {
        Err(err) => assert!(
            capped && err.to_string().contains("--dispatch-steps"),
            "a 65 536-step dispatch failed (a CPU driver: {capped}): {err}"
        ),
        Ok(long) => assert!(
            !capped && twin_ulps(&long[0], &twin) < 64.0,
            "a CPU driver ran a 65 536-step dispatch to its end, or a GPU ran it wrong: {:.1} ulps",
            twin_ulps(&long[0], &twin)
        ),
    }
    // The automatic window stays inside the budget and matches the twin.
    e.dispatch_steps = None;
    assert!(e.window_steps(1, 12) * (5 * 12 + 2) <= 60_000);
    let ok = e
        .run_chunk(std::slice::from_ref(&c), &AtomicU64::new(0))
        .unwrap();
    assert!(twin_ulps(&ok[0], &twin) < 64.0);
}

#[test]
fn device_busy_time_is_measured_where_timestamps_exist() {
    let Some(g) = gpu(false) else { return };
    let has = g.has_timestamps;
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 20,
        record_revs: 5,
    };
    let insts: Vec<Instance> = (0..256)
        .map(|i| inst(&cfg, 1700.0 + 3.0 * i as f64))
        .collect();
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let t = std::time::Instant::now();
    e.run_chunk(&insts, &AtomicU64::new(0)).unwrap();
    let wall = t.elapsed().as_secs_f64();
    match e.info().device_busy_s {
        Some(busy) => {
            println!(
                "device busy {busy:.3} s of {wall:.3} s wall ({:.0} %)",
                100.0 * busy / wall
            );
            assert!(
                has && busy > 0.0 && busy <= wall,
                "busy {busy} s, wall {wall} s"
            );
        }
        None => assert!(!has, "timestamps supported but not reported"),
    }
}

#[test]
fn steps_past_2_to_the_32_are_numbered_without_wrapping() {
    // Revolution 2^24 + 10 at 256 steps/rev starts past global step 2^32: a 32-bit global step
    // counter would wrap there and take the wrong cage phases. The kernel counts steps from the
    // dispatch's first revolution, so far into a run it must still follow its CPU twin.
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 1,
    };
    let settled = fixed::run::<f64>(
        &[inst(&cfg, 2060.0), inst(&cfg, 2400.0)],
        sched,
        &AtomicU64::new(0),
    );
    let insts = [inst(&cfg, 2060.0), inst(&cfg, 2400.0)];
    let rev0 = (1u64 << 24) + 10;
    assert!(rev0 * 256 > u32::MAX as u64);
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    e.dispatch_steps = Some(100);
    let mut on_gpu: Vec<[f64; DIM]> = settled.iter().map(|r| *r.samples.last().unwrap()).collect();
    let mut twin = on_gpu.clone();
    for k in 0..3 {
        e.advance(&insts, &mut on_gpu, rev0 + k).unwrap();
        fixed::advance::<f32>(&insts, &mut twin, rev0 + k, 256);
    }
    for (a, b) in on_gpu.iter().zip(&twin) {
        let scale = b[..6].iter().map(|v| v.abs()).fold(0.0, f64::max);
        let ulps =
            (0..6).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max) / (scale * f32::EPSILON as f64);
        println!(
            "3 revolutions from revolution {rev0} (global step {}): {ulps:.1} f32 ulps of the \
                displacement scale from the twin",
            rev0 * 256
        );
        assert!(ulps < 64.0, "{ulps}");
    }
}

/// Benettin pairs' starting states: the references, then each one's copy `d0` away (in the
/// units of its `scales`) along the diagonal.
fn pair_starts(refs: &[[f64; DIM]], scales: &[[f64; DIM]], d0: f64) -> Vec<[f64; DIM]> {
    let dir = 1.0 / (DIM as f64).sqrt();
    refs.iter()
        .cloned()
        .chain(
            refs.iter()
                .zip(scales)
                .map(|(s, sc)| std::array::from_fn(|c| s[c] + d0 * dir * sc[c])),
        )
        .collect()
}

#[test]
fn benettin_rounds_in_the_kernel_match_renormalisation_on_the_host() {
    // The same GPU engine two ways: whole rounds in the kernel (pairs advanced and renormalised
    // there, one run per round) and one `advance` per period renormalised on the host (one run
    // per period). f64: the separations and stretches agree to rounding; f32: the kernel
    // renormalises in f32, the host in f64.
    use gpusweep::analysis::summary::scale;
    use gpusweep::integrate::pairs::{BLOCKS, Pairs, Round};
    let Some(precisions) = gpu_precisions() else {
        return;
    };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 1,
    };
    // Period-1, the torus and the larger whirl regime.
    let insts: Vec<Instance> = [2060.0, 2400.0, 2200.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let settled: Vec<[f64; DIM]> = fixed::run::<f64>(&insts, sched, &AtomicU64::new(0))
        .iter()
        .map(|r| *r.samples.last().unwrap())
        .collect();
    let scales: Vec<[f64; DIM]> = insts.iter().map(scale).collect();
    let n = insts.len();
    for (precision, d0, tol) in [(Precision::F64, 1e-6, 1e-12), (Precision::F32, 1e-3, 2e-7)]
        .into_iter()
        .filter(|c| precisions.contains(&c.0))
    {
        let mut e = GpuEngine::new(
            Gpu::open(precision == Precision::F64).unwrap(),
            precision,
            sched,
            "test".into(),
        )
        .unwrap();
        let periods = 40u32;
        let round = Round::whole(periods);
        let start = pair_starts(&settled, &scales, d0);
        let mut run = |in_kernel: bool| {
            let (mut batch, mut blocks, mut ok, mut xp) = (
                start.clone(),
                vec![[0.0; BLOCKS]; n],
                vec![true; n],
                vec![Vec::new(); n],
            );
            let mut p = Pairs {
                batch: &mut batch,
                scales: &scales,
                d0,
                blocks: &mut blocks,
                ok: &mut ok,
            };
            let before = e.counts();
            if in_kernel {
                e.benettin_round(&insts, &mut p, 300, round, &mut xp, 1000, None)
                    .unwrap();
            } else {
                let both: Vec<Instance> = insts.iter().chain(&insts).cloned().collect();
                p.by_period(round, |b, k| {
                    e.advance(&both, b, 300 + k as u64)?;
                    (0..n).for_each(|i| xp[i].push(b[i][XP]));
                    gpusweep::error::Result::Ok(())
                })
                .unwrap();
            }
            let after = e.counts();
            (
                blocks,
                ok,
                xp,
                after.runs - before.runs,
                after.dispatches - before.dispatches,
            )
        };
        let (kb, kok, kxp, kruns, kdisp) = run(true);
        let (hb, hok, hxp, hruns, hdisp) = run(false);
        println!(
            "{precision:?}: kernel rounds {kruns} kernel runs / {kdisp} dispatches, host \
                renormalisation {hruns} / {hdisp}"
        );
        assert_eq!((kruns, hruns), (1, periods as u64));
        assert!(kok.iter().chain(&hok).all(|o| *o));
        for i in 0..n {
            let (lk, lh) = (
                kb[i].iter().sum::<f64>() / periods as f64,
                hb[i].iter().sum::<f64>() / periods as f64,
            );
            let worst_block = (0..BLOCKS)
                .map(|b| (kb[i][b] - hb[i][b]).abs())
                .fold(0.0, f64::max);
            let dxp = kxp[i]
                .iter()
                .zip(&hxp[i])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            println!(
                "  ω {}: λ1 {lk:.6e} (kernel) vs {lh:.6e} (host) per rev, worst block Δ \
                    {worst_block:.1e}, x_p Δ {dxp:.1e} m",
                insts[i].omega
            );
            assert_eq!(kxp[i].len(), periods as usize);
            // The references are one integration either way.
            assert_eq!(dxp, 0.0, "ω {}: references differ", insts[i].omega);
            if e.gpu.info.backend == wgpu::Backend::Gl && precision == Precision::F32 {
                // Through GLSL the renormalisation's divisions may round otherwise than the
                // advance kernel's host path (GLSL allows 2.5 ulp), and an f32 pair 1e-3 apart
                // amplifies a rounding near a contact change (at 2200 rad/s λ1 moved 0.8 %):
                // the bound is then the f32 pair's own error, 2 % of λ1 (f32 against f64 on
                // Vulkan: 1.7 % at 2200 rad/s).
                assert!((lk - lh).abs() < 0.02 * lh.abs(), "{lk} vs {lh}");
            } else {
                assert!(
                    worst_block < tol * periods as f64 && (lk - lh).abs() < tol,
                    "{lk} vs {lh}"
                );
            }
        }
    }
}

#[test]
fn dense_window_in_the_kernel_matches_the_cpu_window() {
    // The spectra's dense window (x_p at every step) captured in the kernel, streamed window by
    // window, against the CPU's f64 RK4 window from the same states.
    use gpusweep::engine::cpu::CpuEngine;
    let Some(precisions) = gpu_precisions() else {
        return;
    };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 1,
    };
    let insts: Vec<Instance> = [2060.0, 2400.0, 2200.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let starts: Vec<[f64; DIM]> = fixed::run::<f64>(&insts, sched, &AtomicU64::new(0))
        .iter()
        .map(|r| *r.samples.last().unwrap())
        .collect();
    let cpu = CpuEngine::rk4_f64(sched, "test")
        .dense_xp(&insts, &starts, 300, 8, 256)
        .unwrap();
    for (precision, bound) in [(Precision::F64, 1e-18), (Precision::F32, 2e-10)]
        .into_iter()
        .filter(|c| precisions.contains(&c.0))
    {
        let mut e = GpuEngine::new(
            Gpu::open(precision == Precision::F64).unwrap(),
            precision,
            sched,
            "test".into(),
        )
        .unwrap();
        e.dispatch_steps = Some(300);
        let on_gpu = e.dense_xp(&insts, &starts, 300, 8, 256).unwrap();
        for (i, (g, c)) in on_gpu.iter().zip(&cpu).enumerate() {
            assert_eq!(g.len(), 8 * 256);
            assert_eq!(g.len(), c.len());
            let worst = g
                .iter()
                .zip(c)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            println!(
                "{precision:?} ω {}: dense x_p {} values, max |Δ| {worst:.2e} m",
                insts[i].omega,
                g.len()
            );
            assert!(worst < bound, "{worst}");
        }
    }
}

#[test]
fn dense_window_kept_by_the_first_benettin_round_equals_a_dense_run_bit_for_bit() {
    // An engine that runs no tail keeps the dense window in the first Benettin round (x_p of
    // each reference at every step of the round's first revolutions, on the device until the
    // round ends): it must be the window a separate dense run from the same states gives, value
    // for value, and leave the round itself untouched. f64 with 32 revolutions (19.7 MB, more
    // than a CPU driver's 16 MiB: the round runs in 2 pieces), f32 with 16 (one piece, read
    // back in 2 groups of at most 256 instances).
    use gpusweep::analysis::summary::{dense_of, scale};
    use gpusweep::integrate::ensemble::{DenseSpectrum, DenseWindow};
    use gpusweep::integrate::pairs::{BLOCKS, Pairs, Round};
    use std::sync::Mutex;
    let Some(precisions) = gpu_precisions() else {
        return;
    };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 1,
        record_revs: 1,
    };
    let n = 300;
    let insts: Vec<Instance> = (0..n)
        .map(|i| inst(&cfg, 1700.0 + 800.0 * i as f64 / (n - 1) as f64))
        .collect();
    let scales: Vec<[f64; DIM]> = insts.iter().map(scale).collect();
    let d0 = 1e-6;
    let starts: Vec<[f64; DIM]> = insts.iter().map(|i| i.state0).collect();
    let pair_start = pair_starts(&starts, &scales, d0);
    // Not 0: the window is counted from the round's first revolution.
    let rev0 = 5;
    for (precision, revs) in [(Precision::F64, 32u32), (Precision::F32, 16)]
        .into_iter()
        .filter(|c| precisions.contains(&c.0))
    {
        let mut e = GpuEngine::new(
            Gpu::open(precision == Precision::F64).unwrap(),
            precision,
            sched,
            "test".into(),
        )
        .unwrap();
        let periods = 2 * revs;
        let round = Round::whole(periods);
        let seen: Mutex<Vec<(u64, Vec<f64>)>> = Mutex::new(Vec::new());
        let reduce = |i: &Instance, xp: &[f64]| -> DenseSpectrum {
            seen.lock().unwrap().push((i.omega.to_bits(), xp.to_vec()));
            dense_of(i, xp, 256)
        };
        let mut run = |dense: Option<DenseWindow>| {
            let (mut batch, mut blocks, mut ok, mut xp) = (
                pair_start.clone(),
                vec![[0.0; BLOCKS]; n],
                vec![true; n],
                vec![Vec::new(); n],
            );
            let mut p = Pairs {
                batch: &mut batch,
                scales: &scales,
                d0,
                blocks: &mut blocks,
                ok: &mut ok,
            };
            let runs = e.counts().runs;
            let kept = e
                .benettin_round(&insts, &mut p, rev0, round, &mut xp, 1000, dense)
                .unwrap();
            (kept, batch, blocks, ok, xp, e.counts().runs - runs)
        };
        let window = DenseWindow {
            revs,
            reduce: &reduce,
        };
        let (kept, batch, blocks, ok, xp, runs) = run(Some(window));
        let (none, batch0, blocks0, ok0, xp0, runs0) = run(None);
        // Longer than the round: not kept.
        let (longer, ..) = run(Some(DenseWindow {
            revs: periods + 1,
            reduce: &reduce,
        }));
        assert!(none.is_none() && longer.is_none());
        let kept = kept.expect("the round covers the window");
        let bits =
            |v: &[[f64; DIM]]| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        assert_eq!(bits(&batch), bits(&batch0), "{precision:?}: pairs moved");
        assert_eq!(
            bits(
                &blocks
                    .iter()
                    .map(|b| std::array::from_fn(|k| b[k % BLOCKS]))
                    .collect::<Vec<_>>()
            ),
            bits(
                &blocks0
                    .iter()
                    .map(|b| std::array::from_fn(|k| b[k % BLOCKS]))
                    .collect::<Vec<_>>()
            )
        );
        assert_eq!((&ok, &xp), (&ok0, &xp0));
        let separate = e.dense_xp(&insts, &starts, rev0, revs as u64, 256).unwrap();
        let seen = std::mem::take(&mut *seen.lock().unwrap());
        assert_eq!(seen.len(), n, "one reduction per instance");
        let mut equal = 0;
        for (i, (inst, d)) in insts.iter().zip(&separate).enumerate() {
            assert_eq!(d.len(), (revs * 256) as usize);
            let got = &seen
                .iter()
                .find(|(w, _)| *w == inst.omega.to_bits())
                .expect("instance reduced")
                .1;
            let b = |v: &[f64]| -> Vec<u64> { v.iter().map(|x| x.to_bits()).collect() };
            assert_eq!(b(got), b(d), "{precision:?} ω {}", inst.omega);
            assert_eq!(kept[i], dense_of(inst, d, 256), "window {i} out of place");
            equal += d.len();
        }
        println!(
            "{precision:?}: {n} instances x {revs} revolutions kept by the round, {equal} values \
                equal to a dense run's bit for bit; {runs} kernel runs with the window, {runs0} \
                without"
        );
        if precision == Precision::F64 && e.gpu.info.device_type == wgpu::DeviceType::Cpu {
            assert!(runs > 1, "a 19.7 MB window on a CPU driver runs in pieces");
        }
    }
}

/// A paper-like instance at `omega` after 500 revolutions (f64 RK4, 256 steps): its state, and
/// the revolution it is at.
fn settled_paper_like(omega: f64) -> (Instance, [f64; DIM], u64) {
    let cfg = Config::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-like.toml"),
    )
    .unwrap();
    let inst = Instance::new(&cfg, omega, 0, [0.0; DIM]);
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 500,
        record_revs: 1,
    };
    let r = fixed::run_scalar::<f64>(&inst, sched);
    (inst, r.samples[0], sched.total_revs())
}

/// Instances, their settled states and scales, and the revolution they are at.
type Cells = (Vec<Instance>, Vec<[f64; DIM]>, Vec<[f64; DIM]>, u64);

/// The spectrum kernel's inputs for a locked paper-like cell (2060 rad/s, λ1 ≈ −13 1/s) and a
/// chaotic one (2120 rad/s, λ1 ≈ +12 1/s).
fn spectrum_cells() -> Cells {
    let cells: Vec<_> = [2060.0, 2120.0].map(settled_paper_like).into();
    let insts: Vec<Instance> = cells.iter().map(|c| c.0.clone()).collect();
    let starts = cells.iter().map(|c| c.1).collect();
    let scales = insts
        .iter()
        .map(gpusweep::analysis::summary::scale)
        .collect();
    (insts, starts, scales, cells[0].2)
}

fn spectrum_engine(g: Gpu, p: Precision) -> GpuEngine {
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 0,
        record_revs: 1,
    };
    GpuEngine::new(g, p, sched, "test".into()).unwrap()
}

#[test]
fn spectrum_kernel_matches_its_cpu_twin() {
    use gpusweep::integrate::tangent::twin_spectrum;
    // K = 3 over 40 revolutions, the kernel's spectrum mode against its CPU twin in the same
    // precision, per revolution. Measured on lavapipe: f64 within 1.5e-14, f32 within 2.6e-6
    // (rounding differs where the driver fuses or reorders the sums of dot products).
    let (insts, starts, scales, rev0) = spectrum_cells();
    for (p, need, bound) in [(Precision::F32, false, 1e-5), (Precision::F64, true, 1e-12)] {
        let Some(g) = gpu(need) else { continue };
        let e = spectrum_engine(g, p);
        let gpu = e
            .lyapunov_spectrum(&insts, &starts, rev0, 3, 40, &scales)
            .unwrap();
        for (i, inst) in insts.iter().enumerate() {
            let twin = match p {
                Precision::F32 => {
                    twin_spectrum::<f32>(inst, &starts[i], rev0, 3, 40, 256, &scales[i])
                }
                Precision::F64 => {
                    twin_spectrum::<f64>(inst, &starts[i], rev0, 3, 40, 256, &scales[i])
                }
            }
            .expect("finite");
            let g = gpu[i].as_ref().expect("finite");
            let worst = (0..3)
                .map(|j| (g.per_rev[j] - twin.per_rev[j]).abs())
                .fold(0.0, f64::max);
            println!(
                "{p:?} {} rad/s: kernel {:?}, twin {:?}, worst {worst:.2e}",
                inst.omega, g.per_rev, twin.per_rev
            );
            assert!(worst < bound, "{p:?} {}: {worst}", inst.omega);
            assert_eq!(g.revs, 40);
        }
    }
}

#[test]
fn gpu_spectrum_agrees_with_the_cpu_reference() {
    use gpusweep::analysis::lyapunov_spectrum::model_spectrum;
    use gpusweep::model::equations::jacobian_trace;
    // All 12 exponents over 400 revolutions, the kernel (modified Gram-Schmidt, f32 or f64)
    // against the f64 CPU reference (Householder QR). Measured on lavapipe, in 1/s: f64 within
    // 1.3e-11 at the locked cell and 1.8e-4 at the chaotic one (whose orbits part by rounding
    // growing as e^(λ1 t)); f32 within 6.1e-3 at the locked cell, and at the chaotic one, where
    // the f32 orbit is another orbit on the attractor after 400 revolutions, within 1.6
    // combined standard errors. Every path's sum is the damping trace to 2e-7 of it.
    let (insts, starts, scales, rev0) = spectrum_cells();
    let cpu: Vec<_> = insts
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            model_spectrum(inst, starts[i], rev0, 12, 400, 256, &scales[i]).expect("finite")
        })
        .collect();
    for (p, need) in [(Precision::F32, false), (Precision::F64, true)] {
        let Some(g) = gpu(need) else { continue };
        let e = spectrum_engine(g, p);
        let gpu = e
            .lyapunov_spectrum(&insts, &starts, rev0, 12, 400, &scales)
            .unwrap();
        for (i, inst) in insts.iter().enumerate() {
            let period = std::f64::consts::TAU / inst.omega;
            let (l, le) = cpu[i].per_second(period);
            let (gl, ge) = gpu[i].as_ref().expect("finite").per_second(period);
            let trace = jacobian_trace(&inst.params);
            let sum: f64 = gl.iter().sum();
            println!(
                "{p:?} {} rad/s: cpu {l:.3?}\n  gpu {gl:.3?}; sum {sum:.6} trace {trace:.6}",
                inst.omega
            );
            assert!((sum - trace).abs() < 1e-6 * trace.abs(), "{sum} vs {trace}");
            let locked = i == 0;
            for j in 0..12 {
                let d = (l[j] - gl[j]).abs();
                let bound = match (p, locked) {
                    (Precision::F64, true) => 1e-8,
                    (Precision::F64, false) => 1e-2,
                    (Precision::F32, true) => 0.05,
                    (Precision::F32, false) => 3.0 * (le[j] * le[j] + ge[j] * ge[j]).sqrt(),
                };
                assert!(
                    d < bound,
                    "{p:?} {} λ{}: {} vs {}",
                    inst.omega,
                    j + 1,
                    l[j],
                    gl[j]
                );
            }
            // The locked cell's λ1 is negative on every path, the chaotic cell's positive.
            assert_eq!(gl[0] > 0.0, !locked, "{p:?} {}: λ1 {}", inst.omega, gl[0]);
        }
    }
}

#[test]
fn orbit_spectrum_on_the_gpu_matches_the_cpu_one() {
    // `orbit --spectrum-backend gpu` against the CPU default on one locked cell, end to end:
    // f64 (lavapipe) within 1e-8 1/s, an f32-only adapter within 0.05 1/s (the bounds of
    // gpu_spectrum_agrees_with_the_cpu_reference).
    if !common::have_adapter("orbit --spectrum-backend gpu") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper-like.toml");
    let mut got = Vec::new();
    for b in ["cpu", "gpu"] {
        let out = dir.path().join(b);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_gpusweep"))
            .args([
                "orbit",
                "--config",
                cfg.to_str().unwrap(),
                "--speed",
                "2060",
            ])
            .args([
                "--transient-revs",
                "300",
                "--record-revs",
                "100",
                "--dense-revs",
                "4",
            ])
            .args(["--lyapunov-revs", "200", "--lyapunov-max-revs", "200"])
            .args([
                "--lyapunov-spectrum",
                "3",
                "--spectrum-backend",
                b,
                "--quiet",
            ])
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("orbit.json")).unwrap())
                .unwrap();
        let l: Vec<f64> = j["lyapunov_spectrum_1_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        got.push((l, j["lyapunov_spectrum_by"].as_str().unwrap().to_string()));
    }
    let (cpu, gpu) = (&got[0], &got[1]);
    assert!(
        cpu.1.starts_with("cpu f64") && gpu.1.starts_with("gpu "),
        "{got:?}"
    );
    let bound = if gpu.1.starts_with("gpu f64") {
        1e-8
    } else {
        0.05
    };
    for (a, b) in cpu.0.iter().zip(&gpu.0) {
        assert!((a - b).abs() < bound, "{got:?}");
    }
    assert!(cpu.0[0] < 0.0, "the cell is locked: {got:?}");
}

#[test]
fn buffers_are_pooled_across_kernel_runs_without_leaking_one_run_into_the_next() {
    // B, then runs of other sizes and modes that leave other numbers in the buffers (a chunk
    // with a diverging instance, a dense window, an advance of one revolution), then B again:
    // the second B allocates nothing and is the first bit for bit.
    let Some(g) = gpu(false) else { return };
    let cfg = Config::preset();
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 4,
        record_revs: 4,
    };
    let b: Vec<Instance> = [1900.0, 2060.0, 2400.0]
        .iter()
        .map(|&w| inst(&cfg, w))
        .collect();
    let mut bad = inst(&cfg, 2050.0);
    bad.params.k_b *= 1e12;
    let mixed = vec![inst(&cfg, 2100.0), bad, inst(&cfg, 2200.0)];
    let mut e = GpuEngine::new(g, Precision::F32, sched, "test".into()).unwrap();
    let first = run_windows(&mut e, sched, &b, None);
    let before = e.gpu.pool.counts();
    let other = run_windows(&mut e, sched, &mixed, None);
    assert!(matches!(other[1].status, Status::Diverged { .. }));
    let starts: Vec<_> = first.iter().map(|r| *r.samples.last().unwrap()).collect();
    e.dense_xp(&b, &starts, 8, 2, 256).unwrap();
    let mut states = starts.clone();
    e.advance(&b, &mut states, 8).unwrap();
    let mid = e.gpu.pool.counts();
    assert!(
        mid.reused > before.reused,
        "later runs reuse buffers: {before:?} {mid:?}"
    );
    let again = run_windows(&mut e, sched, &b, None);
    let after = e.gpu.pool.counts();
    assert_eq!(
        again, first,
        "a pooled buffer carried numbers from one run into the next"
    );
    assert_eq!(
        after.created, mid.created,
        "the same run again allocates nothing: {mid:?} {after:?}"
    );
    assert!(after.reused > mid.reused);
}

#[path = "settling_check.rs"]
mod settling_check;

#[test]
fn on_the_gpu_a_record_that_has_not_settled_continues_and_one_that_cannot_is_flagged() {
    // The rule of tests/settling.rs, with every record, continuation and Benettin round in the
    // kernel (f64 where the adapter has it: the 2216 rad/s lock's λ1 is −0.0099 a revolution).
    let Some(g) = gpu(false) else { return };
    let precision = if g.has_f64 {
        Precision::F64
    } else {
        Precision::F32
    };
    drop(g);
    settling_check::check_two_slow_speeds(settling_check::default_engine(
        gpusweep::engine::backend::BackendChoice::Gpu,
        precision,
    ));
}
