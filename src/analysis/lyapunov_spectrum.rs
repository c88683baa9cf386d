//! The leading K Lyapunov exponents from the variational equations: K tangent vectors advanced
//! beside the orbit by the same RK4 steps, re-orthonormalised by a QR decomposition (nalgebra)
//! after every forcing period, the exponents the period means of ln |R_ii| (Benettin et al.
//! 1980; Shimada & Nagashima 1979).
//!
//! The tangent vectors are compared in scaled coordinates (the state divided by its scale, as in
//! the two-trajectory λ1), so that millimetres and metres per second weigh alike in the QR; the
//! exponents do not depend on that choice, only how fast the vectors settle. Standard errors
//! come from BLOCKS consecutive block means, as for λ1 (analysis::lyapunov).

use crate::integrate::ensemble::Instance;
use crate::integrate::fixed::{KernelInputs, PhaseTable, rev_cage, rotate};
use crate::integrate::pairs::BLOCKS;
use crate::integrate::rk4::{RK4_A, RK4_B, RK4_C_HALF_STEPS};
use crate::model::equations::{self as eq, Balls, DIM, Phase, State};
use nalgebra::DMatrix;

pub use crate::integrate::tangent::{SpectrumEstimate, estimate_from_blocks};

/// Most exponents asked for: the state's dimension.
pub const MAX_EXPONENTS: usize = DIM;

/// The spectrum of a D-dimensional system over `periods` periods from `y` (on the attractor
/// already): `advance(y, vs, n)` moves the state and the K = `vs.len()` tangent vectors through
/// period n; `scale` makes the tangent vectors dimensionless for the QR. None if a tangent
/// vector became non-finite.
pub fn spectrum<const D: usize>(
    mut y: [f64; D],
    k: usize,
    scale: &[f64; D],
    periods: u32,
    mut advance: impl FnMut(&mut [f64; D], &mut [[f64; D]], u32),
) -> Option<SpectrumEstimate> {
    assert!((1..=D).contains(&k), "1 ≤ K ≤ {D}");
    // Start along the first K axes (scaled): any start with full rank settles the same way.
    let mut vs: Vec<[f64; D]> = (0..k)
        .map(|j| std::array::from_fn(|c| if c == j { scale[c] } else { 0.0 }))
        .collect();
    let per_block = (periods / BLOCKS as u32).max(1);
    let mut blocks = vec![[0.0; BLOCKS]; k];
    for n in 0..periods {
        advance(&mut y, &mut vs, n);
        let m = DMatrix::from_fn(D, k, |r, c| vs[c][r] / scale[r]);
        if m.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let qr = m.qr();
        let (q, r) = (qr.q(), qr.r());
        let b = ((n / per_block) as usize).min(BLOCKS - 1);
        for (j, v) in vs.iter_mut().enumerate() {
            // A QR's R may carry a negative diagonal: the stretch is its size, the direction
            // Q's column times its sign (either keeps the vectors orthonormal).
            blocks[j][b] += r[(j, j)].abs().ln();
            *v = std::array::from_fn(|c| q[(c, j)] * scale[c]);
        }
    }
    Some(estimate_from_blocks(&blocks, periods))
}

/// One revolution of the model and its tangent vectors: f64 RK4 with the fixed path's phase
/// tables and step, the tangent vectors advanced by the same stages through `eq::tangent`.
pub struct ModelTangent {
    inputs: KernelInputs<f64>,
    table: PhaseTable<f64>,
    balls: Balls<f64>,
    cage_ratio: f64,
}

impl ModelTangent {
    pub fn new(inst: &Instance, steps_per_rev: u32) -> Self {
        ModelTangent {
            inputs: KernelInputs::new(inst, steps_per_rev),
            table: PhaseTable::new(steps_per_rev, inst.params.cage_ratio),
            balls: Balls::new(inst.params.n_b),
            cage_ratio: inst.params.cage_ratio,
        }
    }

    /// Advances `s` and `vs` through revolution `rev` (the forcing phase 0 at its start).
    pub fn advance(&self, s: &mut State<f64>, vs: &mut [State<f64>], rev: u64) {
        let (c, table, h) = (&self.inputs.consts, &self.table, self.inputs.h);
        let (pc, ps) = rev_cage::<f64>(self.cage_ratio, rev);
        let (rc, rs) = rotate(self.inputs.cage0.0, self.inputs.cage0.1, pc, ps);
        let phase = |q: usize| {
            let (cc, cs) = rotate(rc, rs, table.cage_cos[q], table.cage_sin[q]);
            Phase {
                fc: table.force_cos[q],
                fs: table.force_sin[q],
                cc,
                cs,
            }
        };
        let k = vs.len();
        // Stage derivatives of the state and of each tangent vector.
        let mut ks = [[0.0; DIM]; 4];
        let mut kv = vec![[[0.0; DIM]; 4]; k];
        for j in 0..table.steps_per_rev as usize {
            let (y0, v0) = (*s, vs.to_vec());
            let (mut y, mut v) = (y0, v0.clone());
            for stage in 0..4 {
                let ph = phase(2 * j + RK4_C_HALF_STEPS[stage]);
                ks[stage] = eq::deriv(c, &self.balls, &ph, &y);
                for (i, vi) in v.iter().enumerate() {
                    kv[i][stage] = eq::tangent(c, &self.balls, &ph, &y, vi);
                }
                if stage < 3 {
                    let a = h * RK4_A[stage];
                    y = std::array::from_fn(|d| y0[d] + a * ks[stage][d]);
                    for (i, vi) in v.iter_mut().enumerate() {
                        *vi = std::array::from_fn(|d| v0[i][d] + a * kv[i][stage][d]);
                    }
                }
            }
            let step = |y0: &State<f64>, kk: &[State<f64>; 4]| -> State<f64> {
                std::array::from_fn(|d| {
                    y0[d]
                        + h * (RK4_B[0] * kk[0][d]
                            + RK4_B[1] * kk[1][d]
                            + RK4_B[2] * kk[2][d]
                            + RK4_B[3] * kk[3][d])
                })
            };
            *s = step(&y0, &ks);
            for (i, vi) in vs.iter_mut().enumerate() {
                *vi = step(&v0[i], &kv[i]);
            }
        }
    }
}

/// The leading `k` exponents of `inst` over `revs` revolutions from `start` at revolution
/// `rev0` (on the attractor), f64 RK4 at `steps_per_rev`, in scaled coordinates (`scale`).
pub fn model_spectrum(
    inst: &Instance,
    start: State<f64>,
    rev0: u64,
    k: usize,
    revs: u32,
    steps_per_rev: u32,
    scale: &State<f64>,
) -> Option<SpectrumEstimate> {
    let m = ModelTangent::new(inst, steps_per_rev);
    spectrum(start, k, scale, revs, |s, vs, n| {
        m.advance(s, vs, rev0 + n as u64)
    })
}
