//! The GPU engine: shaders/rk4.wgsl run through wgpu, one invocation per instance, with the state
//! kept on the device across dispatches of a bounded number of steps and the stroboscopic samples
//! read back dispatch by dispatch.

use super::device::Gpu;
use super::kernel::{Control, GpuInstance, GpuLoads, GpuReal, shader_source};
use crate::engine::backend::{BackendInfo, Engine, Pending};
use crate::error::{Error, Result};
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{
    Instance, InstanceResult, Precision, Schedule, Status, is_sane, table_groups,
};
use crate::integrate::fixed::{KernelInputs, PhaseTable, rev_cage};
use crate::integrate::loads::LoadTotals;
use crate::integrate::pairs::{BLOCKS, Pairs, Round, log_of_product};
use crate::integrate::tangent::{SpectrumEstimate, estimate_from_blocks};
use crate::model::config::ModelParams;
use crate::model::equations::{DIM, State, XP};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// The RK4 ensemble on the GPU.
pub struct GpuEngine {
    pub gpu: std::sync::Arc<Gpu>,
    pub precision: Precision,
    pub sched: Schedule,
    /// The kernel's pipelines by ball count and mode. The ball count and directions are
    /// constants of each pipeline's source, so the driver unrolls the ball loop (2.9x faster on
    /// lavapipe) and folds the directions in (1.3-1.4x more).
    pipelines: std::cell::RefCell<Vec<((u32, u8), wgpu::ComputePipeline)>>,
    reason: String,
    /// Upper bound on instance-steps per dispatch (keeps each submission short).
    pub steps_per_dispatch: u64,
    /// Instances per kernel run: from the device's buffer limits and memory budget, every sample
    /// of the record window staying on the device (see `device_chunk`).
    pub max_chunk: usize,
    /// Instances whose results are on the host at once (HOST_BATCH_BUDGET).
    pub host_batch: usize,
    /// RK4 steps each invocation takes per dispatch (--dispatch-steps); None: automatic.
    pub dispatch_steps: Option<u32>,
    /// Device time spent in the kernel so far, from timestamp queries around each dispatch, s.
    busy_s: std::cell::Cell<f64>,
    counts: std::cell::RefCell<GpuCounts>,
}

/// Most RK4 steps one invocation takes in one dispatch.
pub const MAX_STEPS_PER_INVOCATION: u64 = 1024;

/// Loop iterations one invocation may run in all on lavapipe: gallivm stops every loop of a
/// shader invocation, silently, once LP_MAX_TGSI_LOOP_ITERATIONS = 65535 iterations have run
/// (shared by all loops). Kept below it with room for the sample and state loops.
pub const CPU_DRIVER_LOOP_BUDGET: u64 = 60_000;

/// Most instance-steps of one dispatch on a CPU driver (about 0.4 s on lavapipe here), so that
/// a stop request is acted on within a second.
pub const CPU_DRIVER_DISPATCH: u64 = 1 << 22;

/// The kernel's status value for an invocation that ended before its last step.
const CUT_SHORT: u32 = u32::MAX;

/// Device memory one kernel run may take, bytes: on a GPU, a few GiB that any current compute card
/// has; on a CPU driver (lavapipe), whose device memory is host memory, a small share of it.
const DEVICE_BUDGET: u64 = 3 << 30;
const CPU_DRIVER_DEVICE_BUDGET: u64 = 16 << 20;

/// Most instances per kernel run: about four times the threads an H100 holds resident (132 SMs ×
/// 2048), so a chunk fills any current GPU.
const MAX_DEVICE_CHUNK: u64 = 1 << 20;

/// Host memory the results of one batch may take, bytes.
const HOST_BATCH_BUDGET: u64 = 128 << 20;

/// Instances per kernel run for `sched` in elements of `size` bytes on `gpu`: the samples of
/// the whole record window, the instance table, state, loads and status within the device
/// budget, and the sample buffer within the adapter's binding and buffer limits.
pub fn device_chunk(gpu: &Gpu, sched: &Schedule, size: u64) -> usize {
    let sample_bytes = sched.record_revs.max(1) as u64 * DIM as u64 * size;
    let per_instance = sample_bytes + (16 + DIM as u64 + 8) * size + 16 + 4;
    let budget = if gpu.info.device_type == wgpu::DeviceType::Cpu {
        CPU_DRIVER_DEVICE_BUDGET
    } else {
        DEVICE_BUDGET
    };
    let by_binding = gpu
        .limits
        .max_storage_buffer_binding_size
        .min(gpu.limits.max_buffer_size)
        / sample_bytes;
    (budget / per_instance)
        .min(by_binding)
        .min(MAX_DEVICE_CHUNK)
        .max(super::kernel::WORKGROUP as u64) as usize
}

/// The read-only tables of one table group, in kernel precision (computed in f64 on the host, so
/// the kernel calls no transcendental function), and where each starts in the table buffer. The
/// cage phase at each revolution's start is written per dispatch (`Buffers::revs`), so nothing
/// grows with the run's length.
struct Tables<E> {
    values: Vec<E>,
    /// Offsets of force cos/sin and cage cos/sin.
    offsets: [u32; 4],
    n_balls: u32,
    cage_ratio: f64,
}

impl<E: GpuReal> Tables<E> {
    /// For instances that share the tables of `p` (ModelParams::table_key).
    fn new(p: &ModelParams, steps_per_rev: u32) -> Self {
        let pt = PhaseTable::<E>::new(steps_per_rev, p.cage_ratio);
        let parts: [&[E]; 4] = [&pt.force_cos, &pt.force_sin, &pt.cage_cos, &pt.cage_sin];
        let mut values = Vec::new();
        let offsets = parts.map(|p| {
            let off = values.len() as u32;
            values.extend_from_slice(p);
            off
        });
        Tables {
            values,
            offsets,
            n_balls: p.n_b,
            cage_ratio: p.cage_ratio,
        }
    }

    /// cos/sin of the cage phase at the start of revolutions rev_base … rev_base + count − 1,
    /// interleaved (f64 on the host, then rounded: the same values the CPU twin uses).
    fn revs(&self, rev_base: u64, count: u64) -> Vec<E> {
        (rev_base..rev_base + count)
            .flat_map(|r| {
                let (c, s) = rev_cage::<E>(self.cage_ratio, r);
                [c, s]
            })
            .collect()
    }
}

