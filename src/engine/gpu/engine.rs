//! The GPU engine: shaders/rk4.wgsl run through wgpu, one invocation per instance, with the state
//! kept on the device across dispatches of a bounded number of steps and the stroboscopic samples
//! read back dispatch by dispatch.

use super::device::Gpu;
use super::kernel::{Control, GpuInstance, GpuLoads, GpuReal, shader_source};
use crate::engine::backend::{BackendInfo, Engine};
use crate::error::{Error, Result};
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Instance, InstanceResult, Precision, Schedule, Status, is_sane, table_groups};
use crate::integrate::fixed::{KernelInputs, PhaseTable, rev_cage};
use crate::integrate::loads::LoadTotals;
use crate::model::config::ModelParams;
use crate::model::equations::{Balls, DIM, State};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// The RK4 ensemble on the GPU.
pub struct GpuEngine {
    pub gpu: Gpu,
    pub precision: Precision,
    pub sched: Schedule,
    /// The kernel source in this engine's precision, and its pipelines by ball count: N_BALLS
    /// is a pipeline-overridable constant, so the driver sees the ball loop's trip count and
    /// can unroll it (2.9x faster on lavapipe).
    source: String,
    pipelines: std::cell::RefCell<Vec<(u32, wgpu::ComputePipeline)>>,
    reason: String,
    /// Upper bound on instance-steps per dispatch (keeps each submission short).
    pub steps_per_dispatch: u64,
    /// Upper bound on instances per chunk (host memory for samples, device limits).
    pub max_chunk: usize,
    /// RK4 steps each invocation takes per dispatch (--dispatch-steps); None: automatic.
    pub dispatch_steps: Option<u32>,
    /// Device time spent in the kernel so far, from timestamp queries around each dispatch, s.
    busy_s: std::cell::Cell<f64>,
}

/// Most RK4 steps one invocation takes in one dispatch.
pub const MAX_STEPS_PER_INVOCATION: u64 = 1024;

/// Loop iterations one invocation may run in all on lavapipe: gallivm stops every loop of a
/// shader invocation, silently, once LP_MAX_TGSI_LOOP_ITERATIONS = 65535 iterations have run
/// (shared by all loops). Kept below it with room for the sample and state loops.
pub const CPU_DRIVER_LOOP_BUDGET: u64 = 60_000;

/// The kernel's status value for an invocation that ended before its last step.
const CUT_SHORT: u32 = u32::MAX;

/// Host memory the samples of one chunk may take, bytes.
const HOST_SAMPLE_BUDGET: u64 = 1 << 30;

/// The read-only tables of one run, in kernel precision (computed in f64 on the host, so the
/// kernel calls no transcendental function), and where each starts in the table buffer.
struct Tables<E> {
    values: Vec<E>,
    /// Offsets of force cos/sin, cage cos/sin, ball cos/sin and per-revolution cage cos/sin.
    offsets: [u32; 8],
    n_balls: u32,
}

impl<E: GpuReal> Tables<E> {
    /// For instances that share the tables of `p` (ModelParams::table_key).
    fn new(p: &ModelParams, steps_per_rev: u32, total_revs: u64) -> Self {
        let ratio = p.cage_ratio;
        let pt = PhaseTable::<E>::new(steps_per_rev, ratio);
        let balls = Balls::<E>::new(p.n_b);
        let revs: Vec<(E, E)> = (0..=total_revs).map(|r| rev_cage::<E>(ratio, r)).collect();
        let rev_cos: Vec<E> = revs.iter().map(|r| r.0).collect();
        let rev_sin: Vec<E> = revs.iter().map(|r| r.1).collect();
        let parts: [&[E]; 8] =
            [&pt.force_cos, &pt.force_sin, &pt.cage_cos, &pt.cage_sin, &balls.cos[..balls.n], &balls.sin[..balls.n], &rev_cos, &rev_sin];
        let mut values = Vec::new();
        let offsets = parts.map(|p| {
            let off = values.len() as u32;
            values.extend_from_slice(p);
            off
        });
        Tables { values, offsets, n_balls: balls.n as u32 }
    }
}

