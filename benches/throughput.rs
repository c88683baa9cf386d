//! Throughput benchmark: instance-steps per second of every integration path on a speed
//! ensemble. Run with `cargo bench --bench throughput` (add `-- --gpu-only` or `-- --cpu-only`;
//! `-- --spectrum N` times the kernel's Lyapunov spectrum against its two-trajectory λ1;
//! `-- --bound` works out the CPU kernel's square-root bound and the fraction of it reached).

use gpusweep::integrate::ensemble::{Instance, Schedule};
use gpusweep::integrate::fixed;
use gpusweep::integrate::reference::{self, Tolerances};
use gpusweep::model::config::Config;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

fn ensemble(cfg: &Config, n: usize) -> Vec<Instance> {
    (0..n)
        .map(|i| {
            Instance::new(
                cfg,
                1700.0 + 800.0 * i as f64 / n.max(2) as f64,
                0,
                [0.0; 12],
            )
        })
        .collect()
}

/// Best of `reps` runs of `f`, in seconds.
fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

#[allow(unsafe_code, reason = "set_var before any thread exists")]
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--basin") {
        // --basin N BACKEND [early]: an N × N basin at 2400 rad/s (two attractors), timed end to
        // end, every point at full length (the instance-steps/s are then the integration's), or
        // with early stopping (benches/basin_early_stop.sh compares the two).
        let n: usize = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(512);
        let backend = args.get(i + 2).map(|s| s.as_str()).unwrap_or("cpu");
        let early = args.get(i + 3).is_some_and(|s| s == "early");
        basin_bench(n, backend, early);
        return;
    }
    if args.iter().any(|a| a == "--bound") {
        bound_bench();
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--spectrum") {
        let n: usize = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(256);
        spectrum_bench(n);
        return;
    }
    let cpu = !args.iter().any(|a| a == "--gpu-only");
    let gpu = !args.iter().any(|a| a == "--cpu-only");
    let cfg = Config::preset();
    let p = AtomicU64::new(0);
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: single-threaded here. Silences Mesa's window-system probe on headless machines.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    println!(
        "machine: {} threads, SIMD {}",
        rayon::current_num_threads(),
        fixed::simd_level()
    );
    if cpu {
        let insts = ensemble(&cfg, 64);
        let sched = Schedule {
            steps_per_rev: 256,
            transient_revs: 200,
            record_revs: 1,
        };
        let steps = 64.0 * 200.0 * 256.0;
        let t64 = best(3, || drop(fixed::run::<f64>(&insts, sched, &p)));
        let t32 = best(3, || drop(fixed::run::<f32>(&insts, sched, &p)));
        println!(
            "cpu rk4 f64      64 instances: {:8.2} M instance-steps/s",
            steps / t64 / 1e6
        );
        println!(
            "cpu rk4 f32      64 instances: {:8.2} M instance-steps/s",
            steps / t32 / 1e6
        );
        // The scalar path (one instance at a time, one core): the baseline SIMD lanes are for.
        let few = Schedule {
            transient_revs: 50,
            ..sched
        };
        let ts = best(2, || {
            for i in &insts[..8] {
                drop(fixed::run_scalar::<f64>(i, few));
            }
        });
        println!(
            "cpu rk4 f64 scalar, 1 thread:  {:8.2} M instance-steps/s",
            8.0 * 50.0 * 256.0 / ts / 1e6
        );
        let tol = Tolerances::DEFAULT;
        let short = Schedule {
            transient_revs: 50,
            ..sched
        };
        let mut stats = gpusweep::integrate::dop853::StepStats::default();
        let ta = best(1, || {
            for r in reference::run(&insts, short, tol, &p) {
                stats += r.stats;
            }
        });
        println!(
            "cpu dop853 rtol 1e-10 64 instances: {:8.3} M accepted steps/s, {:.1} accepted \
                steps/rev, {:.0} revs/s/instance-equivalent ({:.2} M RK4-equivalent steps/s at \
                256/rev)",
            stats.accepted as f64 / ta / 1e6,
            stats.accepted as f64 / (64.0 * 50.0),
            64.0 * 50.0 / ta,
            64.0 * 50.0 * 256.0 / ta / 1e6
        );
    }
    if gpu {
        gpusweep_gpu_bench(&cfg);
    }
}