/// What a run of the kernel does besides integrating: nothing (advance by a revolution), record
/// the samples and loads of its whole record window on the device (read later in host batches),
/// stream x_p at every step out window by window (the dense spectral window), or advance
/// Benettin pairs through one round, streaming the references' samples out window by window.
#[derive(Clone, Copy)]
enum Mode<'a> {
    Advance,
    Resident,
    /// x_p at every step, streamed out window by window.
    Dense,
    Pairs {
        round: Round,
        rev0: u64,
        scales: &'a [State<f64>],
        d0: f64,
    },
    /// The state and `k` tangent vectors from revolution `rev0` on (the spectrum), the vectors
    /// made dimensionless by `scales`, `per_block` periods per block.
    Tangent {
        k: u32,
        rev0: u64,
        per_block: u32,
        scales: &'a [State<f64>],
    },
}

/// The device buffers of one window of instances, bound to the kernel in binding order.
struct Buffers {
    state: wgpu::Buffer,
    samples: wgpu::Buffer,
    /// Where the samples are copied to be read: two, used by alternate windows, so that one is
    /// read while the next window computes.
    sample_staging: [wgpu::Buffer; 2],
    status: wgpu::Buffer,
    loads: wgpu::Buffer,
    control: wgpu::Buffer,
    /// The cage phase at each revolution start of the current dispatch.
    revs: wgpu::Buffer,
    /// Spectrum mode: the tangent vectors (a placeholder otherwise); only the kernel reads
    /// them, and the bind group keeps them alive.
    _tangents: wgpu::Buffer,
    /// Benettin pairs and spectra: the block products (a placeholder otherwise).
    blocks: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// Timestamps before and after each dispatch, where they resolve to, and the two staging
    /// buffers they are read from (when supported).
    timer: Option<(wgpu::QuerySet, wgpu::Buffer, [wgpu::Buffer; 2])>,
    /// The tables and instances, which only the kernel reads (kept to go back to the pool).
    inputs: [wgpu::Buffer; 2],
    /// The device whose pool the buffers go back to.
    gpu: std::sync::Arc<Gpu>,
    /// Set once the run has ended well: every staging buffer is unmapped, so the buffers can go
    /// back to the pool. A run that failed drops them instead.
    reusable: std::cell::Cell<bool>,
}

impl Drop for Buffers {
    fn drop(&mut self) {
        if !self.reusable.get() {
            return;
        }
        let pool = &self.gpu.pool;
        let mut back = vec![
            self.state.clone(),
            self.samples.clone(),
            self.status.clone(),
            self.loads.clone(),
            self.control.clone(),
            self.revs.clone(),
            self._tangents.clone(),
            self.blocks.clone(),
        ];
        back.extend(self.sample_staging.iter().cloned());
        back.extend(self.inputs.iter().cloned());
        if let Some((_, resolve, staging)) = &self.timer {
            back.push(resolve.clone());
            back.extend(staging.iter().cloned());
        }
        for b in back {
            pool.give(b);
        }
    }
}

impl Buffers {
    /// `start` holds one state per instance, or with pairs the references then their copies.
    #[allow(
        clippy::too_many_arguments,
        reason = "each argument is a separate input of the buffer set (pipeline, tables, instances, starts, sizes, mode)"
    )]
    fn new<E: GpuReal>(
        engine: &GpuEngine,
        pipeline: &wgpu::ComputePipeline,
        tables: &Tables<E>,
        insts: &[Instance],
        start: &[State<f64>],
        sample_bytes: u64,
        rev_slots: u64,
        mode: Mode,
    ) -> Buffers {
        let gpu = &engine.gpu;
        let n = insts.len();
        let ginst: Vec<GpuInstance<E>> = insts
            .iter()
            .enumerate()
            .map(|(i, inst)| {
                let mut g = gpu_instance(&KernelInputs::new(inst, engine.sched.steps_per_rev));
                match mode {
                    Mode::Pairs { scales, d0, .. } => {
                        (g.scale_x, g.scale_v, g.d0) = (
                            E::from_f64(scales[i][0]),
                            E::from_f64(scales[i][DIM - 1]),
                            E::from_f64(d0),
                        );
                    }
                    Mode::Tangent { scales, .. } => {
                        (g.scale_x, g.scale_v) =
                            (E::from_f64(scales[i][0]), E::from_f64(scales[i][DIM - 1]));
                    }
                    _ => {}
                }
                g
            })
            .collect();
        let state0: Vec<E> = start.iter().flat_map(|s| s.map(E::from_f64)).collect();
        let copy = wgpu::BufferUsages::COPY_SRC;
        let none = wgpu::BufferUsages::empty();
        let b_tables = gpu.storage("tables", bytemuck::cast_slice(&tables.values), none);
        let b_inst = gpu.storage("instances", E::instance_bytes(&ginst), none);
        let state = gpu.storage("state", bytemuck::cast_slice(&state0), copy);
        let status = gpu.storage("status", bytemuck::cast_slice(&vec![0u32; n]), copy);
        let loads = gpu.storage("loads", &vec![0u8; n * size_of::<GpuLoads<E>>()], copy);
        // Each block's product starts at 1 = 1·2^0.
        let slots = match mode {
            Mode::Pairs { .. } => n * BLOCKS,
            Mode::Tangent { k, .. } => n * k as usize * BLOCKS,
            _ => 0,
        };
        let block_init: Vec<E> = if slots > 0 {
            (0..slots)
                .flat_map(|_| [E::from_f64(1.0), E::zero()])
                .collect()
        } else {
            vec![E::zero(); 2]
        };
        let blocks = gpu.storage("blocks", bytemuck::cast_slice(&block_init), copy);
        // The tangent vectors start along the first k axes, each of its component's scale (as
        // analysis::lyapunov_spectrum::spectrum starts them).
        let tangent_init: Vec<E> = match mode {
            Mode::Tangent { k, scales, .. } => (0..n)
                .flat_map(|i| {
                    (0..k as usize).flat_map(move |j| {
                        (0..DIM).map(move |c| E::from_f64(if c == j { scales[i][c] } else { 0.0 }))
                    })
                })
                .collect(),
            _ => vec![E::zero(); 4],
        };
        let tangents = gpu.storage("tangents", bytemuck::cast_slice(&tangent_init), copy);
        let buffer = |label: &str, size, usage| gpu.buffer(label, size, usage);
        // Cleared as a new buffer would be: a pooled one holds another run's samples.
        let samples = buffer(
            "samples",
            sample_bytes.max(16),
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | copy,
        );
        gpu.clear(&samples);
        let sample_staging = [
            gpu.staging(sample_bytes.max(16)),
            gpu.staging(sample_bytes.max(16)),
        ];
        let control = buffer(
            "control",
            size_of::<Control>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let revs = buffer(
            "revs",
            2 * rev_slots * size_of::<E>() as u64,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        let layout = pipeline.get_bind_group_layout(0);
        let entries: Vec<wgpu::BindGroupEntry> = [
            &control, &b_tables, &b_inst, &state, &samples, &status, &loads, &revs, &blocks,
            &tangents,
        ]
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
        let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rk4"),
            layout: &layout,
            entries: &entries,
        });
        let timer = gpu.has_timestamps.then(|| {
            let set = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("dispatch time"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            });
            (
                set,
                buffer("timestamps", 16, wgpu::BufferUsages::QUERY_RESOLVE | copy),
                [gpu.staging(16), gpu.staging(16)],
            )
        });
        Buffers {
            state,
            samples,
            sample_staging,
            status,
            loads,
            control,
            revs,
            _tangents: tangents,
            blocks,
            bind,
            timer,
            inputs: [b_tables, b_inst],
            gpu: engine.gpu.clone(),
            reusable: std::cell::Cell::new(false),
        }
    }
}

