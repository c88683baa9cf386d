//! The record window kept on the device: one kernel run per table group integrated over the whole
//! schedule (`Resident`), its samples and loads read back batch by batch through `GpuPending`.

use super::buffers::Buffers;
use super::device::Gpu;
use super::engine::GpuEngine;
use super::kernel::{GpuLoads, GpuReal};
use super::mode::Mode;
use super::readback::{load_totals, unpack_samples};
use crate::engine::backend::Pending;
use crate::error::Result;
use crate::integrate::dop853::StepStats;
use crate::integrate::ensemble::{Instance, InstanceResult, Status, is_sane};
use crate::model::equations::{DIM, State};
use std::sync::atomic::AtomicU64;

impl GpuEngine {
    /// Integrates one table group's instances over the whole schedule, the samples and loads
    /// left on the device for `Resident::take`.
    pub(super) fn integrate_part<E: GpuReal>(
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
}

/// One kernel run's results on the device: every sample of the record window (slot-major), the
/// load totals, and the statuses read at its end.
pub(super) struct Resident<E> {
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
pub(super) trait Part {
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
pub(super) struct GpuPending {
    pub(super) parts: Vec<Box<dyn Part>>,
    pub(super) len: usize,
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
