//! One kernel run recorded and submitted: its buffers, then window after window dispatched with
//! two in flight, each read back while the next computes.

use super::buffers::{Buffers, Tables};
use super::engine::GpuEngine;
use super::kernel::{Control, GpuReal};
use super::mode::Mode;
use super::readback::{Finished, InFlight};
use super::window::Window;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Instance, Schedule};
use crate::integrate::pairs::BLOCKS;
use crate::model::equations::{DIM, State};
use std::sync::atomic::AtomicU64;

impl GpuEngine {
    /// Integrates from `start` (the states at the beginning of revolution `rev_begin`) up to the
    /// beginning of revolution `total`, sampling from revolution `sched.transient_revs` on: each
    /// window's samples go to `sink(values, sampled)` (slot-major, `sampled` slots of n
    /// instances) as soon as they are read back. With pairs, `start` holds the references then
    /// their perturbed copies.
    #[allow(
        clippy::too_many_arguments,
        reason = "a window is defined by all of these; bundling them would only move the list into a struct used once"
    )]
    pub(super) fn run_window<E: GpuReal>(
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
            dense_steps: match mode {
                Mode::Pairs { dense_steps, .. } => dense_steps,
                _ => 0,
            },
            _pad: [0; 3],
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
}