/// What a kernel run leaves on the device, read back once at its end.
struct Finished<E> {
    status: Vec<u32>,
    /// One state per instance (with pairs: the references, then their copies).
    finals: Vec<State<f64>>,
    /// With pairs: (m, e) per instance and block.
    blocks: Vec<E>,
}

/// A submitted window the host has not read yet.
struct InFlight {
    index: wgpu::SubmissionIndex,
    /// Instance-revolutions it completes (progress, from dispatch boundaries).
    revs: u64,
    parity: usize,
    /// Sample bytes copied to the staging buffer of `parity`, and the slots or steps they hold.
    bytes: u64,
    count: usize,
}

/// The global steps [g0, g1) one dispatch integrates and which revolutions it samples.
#[derive(Clone, Copy, Debug)]
struct Window {
    g0: u64,
    g1: u64,
    /// First sampled revolution, and how many samples the window writes.
    r0: u64,
    sampled: u64,
}

impl Window {
    /// Revolutions sampled in [g0, g1): starts r·N past the transient, and the final state when
    /// the window ends the run.
    fn new(g0: u64, g1: u64, n_steps: u64, total_revs: u64, sched: &Schedule) -> Window {
        let total_steps = total_revs * n_steps;
        let r0 = sched.transient_revs.max(g0.div_ceil(n_steps));
        let inner = if r0 * n_steps < g1 {
            (g1 - 1) / n_steps + 1 - r0
        } else {
            0
        };
        let sampled = if r0 > total_revs {
            0
        } else {
            inner + u64::from(g1 == total_steps)
        };
        Window {
            g0,
            g1,
            r0,
            sampled,
        }
    }
}

impl GpuEngine {
    /// An engine on `gpu` (a `Gpu`, or one shared with other engines).
    pub fn new(
        gpu: impl Into<std::sync::Arc<Gpu>>,
        precision: Precision,
        sched: Schedule,
        reason: String,
    ) -> Result<GpuEngine> {
        let gpu: std::sync::Arc<Gpu> = gpu.into();
        if sched.total_revs() >= u32::MAX as u64 {
            return Err(Error::arg(
                "--transient-revs",
                "the GPU path numbers revolutions in 32 bits: transient + recorded revolutions \
                    must stay below 2^32",
            ));
        }
        if precision == Precision::F64 && !gpu.has_f64 {
            return Err(Error::Gpu(format!(
                "{} has no SHADER_F64; use --precision f32",
                gpu.info.name
            )));
        }
        let size = if precision == Precision::F32 { 4 } else { 8 };
        let max_chunk = device_chunk(&gpu, &sched, size);
        // A result holds its samples in f64 and about 300 bytes besides.
        let host_batch = (HOST_BATCH_BUDGET
            / (sched.record_revs.max(1) as u64 * DIM as u64 * 8 + 300))
            .clamp(1, max_chunk as u64) as usize;
        let engine = GpuEngine {
            gpu,
            precision,
            sched,
            pipelines: Default::default(),
            reason,
            steps_per_dispatch: 1 << 26,
            max_chunk,
            host_batch,
            dispatch_steps: None,
            busy_s: Default::default(),
            counts: Default::default(),
        };
        // The preset's ball count now, so that a shader error surfaces at construction.
        engine.pipeline(8, Mode::Resident)?;
        Ok(engine)
    }

    /// Kernel runs and dispatches so far.
    pub fn counts(&self) -> GpuCounts {
        *self.counts.borrow()
    }

    /// The kernel's pipeline for `n_balls` balls in `mode` (recording, dense or Benettin pairs:
    /// pipeline constants, so each compiles only its own work), built on first use.
    fn pipeline(&self, n_balls: u32, mode: Mode) -> Result<wgpu::ComputePipeline> {
        let (pairs, dense, tangent) = (
            matches!(mode, Mode::Pairs { .. }),
            matches!(mode, Mode::Dense),
            matches!(mode, Mode::Tangent { .. }),
        );
        let key = (
            n_balls,
            u8::from(pairs) + 2 * u8::from(dense) + 4 * u8::from(tangent),
        );
        if let Some((_, p)) = self.pipelines.borrow().iter().find(|(k, _)| *k == key) {
            return Ok(p.clone());
        }
        let label = format!(
            "rk4 {:?} N_b={n_balls}{}{}{}",
            self.precision,
            if pairs { " pairs" } else { "" },
            if dense { " dense" } else { "" },
            if tangent { " tangent" } else { "" }
        );
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let source = match self.precision {
            Precision::F32 => shader_source::<f32>(n_balls),
            Precision::F64 => shader_source::<f64>(n_balls),
        };
        let p = self.gpu.pipeline(
            &label,
            &source,
            &[
                ("PAIRS", flag(pairs)),
                ("DENSE", flag(dense)),
                ("TANGENT", flag(tangent)),
            ],
        )?;
        self.pipelines.borrow_mut().push((key, p.clone()));
        Ok(p)
    }

