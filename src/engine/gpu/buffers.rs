//! The device side of one kernel run: its tables, its instance table and the buffers bound to
//! the kernel, taken from the device's pool and given back when the run ends well.

use super::device::Gpu;
use super::engine::GpuEngine;
use super::kernel::{Control, GpuInstance, GpuLoads, GpuReal};
use super::mode::Mode;
use crate::integrate::ensemble::Instance;
use crate::integrate::fixed::{KernelInputs, PhaseTable, rev_cage};
use crate::integrate::pairs::BLOCKS;
use crate::model::config::ModelParams;
use crate::model::equations::{DIM, State};

/// The read-only tables of one table group, in kernel precision (computed in f64 on the host, so
/// the kernel calls no transcendental function), and where each starts in the table buffer. The
/// cage phase at each revolution's start is written per dispatch (`Buffers::revs`), so nothing
/// grows with the run's length.
pub(super) struct Tables<E> {
    values: Vec<E>,
    /// Offsets of force cos/sin and cage cos/sin.
    pub(super) offsets: [u32; 4],
    pub(super) n_balls: u32,
    cage_ratio: f64,
}

impl<E: GpuReal> Tables<E> {
    /// For instances that share the tables of `p` (ModelParams::table_key).
    pub(super) fn new(p: &ModelParams, steps_per_rev: u32) -> Self {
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
    pub(super) fn revs(&self, rev_base: u64, count: u64) -> Vec<E> {
        (rev_base..rev_base + count)
            .flat_map(|r| {
                let (c, s) = rev_cage::<E>(self.cage_ratio, r);
                [c, s]
            })
            .collect()
    }
}

/// The device buffers of one window of instances, bound to the kernel in binding order.
pub(super) struct Buffers {
    pub(super) state: wgpu::Buffer,
    pub(super) samples: wgpu::Buffer,
    /// Where the samples are copied to be read: two, used by alternate windows, so that one is
    /// read while the next window computes.
    pub(super) sample_staging: [wgpu::Buffer; 2],
    pub(super) status: wgpu::Buffer,
    pub(super) loads: wgpu::Buffer,
    pub(super) control: wgpu::Buffer,
    /// The cage phase at each revolution start of the current dispatch.
    pub(super) revs: wgpu::Buffer,
    /// Spectrum mode: the tangent vectors; Benettin pairs with a dense window: the references'
    /// x_p at every step of it, read back at the run's end (a placeholder otherwise).
    pub(super) tangents: wgpu::Buffer,
    /// Benettin pairs and spectra: the block products (a placeholder otherwise).
    pub(super) blocks: wgpu::Buffer,
    pub(super) bind: wgpu::BindGroup,
    /// Timestamps before and after each dispatch, where they resolve to, and the two staging
    /// buffers they are read from (when supported).
    pub(super) timer: Option<(wgpu::QuerySet, wgpu::Buffer, [wgpu::Buffer; 2])>,
    /// The tables and instances, which only the kernel reads (kept to go back to the pool).
    inputs: [wgpu::Buffer; 2],
    /// The device whose pool the buffers go back to.
    gpu: std::sync::Arc<Gpu>,
    /// Set once the run has ended well: every staging buffer is unmapped, so the buffers can go
    /// back to the pool. A run that failed drops them instead.
    pub(super) reusable: std::cell::Cell<bool>,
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
            self.tangents.clone(),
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
    pub(super) fn new<E: GpuReal>(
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
        let tangents = match mode {
            // Every value is written by the kernel before it is read back: no upload.
            Mode::Pairs { dense_steps, .. } if dense_steps > 0 => gpu.buffer(
                "dense",
                n as u64 * dense_steps as u64 * size_of::<E>() as u64,
                wgpu::BufferUsages::STORAGE | copy,
            ),
            _ => gpu.storage("tangents", bytemuck::cast_slice(&tangent_init), copy),
        };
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
            tangents,
            blocks,
            bind,
            timer,
            inputs: [b_tables, b_inst],
            gpu: engine.gpu.clone(),
            reusable: std::cell::Cell::new(false),
        }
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
        scale_x: E::zero(),
        scale_v: E::zero(),
        d0: E::zero(),
    }
}
