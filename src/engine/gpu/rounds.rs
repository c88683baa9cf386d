//! Lyapunov work in the kernel: Benettin rounds (`Mode::Pairs`) and the leading exponents from
//! tangent vectors (`Mode::Tangent`), renormalised on the device and summed on the host.

use super::engine::GpuEngine;
use super::kernel::GpuReal;
use super::mode::Mode;
use crate::error::{Error, Result};
use crate::integrate::ensemble::{
    DenseSpectrum, DenseWindow, Instance, Precision, Schedule, table_groups,
};
use crate::integrate::pairs::{BLOCKS, Pairs, Round, log_of_product};
use crate::integrate::tangent::{SpectrumEstimate, estimate_from_blocks};
use crate::model::equations::{DIM, State, XP};
use rayon::prelude::*;
use std::sync::atomic::AtomicU64;

/// Instances whose dense windows are read back from the device at once (DENSE_REVS × 256
/// values each: 33 MB in f64).
const DENSE_READ_GROUP: usize = 256;

/// One Benettin round of a piece of a table group: where it lies in the run, the continuation
/// it appends to, and the dense window it keeps (with its length in steps), if any.
pub(super) struct RoundRun<'a, 'r> {
    pub(super) rev0: u64,
    pub(super) round: Round,
    pub(super) xp: &'a mut [Vec<f64>],
    pub(super) xp_cap: usize,
    pub(super) dense: Option<(DenseWindow<'r>, u32)>,
}

impl GpuEngine {
    /// One Benettin round of one piece of a table group in the kernel (see
    /// Engine::benettin_round): the dense window of each instance reduced, where asked.
    pub(super) fn round_typed<E: GpuReal>(
        &self,
        insts: &[Instance],
        pairs: &mut Pairs<DIM>,
        run: RoundRun,
    ) -> Result<Vec<DenseSpectrum>> {
        let RoundRun {
            rev0,
            round,
            xp,
            xp_cap,
            dense,
        } = run;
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
        let dense_steps = dense.map_or(0, |d| d.1);
        let mode = Mode::Pairs {
            round,
            rev0,
            scales: pairs.scales,
            d0: pairs.d0,
            dense_steps,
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
        let (f, bufs) = self.run_window::<E>(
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
        let mut kept = Vec::new();
        if let Some((window, steps)) = dense {
            // As a dense run's window is kept whatever the instance's status: the reference's
            // x_p is the same in both.
            let per = steps as usize * size_of::<E>();
            kept.reserve(n);
            for a in (0..n).step_by(DENSE_READ_GROUP) {
                let b = (a + DENSE_READ_GROUP).min(n);
                let bytes = self.gpu.read_back_at(
                    &bufs.tangents,
                    (a * per) as u64,
                    ((b - a) * per) as u64,
                )?;
                let vals: &[E] = bytemuck::cast_slice(&bytes);
                kept.par_extend((a..b).into_par_iter().map(|i| {
                    let xp: Vec<f64> = vals[(i - a) * steps as usize..][..steps as usize]
                        .iter()
                        .map(|v| v.to_f64())
                        .collect();
                    (window.reduce)(&insts[i], &xp)
                }));
            }
        }
        Ok(kept)
    }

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
pub(super) fn two_scales(scales: &[State<f64>]) -> bool {
    scales
        .iter()
        .all(|s| s[..6].iter().all(|v| *v == s[0]) && s[6..].iter().all(|v| *v == s[DIM - 1]))
}