    /// Integrates from `start` (the states at the beginning of revolution `rev_begin`) up to the
    /// beginning of revolution `total`, sampling from revolution `sched.transient_revs` on: each
    /// window's samples go to `sink(values, sampled)` (slot-major, `sampled` slots of n
    /// instances) as soon as they are read back. With pairs, `start` holds the references then
    /// their perturbed copies.
    #[allow(
        clippy::too_many_arguments,
        reason = "a window is defined by all of these; bundling them would only move the list into a struct used once"
    )]
    fn run_window<E: GpuReal>(
        &self,
        insts: &[Instance],
        start: &[State<f64>],
        rev_begin: u64,
        total: u64,
        sched: Schedule,
        mode: Mode,
        progress: &AtomicU64,
        sink: &mut dyn FnMut(&[E], usize),
    ) -> Result<(Finished<E>, Buffers)> {
        let n = insts.len();
        let n_steps = sched.steps_per_rev as u64;
        if total >= u32::MAX as u64 {
            return Err(Error::arg(
                "--transient-revs",
                "the GPU path numbers revolutions in 32 bits: a run must end before revolution \
                    2^32",
            ));
        }
        let tables = Tables::<E>::new(&insts[0].params, sched.steps_per_rev);
        let instants = total.saturating_sub(sched.transient_revs) * n_steps;
        if matches!(mode, Mode::Resident) && instants * tables.n_balls as u64 >= u32::MAX as u64 {
            return Err(Error::arg(
                "--record-revs",
                "the GPU path counts loaded balls in 32 bits: (recorded revolutions x steps per \
                    revolution x balls) must stay below 2^32",
            ));
        }
        let k = match mode {
            Mode::Tangent { k, .. } => k,
            _ => 0,
        };
        let window = self.window_steps_for(n, tables.n_balls, k, sched.steps_per_rev);
        // Resident: every sample of the record window stays on the device; otherwise the slots of
        // one window, read back after it.
        let resident = matches!(mode, Mode::Resident);
        let slots = if resident {
            sched.record_revs.max(1) as u64
        } else {
            (window / n_steps + 2).min(total - rev_begin + 1)
        };
        let pipeline = self.pipeline(tables.n_balls, mode)?;
        let dense = matches!(mode, Mode::Dense);
        let size = size_of::<E>() as u64;
        let sample_bytes = if dense {
            n as u64 * window * size
        } else {
            n as u64 * slots * DIM as u64 * size
        };
        let bufs = Buffers::new::<E>(
            self,
            &pipeline,
            &tables,
            insts,
            start,
            sample_bytes,
            window / n_steps + 2,
            mode,
        );
        // Two windows in flight: window k + 1 is queued before the host waits for window k and
        // reads what it wrote, so the device does not wait for the host between windows.
        let mut g0 = rev_begin * n_steps;
        let mut in_flight: Option<InFlight> = None;
        for k in 0.. {
            // A stop asked for mid-chunk ends it here (a window in flight is abandoned with it).
            crate::integrate::cancel::check()?;
            let w = Window::new(
                g0,
                (g0 + window).min(total * n_steps),
                n_steps,
                total,
                &sched,
            );
            debug_assert!(w.sampled <= slots);
            // Only what this window wrote: its steps (dense), or its slots, which lead the
            // slot-major buffer.
            let (bytes, count) = if dense {
                ((w.g1 - w.g0) * n as u64 * size, (w.g1 - w.g0) as usize)
            } else if w.sampled > 0 && !resident {
                (w.sampled * n as u64 * DIM as u64 * size, w.sampled as usize)
            } else {
                (0, 0)
            };
            let index = self.dispatch(
                &pipeline,
                &bufs,
                &tables,
                &w,
                n,
                total,
                &sched,
                mode,
                k % 2,
                bytes,
            )?;
            if let Some(prev) = in_flight.take() {
                self.collect(&bufs, prev, progress, sink)?;
            }
            let revs = (w.g1 / n_steps - w.g0 / n_steps) * n as u64;
            in_flight = Some(InFlight {
                index,
                revs,
                parity: k % 2,
                bytes,
                count,
            });
            if w.g1 == total * n_steps {
                break;
            }
            g0 = w.g1;
        }
        if let Some(prev) = in_flight.take() {
            self.collect(&bufs, prev, progress, sink)?;
        }
        let f = self.finish::<E>(&bufs, n, mode)?;
        bufs.reusable.set(true);
        Ok((f, bufs))
    }

    /// Steps per invocation per dispatch for `n` instances on `n_balls` balls: --dispatch-steps,
    /// or the automatic choice. That keeps each submission short and the whole dispatch near
    /// `steps_per_dispatch` instance-steps. On a CPU driver it also keeps an invocation's loop
    /// iterations (N_b per contact evaluation, five evaluations a step with the loads) inside
    /// CPU_DRIVER_LOOP_BUDGET. Any choice gives the same numbers: the state stays on the device
    /// between dispatches and each step's phases come from its revolution and step index.
    pub fn window_steps(&self, n: usize, n_balls: u32) -> u64 {
        self.window_steps_for(n, n_balls, 0, self.sched.steps_per_rev)
    }

    /// `window_steps` for `k` tangent vectors (spectrum mode) at `steps_per_rev`: a step then
    /// also evaluates the stiffness four times (N_b each) and runs 5 iterations per vector,
    /// and a revolution's Gram-Schmidt K² + 8K more.
    pub fn window_steps_for(&self, n: usize, n_balls: u32, k: u32, steps_per_rev: u32) -> u64 {
        if let Some(w) = self.dispatch_steps {
            return w as u64;
        }
        let mut cap = MAX_STEPS_PER_INVOCATION;
        let mut per_dispatch = self.steps_per_dispatch;
        if self.gpu.info.device_type == wgpu::DeviceType::Cpu {
            let (nb, k) = (n_balls as u64, k as u64);
            let per_step = if k == 0 {
                5 * nb + 2
            } else {
                8 * nb + 5 * k + 2 + (k * k + 8 * k).div_ceil(steps_per_rev.max(1) as u64)
            };
            cap = cap.min(CPU_DRIVER_LOOP_BUDGET / per_step);
            // A CPU driver takes about 10⁷ instance-steps a second: dispatches of a few tenths
            // of a second let a stop request be seen within a second.
            per_dispatch = per_dispatch.min(CPU_DRIVER_DISPATCH);
        }
        (per_dispatch / n as u64).clamp(1, cap)
    }

    /// Writes the window's control block and revolution table and submits one dispatch over all
    /// instances, followed by the copies of its `bytes` of samples and its timestamps to the
    /// staging buffers of `parity`.
    #[allow(
        clippy::too_many_arguments,
        reason = "the recording of one dispatch needs the buffers, the tables and the window's position; all are borrowed from run_window"
    )]
    fn dispatch<E: GpuReal>(
        &self,
        pipeline: &wgpu::ComputePipeline,
        bufs: &Buffers,
        tables: &Tables<E>,
        w: &Window,
        n: usize,
        total: u64,
        sched: &Schedule,
        mode: Mode,
        parity: usize,
        bytes: u64,
    ) -> Result<wgpu::SubmissionIndex> {
        let o = tables.offsets;
        let n_steps = sched.steps_per_rev as u64;
        let rev_base = w.g0 / n_steps;
        let (round_rev0, per_block, n_blocks) = match mode {
            Mode::Pairs { round, rev0, .. } => (
                (rev0 + round.first as u64) as u32,
                round.per_block,
                round.n_blocks,
            ),
            Mode::Tangent {
                rev0, per_block, ..
            } => (rev0 as u32, per_block, BLOCKS as u32),
            _ => (0, 1, 1),
        };
        let ctl = Control {
            n_instances: n as u32,
            steps_per_rev: sched.steps_per_rev,
            rev_base: rev_base as u32,
            step_begin: (w.g0 - rev_base * n_steps) as u32,
            step_end: (w.g1 - rev_base * n_steps) as u32,
            transient_revs: sched.transient_revs.min(u32::MAX as u64) as u32,
            sample_rev_begin: if matches!(mode, Mode::Resident) {
                sched.transient_revs
            } else {
                w.r0
            }
            .min(u32::MAX as u64) as u32,
            ends_run: u32::from(w.g1 == total * n_steps && w.r0 <= total),
            off_force_cos: o[0],
            off_force_sin: o[1],
            off_cage_cos: o[2],
            off_cage_sin: o[3],
            round_rev0,
            per_block,
            n_blocks,
            n_tangents: match mode {
                Mode::Tangent { k, .. } => k,
                _ => 0,
            },
        };
        let gpu = &self.gpu;
        gpu.queue
            .write_buffer(&bufs.control, 0, bytemuck::bytes_of(&ctl));
        // The revolutions whose steps the window takes.
        let revs = tables.revs(rev_base, (w.g1 - 1) / n_steps - rev_base + 1);
        gpu.queue
            .write_buffer(&bufs.revs, 0, bytemuck::cast_slice(&revs));
        let (gx, gy) = gpu.grid(n as u32);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let timestamp_writes =
                bufs.timer
                    .as_ref()
                    .map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                        query_set: set,
                        beginning_of_pass_write_index: Some(0),
                        end_of_pass_write_index: Some(1),
                    });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("rk4"),
                timestamp_writes,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bufs.bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        if bytes > 0 {
            enc.copy_buffer_to_buffer(&bufs.samples, 0, &bufs.sample_staging[parity], 0, bytes);
        }
        if let Some((set, resolve, staging)) = &bufs.timer {
            enc.resolve_query_set(set, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, &staging[parity], 0, 16);
        }
        let index = gpu.queue.submit([enc.finish()]);
        self.counts.borrow_mut().dispatches += 1;
        Ok(index)
    }

    /// Waits for a window, hands its samples to `sink`, adds its device time to `busy_s` and
    /// its instance-revolutions to `progress`.
    fn collect<E: GpuReal>(
        &self,
        bufs: &Buffers,
        f: InFlight,
        progress: &AtomicU64,
        sink: &mut dyn FnMut(&[E], usize),
    ) -> Result<()> {
        let mut maps: Vec<(&wgpu::Buffer, u64)> = Vec::new();
        if f.bytes > 0 {
            maps.push((&bufs.sample_staging[f.parity], f.bytes));
        }
        if let Some((_, _, staging)) = &bufs.timer {
            maps.push((&staging[f.parity], 16));
        }
        let data = self.gpu.map_after(f.index, &maps)?;
        if f.bytes > 0 {
            sink(bytemuck::cast_slice(&data[0]), f.count);
        }
        if bufs.timer.is_some() {
            let t: &[u64] = bytemuck::cast_slice(data.last().expect("timestamps mapped"));
            let ns =
                t[1].saturating_sub(t[0]) as f64 * self.gpu.queue.get_timestamp_period() as f64;
            self.busy_s.set(self.busy_s.get() + ns * 1e-9);
        }
        progress.fetch_add(f.revs, Ordering::Relaxed);
        Ok(())
    }

    /// Reads back what the run left on the device: statuses, final states, load totals and (with
    /// pairs) block products. An invocation the driver cut short is an error, never a result.
    fn finish<E: GpuReal>(&self, bufs: &Buffers, n: usize, mode: Mode) -> Result<Finished<E>> {
        let n_states = match mode {
            Mode::Pairs { .. } => 2 * n,
            Mode::Advance | Mode::Dense | Mode::Tangent { .. } => n,
            // Its samples end with the final states.
            Mode::Resident => 0,
        };
        let state_bytes = self.gpu.read_back(
            &bufs.state,
            ((n_states * DIM * size_of::<E>()) as u64).max(4),
        )?;
        let fin: &[E] = bytemuck::cast_slice(&state_bytes[..n_states * DIM * size_of::<E>()]);
        let finals: Vec<State<f64>> = (0..n_states)
            .map(|i| std::array::from_fn(|c| fin[i * DIM + c].to_f64()))
            .collect();
        let status: Vec<u32> =
            bytemuck::cast_slice(&self.gpu.read_back(&bufs.status, n as u64 * 4)?).to_vec();
        let slots = match mode {
            Mode::Pairs { .. } => n * BLOCKS,
            Mode::Tangent { k, .. } => n * k as usize * BLOCKS,
            _ => 0,
        };
        let blocks = if slots > 0 {
            bytemuck::cast_slice(
                &self
                    .gpu
                    .read_back(&bufs.blocks, (slots * 2 * size_of::<E>()) as u64)?,
            )
            .to_vec()
        } else {
            Vec::new()
        };
        self.counts.borrow_mut().runs += 1;
        if status.contains(&CUT_SHORT) {
            let w = self
                .dispatch_steps
                .map_or("the automatic window".to_string(), |d| {
                    format!("--dispatch-steps {d}")
                });
            return Err(Error::Gpu(format!(
                "{} ended kernel invocations before their last step with {w} (lavapipe stops all \
                    loops of an invocation after 65535 iterations); no result is reported: rerun \
                    with a smaller --dispatch-steps",
                self.gpu.info.name
            )));
        }
        Ok(Finished {
            status,
            finals,
            blocks,
        })
    }

    /// Integrates one table group's instances over the whole schedule, the samples and loads
    /// left on the device for `Resident::take`.
    fn integrate_part<E: GpuReal>(
        &self,
        insts: &[Instance],
        start: usize,
        progress: &AtomicU64,
    ) -> Result<Resident<E>> {
        let sched = self.sched;
        let states: Vec<State<f64>> = insts.iter().map(|i| i.state0).collect();
        let total = sched.total_revs();
        let (f, bufs) = self.run_window::<E>(
            insts,
            &states,
            0,
            total,
            sched,
            Mode::Resident,
            progress,
            &mut |_, _| {},
        )?;
        let steps = total * sched.steps_per_rev as u64;
        Ok(Resident {
            gpu: self.gpu.clone(),
            start,
            status: f.status,
            bufs,
            record: sched.record_revs.max(1) as usize,
            transient: sched.transient_revs,
            instants: total.saturating_sub(sched.transient_revs) * sched.steps_per_rev as u64,
            stats: StepStats {
                accepted: steps,
                rejected: 0,
                evaluations: 4 * steps,
            },
            staging: None,
            read_ok: true,
            _real: std::marker::PhantomData,
        })
    }

    /// One Benettin round of one table group in the kernel (see Engine::benettin_round).
    fn round_typed<E: GpuReal>(
        &self,
        insts: &[Instance],
        pairs: &mut Pairs<DIM>,
        rev0: u64,
        round: Round,
        xp: &mut [Vec<f64>],
        xp_cap: usize,
    ) -> Result<()> {
        let n = insts.len();
        let begin = rev0 + round.first as u64;
        let total = begin + round.periods as u64;
        // The reference is sampled after every period while some instance still wants x_p.
        let want_xp = xp.iter().any(|v| v.len() < xp_cap);
        let sched = Schedule {
            transient_revs: if want_xp { begin + 1 } else { total + 1 },
            record_revs: round.periods,
            ..self.sched
        };
        let mode = Mode::Pairs {
            round,
            rev0,
            scales: pairs.scales,
            d0: pairs.d0,
        };
        let mut take_xp = |v: &[E], sampled: usize| {
            for slot in 0..sampled {
                for (i, x) in xp.iter_mut().enumerate() {
                    if x.len() < xp_cap {
                        x.push(v[(slot * n + i) * DIM + XP].to_f64());
                    }
                }
            }
        };
        let (f, _) = self.run_window::<E>(
            insts,
            pairs.batch,
            begin,
            total,
            sched,
            mode,
            &AtomicU64::new(0),
            &mut take_xp,
        )?;
        for i in 0..n {
            if f.status[i] != 0 || !pairs.ok[i] {
                pairs.ok[i] = false;
                continue;
            }
            (pairs.batch[i], pairs.batch[n + i]) = (f.finals[i], f.finals[n + i]);
            for k in 0..round.n_blocks as usize {
                let at = 2 * (i * BLOCKS + k);
                pairs.blocks[i][round.block0 as usize + k] +=
                    log_of_product(f.blocks[at].to_f64(), f.blocks[at + 1].to_f64());
            }
        }
        Ok(())
    }
}

