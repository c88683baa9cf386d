//! `GpuEngine`: what the GPU engine holds, how large its chunks and host batches are, and its
//! kernel pipelines.
//!
//! The engine runs shaders/rk4.wgsl through wgpu, one invocation per instance, with the state kept
//! on the device across dispatches of a bounded number of steps; the other files of engine/gpu/
//! hold one job each of a kernel run (see mod.rs).

use super::device::Gpu;
use super::kernel::shader_source;
use super::mode::Mode;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Precision, Schedule};
use crate::model::equations::DIM;

/// The RK4 ensemble on the GPU.
pub struct GpuEngine {
    pub gpu: std::sync::Arc<Gpu>,
    pub precision: Precision,
    pub sched: Schedule,
    /// The kernel's pipelines by ball count and mode. The ball count and directions are
    /// constants of each pipeline's source, so the driver unrolls the ball loop (2.9x faster on
    /// lavapipe) and folds the directions in (1.3-1.4x more).
    pipelines: std::cell::RefCell<Vec<((u32, u8), wgpu::ComputePipeline)>>,
    pub(super) reason: String,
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
    pub(super) busy_s: std::cell::Cell<f64>,
    pub(super) counts: std::cell::RefCell<GpuCounts>,
}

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

    /// Instances per Benettin kernel run that keeps a dense window of `dense_steps` values an
    /// instance on the device: the window within a quarter of the device budget, and (the pool
    /// may hand out a buffer up to twice the size asked) within half the binding limit.
    pub(super) fn dense_piece(&self, dense_steps: u32) -> usize {
        let size = match self.precision {
            Precision::F32 => 4,
            Precision::F64 => 8,
        };
        let per = (dense_steps as u64 * size).max(1);
        let gpu = &self.gpu;
        let budget = if gpu.info.device_type == wgpu::DeviceType::Cpu {
            CPU_DRIVER_DEVICE_BUDGET
        } else {
            DEVICE_BUDGET / 4
        };
        let binding = gpu
            .limits
            .max_storage_buffer_binding_size
            .min(gpu.limits.max_buffer_size)
            / 2;
        (budget.min(binding) / per).max(1) as usize
    }

    /// Kernel runs and dispatches so far.
    pub fn counts(&self) -> GpuCounts {
        *self.counts.borrow()
    }

    /// The kernel's pipeline for `n_balls` balls in `mode` (recording, dense or Benettin pairs:
    /// pipeline constants, so each compiles only its own work), built on first use.
    pub(super) fn pipeline(&self, n_balls: u32, mode: Mode) -> Result<wgpu::ComputePipeline> {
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
}

/// Host-side counts of the GPU work, for run.json: kernel runs (one per chunk, advance or
/// Benettin round) and the dispatches they took.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct GpuCounts {
    pub runs: u64,
    pub dispatches: u64,
}
