//! What the host reads back from a kernel run: each window's samples and device time as it
//! completes, what the run leaves on the device at its end, and the kernel's sample and load
//! layouts as the host keeps them.

use super::buffers::Buffers;
use super::engine::GpuEngine;
use super::kernel::{GpuLoads, GpuReal};
use super::mode::Mode;
use crate::error::{Error, Result};
use crate::integrate::ensemble::InstanceResult;
use crate::integrate::loads::LoadTotals;
use crate::integrate::pairs::BLOCKS;
use crate::model::equations::{DIM, State};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// The kernel's status value for an invocation that ended before its last step.
const CUT_SHORT: u32 = u32::MAX;

/// A submitted window the host has not read yet.
pub(super) struct InFlight {
    pub(super) index: wgpu::SubmissionIndex,
    /// Instance-revolutions it completes (progress, from dispatch boundaries).
    pub(super) revs: u64,
    pub(super) parity: usize,
    /// Sample bytes copied to the staging buffer of `parity`, and the slots or steps they hold.
    pub(super) bytes: u64,
    pub(super) count: usize,
}

/// What a kernel run leaves on the device, read back once at its end.
pub(super) struct Finished<E> {
    pub(super) status: Vec<u32>,
    /// One state per instance (with pairs: the references, then their copies).
    pub(super) finals: Vec<State<f64>>,
    /// With pairs: (m, e) per instance and block.
    pub(super) blocks: Vec<E>,
}

impl GpuEngine {
    /// Waits for a window, hands its samples to `sink`, adds its device time to `busy_s` and
    /// its instance-revolutions to `progress`.
    pub(super) fn collect<E: GpuReal>(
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
    pub(super) fn finish<E: GpuReal>(
        &self,
        bufs: &Buffers,
        n: usize,
        mode: Mode,
    ) -> Result<Finished<E>> {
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
}

/// The kernel's load totals as the CPU paths keep them.
pub(super) fn load_totals<E: GpuReal>(l: &GpuLoads<E>, instants: u64) -> LoadTotals {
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
pub(super) fn unpack_samples<E: GpuReal>(
    vals: &[E],
    results: &mut [InstanceResult],
    sampled: usize,
) {
    let n = results.len();
    results.par_iter_mut().enumerate().for_each(|(i, r)| {
        for slot in 0..sampled {
            let base = (slot * n + i) * DIM;
            r.samples
                .push(std::array::from_fn(|c| vals[base + c].to_f64()));
        }
    });
}