impl GpuEngine {
    /// The leading `k` Lyapunov exponents of each instance over `revs` revolutions from
    /// `starts` (the states at the start of revolution `rev0`, on the attractor), in the
    /// kernel's spectrum mode at this engine's precision and step: the GPU side of
    /// analysis::lyapunov_spectrum::model_spectrum (twin integrate::tangent::twin_spectrum).
    /// `scales` makes the tangent vectors dimensionless (one displacement scale and one
    /// velocity scale per instance). None for an instance whose state or vectors blew up.
    pub fn lyapunov_spectrum(
        &self,
        insts: &[Instance],
        starts: &[State<f64>],
        rev0: u64,
        k: usize,
        revs: u32,
        scales: &[State<f64>],
    ) -> Result<Vec<Option<SpectrumEstimate>>> {
        if !(1..=DIM).contains(&k) {
            return Err(Error::arg(
                "--lyapunov-spectrum",
                format!("asks for {k} exponents; the state has 1 to {DIM}"),
            ));
        }
        if !two_scales(scales) || revs == 0 || rev0 + revs as u64 >= u32::MAX as u64 {
            return Err(Error::Gpu(
                "a spectrum on the GPU needs one displacement scale and one velocity scale per \
                    instance, and 1 to 2^32 - 1 revolutions in all"
                    .into(),
            ));
        }
        let mut out = Vec::with_capacity(insts.len());
        for g in table_groups(insts) {
            out.extend(match self.precision {
                Precision::F32 => self.spectrum_typed::<f32>(
                    &insts[g.clone()],
                    &starts[g.clone()],
                    rev0,
                    k,
                    revs,
                    &scales[g.clone()],
                )?,
                Precision::F64 => self.spectrum_typed::<f64>(
                    &insts[g.clone()],
                    &starts[g.clone()],
                    rev0,
                    k,
                    revs,
                    &scales[g.clone()],
                )?,
            });
        }
        Ok(out)
    }