/// The device buffers of one window of instances, bound to the kernel in binding order.
struct Buffers {
    state: wgpu::Buffer,
    samples: wgpu::Buffer,
    /// Where the samples are copied to be read, reused for every window.
    sample_staging: wgpu::Buffer,
    status: wgpu::Buffer,
    loads: wgpu::Buffer,
    control: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// Timestamps before and after each dispatch, and where they resolve to (when supported).
    timer: Option<(wgpu::QuerySet, wgpu::Buffer)>,
}

impl Buffers {
    fn new<E: GpuReal>(engine: &GpuEngine, pipeline: &wgpu::ComputePipeline, tables: &Tables<E>, insts: &[Instance], start: &[State<f64>], slots: u64) -> Buffers {
        let gpu = &engine.gpu;
        let ginst: Vec<GpuInstance<E>> = insts.iter().map(|i| gpu_instance(&KernelInputs::new(i, engine.sched.steps_per_rev))).collect();
        let state0: Vec<E> = start.iter().flat_map(|s| s.map(E::from_f64)).collect();
        let copy = wgpu::BufferUsages::COPY_SRC;
        let none = wgpu::BufferUsages::empty();
        let b_tables = gpu.storage("tables", bytemuck::cast_slice(&tables.values), none);
        let b_inst = gpu.storage("instances", E::instance_bytes(&ginst), none);
        let state = gpu.storage("state", bytemuck::cast_slice(&state0), copy);
        let status = gpu.storage("status", bytemuck::cast_slice(&vec![0u32; insts.len()]), copy);
        let loads = gpu.storage("loads", &vec![0u8; insts.len() * std::mem::size_of::<GpuLoads<E>>()], copy);
        let sample_bytes = insts.len() as u64 * slots * DIM as u64 * std::mem::size_of::<E>() as u64;
        let buffer = |label, size, usage| gpu.device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false });
        let samples = buffer("samples", sample_bytes, wgpu::BufferUsages::STORAGE | copy);
        let sample_staging = gpu.staging(sample_bytes);
        let control = buffer("control", std::mem::size_of::<Control>() as u64, wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST);
        let layout = pipeline.get_bind_group_layout(0);
        let entries: Vec<wgpu::BindGroupEntry> = [&control, &b_tables, &b_inst, &state, &samples, &status, &loads]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("rk4"), layout: &layout, entries: &entries });
        let timer = gpu.has_timestamps.then(|| {
            let set = gpu.device.create_query_set(&wgpu::QuerySetDescriptor { label: Some("dispatch time"), ty: wgpu::QueryType::Timestamp, count: 2 });
            (set, buffer("timestamps", 16, wgpu::BufferUsages::QUERY_RESOLVE | copy))
        });
        Buffers { state, samples, sample_staging, status, loads, control, bind, timer }
    }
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
        let inner = if r0 * n_steps < g1 { (g1 - 1) / n_steps + 1 - r0 } else { 0 };
        let sampled = if r0 > total_revs { 0 } else { inner + u64::from(g1 == total_steps) };
        Window { g0, g1, r0, sampled }
    }
}

impl GpuEngine {
    pub fn new(gpu: Gpu, precision: Precision, sched: Schedule, reason: String) -> Result<GpuEngine> {
        if (sched.total_revs() + 1) * sched.steps_per_rev as u64 >= u32::MAX as u64 {
            return Err(Error::arg("--transient-revs", "the GPU path counts steps in 32 bits: (revolutions x steps per revolution) must stay below 2^32"));
        }
        let source = match precision {
            Precision::F32 => shader_source::<f32>(),
            Precision::F64 => {
                if !gpu.has_f64 {
                    return Err(Error::Gpu(format!("{} has no SHADER_F64; use --precision f32", gpu.info.name)));
                }
                shader_source::<f64>()
            }
        };
        let per_instance_host = sched.record_revs.max(1) as u64 * (DIM as u64 * 8 + 8);
        let size = if precision == Precision::F32 { 4 } else { 8 };
        let slots = (MAX_STEPS_PER_INVOCATION / sched.steps_per_rev as u64 + 2).min(sched.record_revs.max(1) as u64);
        let per_instance_dev = DIM as u64 * size * slots;
        let by_dev = gpu.limits.max_storage_buffer_binding_size as u64 / per_instance_dev;
        let max_chunk = (HOST_SAMPLE_BUDGET / per_instance_host).min(by_dev).clamp(super::kernel::WORKGROUP as u64, 1 << 22) as usize;
        let engine = GpuEngine {
            gpu,
            precision,
            sched,
            source,
            pipelines: Default::default(),
            reason,
            steps_per_dispatch: 1 << 26,
            max_chunk,
            dispatch_steps: None,
            busy_s: Default::default(),
        };
        // The preset's ball count now, so that a shader error surfaces at construction.
        engine.pipeline(8)?;
        Ok(engine)
    }