fn gpusweep_gpu_bench(cfg: &Config) {
    use gpusweep::engine::backend::Engine;
    use gpusweep::engine::gpu::device::Gpu;
    use gpusweep::engine::gpu::engine::GpuEngine;
    use gpusweep::integrate::ensemble::Precision;
    // Work per size: about 2^24 instance-steps by default (lavapipe-sized); raise for a real GPU.
    let work: f64 = std::env::var("GPUSWEEP_BENCH_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(16777216.0);
    for precision in [Precision::F32, Precision::F64] {
        let g = match Gpu::open(precision == Precision::F64) {
            Ok(g) => g,
            Err(e) => {
                println!("gpu {precision:?}: skipped ({e})");
                continue;
            }
        };
        println!("gpu adapter: {}", g.describe());
        let mut engine: Option<GpuEngine> = None;
        // GPUSWEEP_BENCH_SIZES=1000,10000,… picks the ensemble sizes (benches/device.sh:
        // 10^3…10^6).
        let sizes: Vec<usize> = std::env::var("GPUSWEEP_BENCH_SIZES")
            .ok()
            .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
            .unwrap_or_else(|| vec![1024, 16384, 262144]);
        for n in sizes {
            let revs = ((work / (n as f64 * 256.0)).round() as u64).max(1);
            let sched = Schedule {
                steps_per_rev: 256,
                transient_revs: revs,
                record_revs: 1,
            };
            let gpu = match engine.take() {
                Some(e) => e.gpu,
                None => std::sync::Arc::new(
                    Gpu::open(precision == Precision::F64).expect("opened above"),
                ),
            };
            let mut e = GpuEngine::new(gpu, precision, sched, "bench".into()).expect("pipeline");
            let wall = Instant::now();
            let insts = ensemble(cfg, n);
            let p = AtomicU64::new(0);
            let _ = e.run_chunk(&insts[..n.min(1024)], &p); // warm-up: pipeline and buffers
            let t = best(2, || drop(e.run_chunk(&insts, &p).expect("gpu run")));
            let steps = n as f64 * revs as f64 * 256.0;
            let busy = e
                .info()
                .device_busy_s
                .map(|b| {
                    format!(
                        ", device busy {:.0} % of the runs' wall time",
                        100.0 * b / wall.elapsed().as_secs_f64()
                    )
                })
                .unwrap_or_default();
            println!(
                "gpu rk4 {precision:?} {n:7} instances x {revs} revs: {:10.2} M instance-steps/s \
                    ({t:.3} s){busy}",
                steps / t / 1e6
            );
            engine = Some(e);
        }
    }
}

/// Wall time of one N × N basin (300 transient + 32 recorded revolutions, the transient the 96 × 96
/// maps needed to converge; 20 Lyapunov revolutions, f32, 256 steps/rev), printed with the figure.
fn basin_bench(n: usize, backend: &str, early: bool) {
    use gpusweep::cli::values::parse_axis;
    use gpusweep::commands::basin::{BasinSpec, run_basin};
    use gpusweep::commands::spec::{SpeedGrid, SweepSpec};
    use gpusweep::engine::backend::{BackendChoice, EngineSpec, Method};
    use gpusweep::integrate::ensemble::Precision;
    let cfg = Config::preset();
    let dir = std::env::temp_dir().join(format!("gpusweep-basin-bench-{}", std::process::id()));
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 300,
        record_revs: 32,
    };
    let choice = if backend == "gpu" {
        BackendChoice::Gpu
    } else {
        BackendChoice::Cpu
    };
    let engine = EngineSpec {
        backend: choice,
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
        vec![[0.0; 12]],
        Vec::new(),
        engine,
        (20, 3200),
        dir.clone(),
        true,
    );
    let x = parse_axis("--x", &format!("x_p=-80e-6..20e-6:{n}")).unwrap();
    let y = parse_axis("--y", &format!("y_p=-60e-6..40e-6:{n}")).unwrap();
    let t = Instant::now();
    let spec = BasinSpec {
        early_stop: early,
        ..BasinSpec::new(sweep, x, y).unwrap()
    };
    let r = run_basin(&cfg, &spec).expect("basin");
    let wall = t.elapsed().as_secs_f64();
    let steps = (n * n) as f64 * ((sched.total_revs() + 40) * 256) as f64;
    println!(
        "basin {n}x{n} at 2400 rad/s on {} ({}): {wall:.1} s wall, {:.2} M instance-steps/s; \
            schedule 300+32 revs, 20 Lyapunov revs, f32; shares {:?}; uncertainty exponent {:?}",
        backend,
        r.backend.adapter.clone().unwrap_or_else(|| format!(
            "{} threads {}",
            rayon::current_num_threads(),
            fixed::simd_level()
        )),
        steps / wall / 1e6,
        r.attractors
            .iter()
            .map(|a| (a.attractor, (a.share * 1000.0).round() / 1000.0))
            .collect::<Vec<_>>(),
        r.uncertainty_exponent
    );
    if early {
        // The instance-steps above are those of every point at full length: with early stopping
        // they are what the run stood for, not what it integrated.
        println!("early stop: {:?}", r.early_stop);
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// The kernel's spectrum mode for K = 1, 3 and 12 against the kernel's Benettin pair (λ1 alone)
/// over the same 100 revolutions of an n-instance ensemble (default preset, 1700-2500 rad/s,
/// from a settled state), f32 and f64, each the best of 3; the ratios are what a spectrum costs.
fn spectrum_bench(n: usize) {
    use gpusweep::analysis::summary::scale;
    use gpusweep::engine::backend::Engine;
    use gpusweep::engine::gpu::device::Gpu;
    use gpusweep::engine::gpu::engine::GpuEngine;
    use gpusweep::integrate::ensemble::Precision;
    use gpusweep::integrate::pairs::{BLOCKS, Pairs, Round};
    let cfg = Config::preset();
    let insts = ensemble(&cfg, n);
    let settle = Schedule {
        steps_per_rev: 256,
        transient_revs: 200,
        record_revs: 1,
    };
    let starts: Vec<[f64; 12]> = fixed::run::<f64>(&insts, settle, &AtomicU64::new(0))
        .iter()
        .map(|r| r.samples[0])
        .collect();
    let scales: Vec<[f64; 12]> = insts.iter().map(scale).collect();
    let (rev0, revs) = (settle.total_revs(), 100u32);
    for precision in [Precision::F32, Precision::F64] {
        let Ok(g) = Gpu::open(precision == Precision::F64) else {
            println!("spectrum {precision:?}: skipped (no adapter)");
            continue;
        };
        println!("gpu adapter: {}", g.describe());
        let mut e = GpuEngine::new(g, precision, settle, "bench".into()).expect("pipeline");
        let round = Round {
            first: 0,
            periods: revs,
            per_block: revs / BLOCKS as u32,
            block0: 0,
            n_blocks: BLOCKS as u32,
        };
        let pair = best(3, || {
            let mut batch: Vec<[f64; 12]> = starts.iter().chain(&starts).copied().collect();
            for (i, s) in batch[n..].iter_mut().enumerate() {
                s[2] += 1e-6 * scales[i][2];
            }
            let (mut blocks, mut ok) = (vec![[0.0; BLOCKS]; n], vec![true; n]);
            let mut pairs = Pairs {
                batch: &mut batch,
                scales: &scales,
                d0: 1e-6,
                blocks: &mut blocks,
                ok: &mut ok,
            };
            let mut xp = vec![Vec::new(); n];
            e.benettin_round(&insts, &mut pairs, rev0, round, &mut xp, 0, None)
                .expect("pairs");
        });
        println!("spectrum {precision:?} {n} instances x {revs} revs: λ1 pair {pair:.3} s");
        for k in [1, 3, 12] {
            let t = best(3, || {
                e.lyapunov_spectrum(&insts, &starts, rev0, k, revs, &scales)
                    .expect("spectrum");
            });
            println!(
                "spectrum {precision:?} K = {k:2}: {t:.3} s, {:.2}x the λ1 pair",
                t / pair
            );
        }
    }
}

/// Lane square roots a second on every thread: 16 independent chains of `sqrt(x + c)` per
/// thread in the widest vectors of the kernel's blocks (8 f64 or 16 f32 lanes), so that the
/// square-root unit, not a chain's latency, sets the rate.
fn sqrt_rate<E: gpusweep::model::real::Scalar>() -> f64 {
    use gpusweep::model::real::{Lanes, Real};
    use rayon::prelude::*;
    const L: usize = 64;
    #[inline(always)]
    fn chains<E: gpusweep::model::real::Scalar, const W: usize>(iters: usize) -> f64 {
        let c = Lanes::<E, W>::splat(E::from_f64(0.75));
        let mut v = [Lanes::<E, W>::splat(E::from_f64(2.0)); 16];
        for _ in 0..iters {
            for x in v.iter_mut() {
                *x = (*x + c).sqrt();
            }
        }
        v.iter().map(|x| x.0[0].to_f64()).sum()
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[allow(unsafe_code, reason = "a target_feature function is unsafe to call")]
    unsafe fn wide<E: gpusweep::model::real::Scalar, const W: usize>(iters: usize) -> f64 {
        chains::<E, W>(iters)
    }
    let iters = 2_000_000;
    let threads = rayon::current_num_threads();
    let w = L / size_of::<E>();
    let t = Instant::now();
    let sink: f64 = (0..threads)
        .into_par_iter()
        .map(|_| {
            #[allow(unsafe_code, reason = "avx512f is checked first")]
            if fixed::simd_level() == "avx512f" {
                // SAFETY: the feature was detected at run time.
                unsafe {
                    if w == 8 {
                        wide::<E, 8>(iters)
                    } else {
                        wide::<E, 16>(iters)
                    }
                }
            } else if w == 8 {
                chains::<E, 8>(iters)
            } else {
                chains::<E, 16>(iters)
            }
        })
        .sum();
    std::hint::black_box(sink);
    (threads * iters * 16 * w) as f64 / t.elapsed().as_secs_f64()
}

/// Balls in contact per RK4 step of a block of `lanes` lanes: the kernel takes a ball's square
/// root when it is in contact in any lane of the block (model::equations::contacts). Counted on
/// the step-end states of `insts` (scalar f64, `revs` revolutions from rest, from `from_rev` on;
/// the stages' states lie within a step of them), blocks of consecutive instances as the kernel
/// packs them; returns (vector square roots per block-step, square roots per instance-step if
/// every lane took only its own).
fn contacts_per_step(insts: &[Instance], revs: u64, from_rev: u64, lanes: usize) -> (f64, f64) {
    use gpusweep::integrate::fixed::{
        FnStep, KernelInputs, PhaseTable, integrate_rev, rev_cage, rotate,
    };
    use gpusweep::model::equations::{self as eq, Balls};
    let masks: Vec<Vec<u32>> = insts
        .iter()
        .map(|inst| {
            let table = PhaseTable::<f64>::new(256, inst.params.cage_ratio);
            let balls = Balls::<f64>::new(inst.params.n_b);
            let k = KernelInputs::<f64>::new(inst, 256);
            let mut s = inst.state0;
            let mut out = Vec::new();
            for rev in 0..revs {
                let (pc, ps) = rev_cage::<f64>(inst.params.cage_ratio, rev);
                let (rc, rs) = rotate(k.cage0.0, k.cage0.1, pc, ps);
                let mut keep = FnStep(|st: &[f64; 12], (cc, cs): (f64, f64)| {
                    if rev < from_rev {
                        return;
                    }
                    let mut m = 0u32;
                    for i in 0..balls.n {
                        let (ci, si) = eq::ball_direction(&balls, i, cc, cs);
                        for (j, xy) in eq::journals(st).into_iter().enumerate() {
                            if eq::penetration(k.consts.gamma, xy, ci, si) > 0.0 {
                                m |= 1 << (2 * i + j);
                            }
                        }
                    }
                    out.push(m);
                });
                integrate_rev(&k.consts, &balls, &table, k.h, rc, rs, &mut s, &mut keep);
            }
            out
        })
        .collect();
    let steps = masks[0].len();
    let (mut any, mut own, mut blocks) = (0u64, 0u64, 0u64);
    for block in masks.chunks(lanes) {
        for t in 0..steps {
            any += block.iter().fold(0, |a, m| a | m[t]).count_ones() as u64;
            own += block.iter().map(|m| m[t].count_ones() as u64).sum::<u64>();
        }
        blocks += 1;
    }
    let block_steps = (blocks * steps as u64) as f64;
    (
        any as f64 / block_steps,
        own as f64 / (insts.len() * steps) as f64,
    )
}

/// The CPU kernel's bound: each RK4 step evaluates the contact law 4 times, and each evaluation
/// takes one vector square root per ball in contact in any lane; the square-root unit's rate
/// (measured) over that count is the most instance-steps a second the machine can give. Prints
/// it beside the kernel's measured rate on the same ensemble (fixed::run, 64 speeds, 200
/// revolutions from rest) and the main sweep's packing (8 speeds 0.5 rad/s apart).
fn bound_bench() {
    let cfg = Config::preset();
    let p = AtomicU64::new(0);
    let threads = rayon::current_num_threads();
    println!("machine: {threads} threads, SIMD {}", fixed::simd_level());
    let insts = ensemble(&cfg, 64);
    let sched = Schedule {
        steps_per_rev: 256,
        transient_revs: 200,
        record_revs: 1,
    };
    let steps = 64.0 * 200.0 * 256.0;
    // The main sweep: 1601 speeds 0.5 rad/s apart, blocks of neighbours; a few blocks spread
    // over the range, counted past 100 revolutions.
    let main: Vec<Instance> = (0..8)
        .flat_map(|b| (0..16).map(move |l| 1700.0 + 100.0 * b as f64 + 0.5 * l as f64))
        .map(|w| Instance::new(&cfg, w, 0, [0.0; 12]))
        .collect();
    for (name, lanes, rate, t) in [
        (
            "f64",
            8,
            sqrt_rate::<f64>(),
            best(3, || drop(fixed::run::<f64>(&insts, sched, &p))),
        ),
        (
            "f32",
            16,
            sqrt_rate::<f32>(),
            best(3, || drop(fixed::run::<f32>(&insts, sched, &p))),
        ),
    ] {
        let (any, own) = contacts_per_step(&insts, 200, 0, lanes);
        let (any_main, _) = contacts_per_step(&main, 300, 100, lanes);
        let measured = steps / t;
        // (rate / lanes) vector roots a second, 4·any of them a block-step, `lanes` instances a
        // block: the lanes cancel.
        let bound = rate / (4.0 * any);
        let bound_own = rate / (4.0 * own);
        println!(
            "bound {name}: {:.0} M lane square roots/s ({threads} threads); {any:.2} balls in \
                contact in some lane of {lanes} per step ({own:.2} per instance, {any_main:.2} in the \
                main sweep's blocks); bound {:.1} M instance-steps/s ({:.1} if each lane took \
                only its own); measured {:.1} M instance-steps/s = {:.0} % of the bound",
            rate / 1e6,
            bound / 1e6,
            bound_own / 1e6,
            measured / 1e6,
            100.0 * measured / bound
        );
    }
}