    fn spectrum_typed<E: GpuReal>(
        &self,
        insts: &[Instance],
        starts: &[State<f64>],
        rev0: u64,
        k: usize,
        revs: u32,
        scales: &[State<f64>],
    ) -> Result<Vec<Option<SpectrumEstimate>>> {
        let total = rev0 + revs as u64;
        // No samples: the sampling starts after the run's end.
        let sched = Schedule {
            transient_revs: total + 1,
            record_revs: revs,
            ..self.sched
        };
        let mode = Mode::Tangent {
            k: k as u32,
            rev0,
            per_block: (revs / BLOCKS as u32).max(1),
            scales,
        };
        let (f, _) = self.run_window::<E>(
            insts,
            starts,
            rev0,
            total,
            sched,
            mode,
            &AtomicU64::new(0),
            &mut |_, _| {},
        )?;
        Ok((0..insts.len())
            .map(|i| {
                (f.status[i] == 0).then(|| {
                    let blocks: Vec<[f64; BLOCKS]> = (0..k)
                        .map(|j| {
                            std::array::from_fn(|b| {
                                let at = 2 * ((i * k + j) * BLOCKS + b);
                                log_of_product(f.blocks[at].to_f64(), f.blocks[at + 1].to_f64())
                            })
                        })
                        .collect();
                    estimate_from_blocks(&blocks, revs)
                })
            })
            .collect())
    }
}

/// Whether every scale has one displacement value and one velocity value: all the kernel's
/// Instance holds (scale_x, scale_v) for a pair's separation or a tangent vector.
fn two_scales(scales: &[State<f64>]) -> bool {
    scales
        .iter()
        .all(|s| s[..6].iter().all(|v| *v == s[0]) && s[6..].iter().all(|v| *v == s[DIM - 1]))
}

/// Host-side counts of the GPU work, for run.json: kernel runs (one per chunk, advance or
/// Benettin round) and the dispatches they took.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct GpuCounts {
    pub runs: u64,
    pub dispatches: u64,
}

/// The kernel's view of one instance.
fn gpu_instance<E: GpuReal>(p: &KernelInputs<E>) -> GpuInstance<E> {
    let c = &p.consts;
    GpuInstance {
        h: p.h,
        a_unb: c.a_unb,
        gamma: c.gamma,
        cage_cos0: p.cage0.0,
        cage_sin0: p.cage0.1,
        inv_m_r: c.inv_m_r,
        inv_m_l: c.inv_m_l,
        inv_m_p: c.inv_m_p,
        k: c.k,
        c_p: c.c_p,
        c_b: c.c_b,
        k_b: c.k_b,
        g: c.g,
        scale_x: E::zero(),
        scale_v: E::zero(),
        d0: E::zero(),
    }
}

