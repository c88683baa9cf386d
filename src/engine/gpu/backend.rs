//! `GpuEngine` as an `Engine`: the backend trait's calls (integrate, advance, dense window,
//! Benettin round) as kernel runs, one table group at a time.

use super::engine::GpuEngine;
use super::mode::Mode;
use super::resident::{GpuPending, Part};
use super::rounds::{RoundRun, two_scales};
use crate::engine::backend::{BackendInfo, Engine, Pending};
use crate::error::{Error, Result};
use crate::integrate::ensemble::{
    DenseSpectrum, DenseWindow, Instance, InstanceResult, Precision, Schedule, is_sane,
    table_groups,
};
use crate::integrate::pairs::{Pairs, Round};
use crate::model::equations::{DIM, State};
use std::sync::atomic::AtomicU64;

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
        dense: Option<DenseWindow>,
    ) -> Result<Option<Vec<DenseSpectrum>>> {
        if !two_scales(pairs.scales) {
            return Err(Error::Gpu(
                "Benettin pairs on the GPU need one displacement scale and one \
                velocity scale per instance"
                    .into(),
            ));
        }
        // The dense window is kept where the round covers it.
        let dense = dense.filter(|d| d.revs > 0 && d.revs <= round.periods);
        let dense_steps = dense.map_or(0, |d| d.revs * self.sched.steps_per_rev);
        let piece = match dense {
            Some(_) => self.dense_piece(dense_steps),
            None => usize::MAX,
        };
        let n = insts.len();
        let mut kept = Vec::with_capacity(if dense.is_some() { n } else { 0 });
        for g in table_groups(insts) {
            for a in (g.start..g.end).step_by(piece.min(g.len()).max(1)) {
                let g = a..(a + piece).min(g.end);
                // The piece's pairs, as a contiguous Pairs of their own.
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
                let round = RoundRun {
                    rev0,
                    round,
                    xp: &mut xp[g.clone()],
                    xp_cap,
                    dense: dense.map(|d| (d, dense_steps)),
                };
                let got = match self.precision {
                    Precision::F32 => {
                        self.round_typed::<f32>(&insts[g.clone()], &mut sub, round)?
                    }
                    Precision::F64 => {
                        self.round_typed::<f64>(&insts[g.clone()], &mut sub, round)?
                    }
                };
                kept.extend(got);
                let m = g.len();
                pairs.batch[g.clone()].copy_from_slice(&batch[..m]);
                pairs.batch[n + g.start..n + g.end].copy_from_slice(&batch[m..]);
            }
        }
        Ok(dense.map(|_| kept))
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