    /// The kernel's pipeline for `n_balls` balls, built on first use.
    fn pipeline(&self, n_balls: u32) -> Result<wgpu::ComputePipeline> {
        if let Some((_, p)) = self.pipelines.borrow().iter().find(|(n, _)| *n == n_balls) {
            return Ok(p.clone());
        }
        let label = format!("rk4 {:?} N_b={n_balls}", self.precision);
        let p = self.gpu.pipeline(&label, &self.source, &[("N_BALLS", n_balls as f64)])?;
        self.pipelines.borrow_mut().push((n_balls, p.clone()));
        Ok(p)
    }

    /// Integrates from `start` (the states at the beginning of revolution `rev_begin`) up to the
    /// beginning of revolution `total`, sampling from revolution `sched.transient_revs` on; returns
    /// the samples and the final states.
    fn run_window<E: GpuReal>(
        &self,
        insts: &[Instance],
        start: &[State<f64>],
        rev_begin: u64,
        total: u64,
        sched: Schedule,
        progress: &AtomicU64,
    ) -> Result<(Vec<InstanceResult>, Vec<State<f64>>)> {
        let n = insts.len();
        let n_steps = sched.steps_per_rev as u64;
        let tables = Tables::<E>::new(&insts[0].params, sched.steps_per_rev, total);
        let instants = total.saturating_sub(sched.transient_revs) * n_steps;
        if instants * tables.n_balls as u64 >= u32::MAX as u64 {
            return Err(Error::arg("--record-revs", "the GPU path counts loaded balls in 32 bits: (recorded revolutions x steps per revolution x balls) must stay below 2^32"));
        }
        let window = self.window_steps(n, tables.n_balls);
        let slots = (window / n_steps + 2).min(sched.record_revs.max(1) as u64);
        let pipeline = self.pipeline(tables.n_balls)?;
        let bufs = Buffers::new::<E>(self, &pipeline, &tables, insts, start, slots);
        let mut results: Vec<InstanceResult> = (0..n).map(|_| InstanceResult::recording(sched.record_revs)).collect();
        let mut g0 = rev_begin * n_steps;
        loop {
            let w = Window::new(g0, (g0 + window).min(total * n_steps), n_steps, total, &sched);
            debug_assert!(w.sampled <= slots);
            self.dispatch(&pipeline, &bufs, &tables, &w, n, total, &sched)?;
            if w.sampled > 0 {
                // Only the slots this window wrote: they lead the slot-major buffer.
                let bytes = w.sampled * (n * DIM * std::mem::size_of::<E>()) as u64;
                let data = self.gpu.read_back_via(&bufs.samples, &bufs.sample_staging, bytes)?;
                unpack_samples::<E>(&data, &mut results, w.sampled as usize);
            } else {
                self.wait()?;
            }
            self.time_dispatch(&bufs)?;
            // Progress in instance-revolutions, from dispatch boundaries.
            progress.fetch_add((w.g1 / n_steps - w.g0 / n_steps) * n as u64, Ordering::Relaxed);
            if w.g1 == total * n_steps {
                break;
            }
            g0 = w.g1;
        }
        let finals = self.finish::<E>(&bufs, &mut results, (total - rev_begin) * n_steps, instants, &sched)?;
        Ok((results, finals))
    }