/// The kernel's load totals as the CPU paths keep them.
fn load_totals<E: GpuReal>(l: &GpuLoads<E>, instants: u64) -> LoadTotals {
    let f = |v: E| v.to_f64();
    LoadTotals {
        peak_f2: [f(l.peak_f2_r), f(l.peak_f2_l)],
        peak_q: [f(l.peak_q_r), f(l.peak_q_l)],
        sum_fx: [f(l.sum_fx_r), f(l.sum_fx_l)],
        sum_fy: [f(l.sum_fy_r), f(l.sum_fy_l)],
        loaded: [l.loaded_r as f64, l.loaded_l as f64],
        unloaded: [l.unloaded_r as u64, l.unloaded_l as u64],
        instants,
    }
}

/// Appends the `sampled` slots of the slot-major sample data (slot s of instance i at
/// (s·n + i)·DIM) to every instance's samples, instances in parallel.
fn unpack_samples<E: GpuReal>(vals: &[E], results: &mut [InstanceResult], sampled: usize) {
    let n = results.len();
    results.par_iter_mut().enumerate().for_each(|(i, r)| {
        for slot in 0..sampled {
            let base = (slot * n + i) * DIM;
            r.samples
                .push(std::array::from_fn(|c| vals[base + c].to_f64()));
        }
    });
}

impl Engine for GpuEngine {
    fn precision(&self) -> Precision {
        self.precision
    }
    fn info(&self) -> BackendInfo {
        let device_busy_s = self.gpu.has_timestamps.then(|| self.busy_s.get());
        let (c, pool) = (self.counts(), self.gpu.pool.counts());
        BackendInfo {
            dispatch_steps: self.dispatch_steps,
            device_busy_s,
            kernel_runs: Some(c.runs),
            buffers_created: Some(pool.created),
            buffers_reused: Some(pool.reused),
            dispatches: Some(c.dispatches),
            ..BackendInfo::gpu(&self.gpu.info, &self.reason)
        }
    }
    fn chunk_size(&self) -> usize {
        self.max_chunk
    }
    fn advance(&mut self, insts: &[Instance], states: &mut [State<f64>], rev: u64) -> Result<()> {
        // No sampling: the "transient" ends after the window.
        let sched = Schedule {
            transient_revs: rev + 2,
            record_revs: 1,
            ..self.sched
        };
        let p = AtomicU64::new(0);
        for g in table_groups(insts) {
            let (insts, states) = (&insts[g.clone()], &mut states[g]);
            let (status, finals) = match self.precision {
                Precision::F32 => self
                    .run_window::<f32>(
                        insts,
                        states,
                        rev,
                        rev + 1,
                        sched,
                        Mode::Advance,
                        &p,
                        &mut |_, _| {},
                    )
                    .map(|f| (f.0.status, f.0.finals))?,
                Precision::F64 => self
                    .run_window::<f64>(
                        insts,
                        states,
                        rev,
                        rev + 1,
                        sched,
                        Mode::Advance,
                        &p,
                        &mut |_, _| {},
                    )
                    .map(|f| (f.0.status, f.0.finals))?,
            };
            for ((s, f), st) in states.iter_mut().zip(finals).zip(status) {
                *s = if st == 0 && is_sane(f.iter().copied()) {
                    f
                } else {
                    [f64::NAN; DIM]
                };
            }
        }
        Ok(())
    }
    fn dense_xp(
        &mut self,
        insts: &[Instance],
        starts: &[State<f64>],
        rev0: u64,
        revs: u64,
        steps_per_rev: u32,
    ) -> Result<Vec<Vec<f64>>> {
        let sched = Schedule {
            steps_per_rev,
            transient_revs: rev0 + revs + 1,
            record_revs: 1,
        };
        let mut out: Vec<Vec<f64>> = insts
            .iter()
            .map(|_| Vec::with_capacity((revs * steps_per_rev as u64) as usize))
            .collect();
        for g in table_groups(insts) {
            let (gi, gs, go) = (&insts[g.clone()], &starts[g.clone()], &mut out[g]);
            let m = gi.len();
            let p = AtomicU64::new(0);
            match self.precision {
                Precision::F32 => {
                    let mut take = |v: &[f32], steps: usize| {
                        (0..steps).for_each(|l| {
                            go.iter_mut()
                                .enumerate()
                                .for_each(|(i, x)| x.push(v[l * m + i] as f64))
                        })
                    };
                    self.run_window::<f32>(
                        gi,
                        gs,
                        rev0,
                        rev0 + revs,
                        sched,
                        Mode::Dense,
                        &p,
                        &mut take,
                    )?;
                }
                Precision::F64 => {
                    let mut take = |v: &[f64], steps: usize| {
                        (0..steps).for_each(|l| {
                            go.iter_mut()
                                .enumerate()
                                .for_each(|(i, x)| x.push(v[l * m + i]))
                        })
                    };
                    self.run_window::<f64>(
                        gi,
                        gs,
                        rev0,
                        rev0 + revs,
                        sched,
                        Mode::Dense,
                        &p,
                        &mut take,
                    )?;
                }
            }
        }
        Ok(out)
    }
    fn benettin_round(
        &mut self,
        insts: &[Instance],
        pairs: &mut Pairs<DIM>,
        rev0: u64,
        round: Round,
        xp: &mut [Vec<f64>],
        xp_cap: usize,
    ) -> Result<()> {
        if !two_scales(pairs.scales) {
            return Err(Error::Gpu(
                "Benettin pairs on the GPU need one displacement scale and one \
                velocity scale per instance"
                    .into(),
            ));
        }
        let n = insts.len();
        for g in table_groups(insts) {
            // The group's pairs, as a contiguous Pairs of their own.
            let mut batch: Vec<State<f64>> = pairs.batch[g.clone()]
                .iter()
                .chain(&pairs.batch[n + g.start..n + g.end])
                .copied()
                .collect();
            let mut sub = Pairs {
                batch: &mut batch,
                scales: &pairs.scales[g.clone()],
                d0: pairs.d0,
                blocks: &mut pairs.blocks[g.clone()],
                ok: &mut pairs.ok[g.clone()],
            };
            match self.precision {
                Precision::F32 => self.round_typed::<f32>(
                    &insts[g.clone()],
                    &mut sub,
                    rev0,
                    round,
                    &mut xp[g.clone()],
                    xp_cap,
                )?,
                Precision::F64 => self.round_typed::<f64>(
                    &insts[g.clone()],
                    &mut sub,
                    rev0,
                    round,
                    &mut xp[g.clone()],
                    xp_cap,
                )?,
            }
            let m = g.len();
            pairs.batch[g.clone()].copy_from_slice(&batch[..m]);
            pairs.batch[n + g.start..n + g.end].copy_from_slice(&batch[m..]);
        }
        Ok(())
    }
    fn batch_size(&self) -> usize {
        self.host_batch
    }
    fn run_chunk(
        &mut self,
        insts: &[Instance],
        progress: &AtomicU64,
    ) -> Result<Vec<InstanceResult>> {
        let mut out = Vec::with_capacity(insts.len());
        for part in insts.chunks(self.max_chunk) {
            let mut pending = self.integrate(part, progress)?;
            out.extend(pending.take(0..part.len())?);
        }
        Ok(out)
    }
    fn integrate(&mut self, insts: &[Instance], progress: &AtomicU64) -> Result<Box<dyn Pending>> {
        #[cfg(feature = "fault-injection")]
        super::fault::check(super::fault::Site::Chunk)?;
        // One table group per kernel run: the phase and ball tables are shared by a dispatch.
        let mut parts: Vec<Box<dyn Part>> = Vec::new();
        for g in table_groups(insts) {
            let mut at = g.start;
            for part in insts[g.clone()].chunks(self.max_chunk) {
                parts.push(match self.precision {
                    Precision::F32 => Box::new(self.integrate_part::<f32>(part, at, progress)?),
                    Precision::F64 => Box::new(self.integrate_part::<f64>(part, at, progress)?),
                });
                at += part.len();
            }
        }
        Ok(Box::new(GpuPending {
            parts,
            len: insts.len(),
        }))
    }
}

/// One kernel run's results on the device: every sample of the record window (slot-major), the
/// load totals, and the statuses read at its end.
struct Resident<E> {
    gpu: std::sync::Arc<Gpu>,
    /// Index of its first instance in the chunk.
    start: usize,
    status: Vec<u32>,
    bufs: Buffers,
    record: usize,
    transient: u64,
    instants: u64,
    stats: StepStats,
    /// Staging for the samples and the loads of one batch, reused batch after batch.
    staging: Option<(wgpu::Buffer, wgpu::Buffer, usize)>,
    /// Whether the last read through `staging` completed (the buffers are unmapped), so that
    /// they may go back to the pool.
    read_ok: bool,
    _real: std::marker::PhantomData<E>,
}

impl<E> Drop for Resident<E> {
    fn drop(&mut self) {
        if let (Some((ss, ls, _)), true) = (self.staging.take(), self.read_ok) {
            self.gpu.pool.give(ss);
            self.gpu.pool.give(ls);
        }
    }
}

/// A kernel run's results, whatever its precision.
trait Part {
    fn start(&self) -> usize;
    fn len(&self) -> usize;
    /// Results of its instances `range` (local indices).
    fn take(&mut self, range: std::ops::Range<usize>) -> Result<Vec<InstanceResult>>;
}

impl<E: GpuReal> Part for Resident<E> {
    fn start(&self) -> usize {
        self.start
    }
    fn len(&self) -> usize {
        self.status.len()
    }
    fn take(&mut self, range: std::ops::Range<usize>) -> Result<Vec<InstanceResult>> {
        let (n, m, r) = (self.len(), range.len(), self.record);
        let sample = (DIM * size_of::<E>()) as u64;
        let load = size_of::<GpuLoads<E>>() as u64;
        if self.staging.as_ref().is_none_or(|s| s.2 < m) {
            if let (Some((ss, ls, _)), true) = (self.staging.take(), self.read_ok) {
                self.gpu.pool.give(ss);
                self.gpu.pool.give(ls);
            }
            self.staging = Some((
                self.gpu.staging(m as u64 * r as u64 * sample),
                self.gpu.staging(m as u64 * load),
                m,
            ));
        }
        let (ss, ls, _) = self.staging.as_ref().expect("just made");
        // Slot s of instance i sits at s·n + i: one copy per recorded revolution.
        let mut copies: Vec<(&wgpu::Buffer, u64, &wgpu::Buffer, u64, u64)> = (0..r as u64)
            .map(|s| {
                (
                    &self.bufs.samples,
                    (s * n as u64 + range.start as u64) * sample,
                    ss,
                    s * m as u64 * sample,
                    m as u64 * sample,
                )
            })
            .collect();
        copies.push((
            &self.bufs.loads,
            range.start as u64 * load,
            ls,
            0,
            m as u64 * load,
        ));
        self.read_ok = false;
        let data = self.gpu.copy_and_map(
            &copies,
            &[(ss, m as u64 * r as u64 * sample), (ls, m as u64 * load)],
        )?;
        self.read_ok = true;
        let mut results: Vec<InstanceResult> = (0..m)
            .map(|_| InstanceResult::recording(r as u32))
            .collect();
        unpack_samples::<E>(bytemuck::cast_slice(&data[0]), &mut results, r);
        let loads = E::loads_from_bytes(&data[1]);
        for (k, res) in results.iter_mut().enumerate() {
            let status = self.status[range.start + k];
            res.stats = self.stats;
            res.loads = load_totals(&loads[k], self.instants).finish();
            // The kernel flags divergence; the host re-checks every sample (a driver may assume
            // no NaN and fold the kernel's test away).
            let bad_sample = res.samples.iter().position(|s| !is_sane(s.iter().copied()));
            if status != 0 {
                *res = InstanceResult::failed(
                    Status::Diverged {
                        rev: status as u64 - 1,
                    },
                    self.stats,
                );
            } else if let Some(p) = bad_sample {
                *res = InstanceResult::failed(
                    Status::Diverged {
                        rev: self.transient + p as u64,
                    },
                    self.stats,
                );
            }
        }
        Ok(results)
    }
}

/// A chunk integrated on the GPU: its kernel runs, in instance order.
struct GpuPending {
    parts: Vec<Box<dyn Part>>,
    len: usize,
}

impl Pending for GpuPending {
    fn len(&self) -> usize {
        self.len
    }
    fn take(&mut self, range: std::ops::Range<usize>) -> Result<Vec<InstanceResult>> {
        let mut out = Vec::with_capacity(range.len());
        for p in &mut self.parts {
            let (a, b) = (
                range.start.max(p.start()),
                range.end.min(p.start() + p.len()),
            );
            if a < b {
                out.extend(p.take(a - p.start()..b - p.start())?);
            }
        }
        Ok(out)
    }
}