    /// Steps per invocation per dispatch for `n` instances on `n_balls` balls: --dispatch-steps,
    /// or the automatic choice. That keeps each submission short and the whole dispatch near
    /// `steps_per_dispatch` instance-steps. On a CPU driver it also keeps an invocation's loop
    /// iterations (N_b per contact evaluation, five evaluations a step with the loads) inside
    /// CPU_DRIVER_LOOP_BUDGET. Any choice gives the same numbers: the state stays on the device
    /// between dispatches and each step's phases come from its global index.
    pub fn window_steps(&self, n: usize, n_balls: u32) -> u64 {
        if let Some(w) = self.dispatch_steps {
            return w as u64;
        }
        let mut cap = MAX_STEPS_PER_INVOCATION;
        if self.gpu.info.device_type == wgpu::DeviceType::Cpu {
            cap = cap.min(CPU_DRIVER_LOOP_BUDGET / (5 * n_balls as u64 + 2));
        }
        (self.steps_per_dispatch / n as u64).clamp(1, cap)
    }

    /// Writes the window's control block and submits one dispatch over all instances.
    #[allow(clippy::too_many_arguments)]
    fn dispatch<E: GpuReal>(&self, pipeline: &wgpu::ComputePipeline, bufs: &Buffers, tables: &Tables<E>, w: &Window, n: usize, total: u64, sched: &Schedule) -> Result<()> {
        let o = tables.offsets;
        let ctl = Control {
            n_instances: n as u32,
            steps_per_rev: sched.steps_per_rev,
            step_begin: w.g0 as u32,
            step_end: w.g1 as u32,
            total_revs: total as u32,
            transient_revs: sched.transient_revs.min(u32::MAX as u64) as u32,
            sample_rev_begin: w.r0 as u32,
            off_force_cos: o[0],
            off_force_sin: o[1],
            off_cage_cos: o[2],
            off_cage_sin: o[3],
            off_ball_cos: o[4],
            off_ball_sin: o[5],
            off_rev_cos: o[6],
            off_rev_sin: o[7],
            _pad: 0,
        };
        let gpu = &self.gpu;
        gpu.queue.write_buffer(&bufs.control, 0, bytemuck::bytes_of(&ctl));
        let (gx, gy) = gpu.grid(n as u32);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let timestamp_writes = bufs.timer.as_ref().map(|(set, _)| wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rk4"), timestamp_writes });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bufs.bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        if let Some((set, resolve)) = &bufs.timer {
            enc.resolve_query_set(set, 0..2, resolve, 0);
        }
        gpu.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Adds the last dispatch's device time to `busy_s` (after it has completed).
    fn time_dispatch(&self, bufs: &Buffers) -> Result<()> {
        if let Some((_, resolve)) = &bufs.timer {
            let bytes = self.gpu.read_back(resolve, 16)?;
            let t: &[u64] = bytemuck::cast_slice(&bytes);
            let ns = t[1].saturating_sub(t[0]) as f64 * self.gpu.queue.get_timestamp_period() as f64;
            self.busy_s.set(self.busy_s.get() + ns * 1e-9);
        }
        Ok(())
    }

    fn wait(&self) -> Result<()> {
        self.gpu
            .device
            .poll(wgpu::PollType::Wait { submission_index: None, timeout: None })
            .map_err(|e| Error::Gpu(format!("poll: {e}")))?;
        self.gpu.check_errors()
    }

    /// Reads the final states, statuses and load totals back and marks diverged instances;
    /// `steps` is the number of steps each instance took, `instants` the step ends of its record
    /// window.
    fn finish<E: GpuReal>(&self, bufs: &Buffers, results: &mut [InstanceResult], steps: u64, instants: u64, sched: &Schedule) -> Result<Vec<State<f64>>> {
        let n = results.len();
        let state_bytes = self.gpu.read_back(&bufs.state, n as u64 * DIM as u64 * std::mem::size_of::<E>() as u64)?;
        let fin: &[E] = bytemuck::cast_slice(&state_bytes);
        let finals: Vec<State<f64>> = (0..n).map(|i| std::array::from_fn(|c| fin[i * DIM + c].to_f64())).collect();
        let status_bytes = self.gpu.read_back(&bufs.status, n as u64 * 4)?;
        let status: &[u32] = bytemuck::cast_slice(&status_bytes);
        let load_bytes = self.gpu.read_back(&bufs.loads, n as u64 * std::mem::size_of::<GpuLoads<E>>() as u64)?;
        let loads = E::loads_from_bytes(&load_bytes);
        let stats = StepStats { accepted: steps, rejected: 0, evaluations: 4 * steps };
        if status.contains(&CUT_SHORT) {
            let w = self.dispatch_steps.map_or("the automatic window".to_string(), |d| format!("--dispatch-steps {d}"));
            return Err(Error::Gpu(format!(
                "{} ended kernel invocations before their last step with {w} (lavapipe stops all loops of an invocation after 65535 iterations); no result is reported: rerun with a smaller --dispatch-steps",
                self.gpu.info.name
            )));
        }
        for (i, r) in results.iter_mut().enumerate() {
            r.stats = stats;
            r.loads = load_totals(&loads[i], instants).finish();
            // The kernel flags divergence; the host re-checks every sample (a driver may assume
            // no NaN and fold the kernel's test away).
            let bad_sample = r.samples.iter().position(|s| !is_sane(s.iter().copied()));
            if status[i] != 0 {
                *r = InstanceResult::failed(Status::Diverged { rev: status[i] as u64 - 1 }, stats);
            } else if let Some(p) = bad_sample {
                *r = InstanceResult::failed(Status::Diverged { rev: sched.transient_revs + p as u64 }, stats);
            }
        }
        Ok(finals)
    }

    fn run_typed<E: GpuReal>(&self, insts: &[Instance], progress: &AtomicU64) -> Result<Vec<InstanceResult>> {
        let start: Vec<State<f64>> = insts.iter().map(|i| i.state0).collect();
        Ok(self.run_window::<E>(insts, &start, 0, self.sched.total_revs(), self.sched, progress)?.0)
    }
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
        _pad: [E::zero(); 3],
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
fn unpack_samples<E: GpuReal>(bytes: &[u8], results: &mut [InstanceResult], sampled: usize) {
    let vals: &[E] = bytemuck::cast_slice(bytes);
    let n = results.len();
    results.par_iter_mut().enumerate().for_each(|(i, r)| {
        for slot in 0..sampled {
            let base = (slot * n + i) * DIM;
            r.samples.push(std::array::from_fn(|c| vals[base + c].to_f64()));
        }
    });
}

impl Engine for GpuEngine {
    fn precision(&self) -> Precision {
        self.precision
    }
    fn info(&self) -> BackendInfo {
        let device_busy_s = self.gpu.has_timestamps.then(|| self.busy_s.get());
        BackendInfo { dispatch_steps: self.dispatch_steps, device_busy_s, ..BackendInfo::gpu(&self.gpu.info, &self.reason) }
    }
    fn chunk_size(&self) -> usize {
        self.max_chunk
    }
    fn advance(&mut self, insts: &[Instance], states: &mut [State<f64>], rev: u64) -> Result<()> {
        // No sampling: the "transient" ends after the window.
        let sched = Schedule { transient_revs: rev + 2, record_revs: 1, ..self.sched };
        let p = AtomicU64::new(0);
        for g in table_groups(insts) {
            let (insts, states) = (&insts[g.clone()], &mut states[g]);
            let (res, fin) = match self.precision {
                Precision::F32 => self.run_window::<f32>(insts, states, rev, rev + 1, sched, &p)?,
                Precision::F64 => self.run_window::<f64>(insts, states, rev, rev + 1, sched, &p)?,
            };
            for ((s, f), r) in states.iter_mut().zip(fin).zip(res) {
                *s = if r.status.is_ok() { f } else { [f64::NAN; DIM] };
            }
        }
        Ok(())
    }
    fn run_chunk(&mut self, insts: &[Instance], progress: &AtomicU64) -> Result<Vec<InstanceResult>> {
        let mut out = Vec::with_capacity(insts.len());
        // One table group per window: the phase and ball tables are shared by a dispatch.
        let groups = table_groups(insts);
        for part in groups.iter().flat_map(|g| insts[g.clone()].chunks(self.max_chunk)) {
            out.extend(match self.precision {
                Precision::F32 => self.run_typed::<f32>(part, progress)?,
                Precision::F64 => self.run_typed::<f64>(part, progress)?,
            });
        }
        Ok(out)
    }
}
