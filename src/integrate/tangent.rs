//! The CPU twin of the GPU kernel's spectrum mode (shaders/rk4.wgsl with TANGENT): the state and
//! K tangent vectors through the same RK4 stages in kernel precision, re-orthonormalised once a
//! revolution by modified Gram–Schmidt, each |R_jj| multiplied into a block product m·2^(32e)
//! as the kernel keeps it (no logarithm on the device).
//!
//! The f64 reference spectrum (analysis::lyapunov_spectrum, a Householder QR through nalgebra)
//! is the yardstick; this twin is what the kernel's numbers are compared with operation for
//! operation. Both, and the GPU engine, turn block sums into exponents here
//! (`estimate_from_blocks`).

use super::fixed::{KernelInputs, PhaseTable, rev_cage, rotate};
use super::pairs::{BLOCKS, log_of_product};
use super::rk4::{RK4_A, RK4_B, RK4_C_HALF_STEPS};
use crate::integrate::ensemble::Instance;
use crate::model::equations::{self as eq, Balls, DIM, Phase, State};
use crate::model::real::Scalar;

/// The leading exponents of one run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SpectrumEstimate {
    /// λ_1, λ_2, … per forcing period, dimensionless, in the order of the QR's columns: λ_1
    /// the largest, neighbours that lie within their errors of each other possibly swapped.
    pub per_rev: Vec<f64>,
    /// Standard error of each, from BLOCKS block means.
    pub std_err: Vec<f64>,
    /// Forcing periods the estimate rests on.
    pub revs: u32,
}

impl SpectrumEstimate {
    /// The exponents and their standard errors in 1/s for a forcing period of `period_s`.
    pub fn per_second(&self, period_s: f64) -> (Vec<f64>, Vec<f64>) {
        (
            self.per_rev.iter().map(|l| l / period_s).collect(),
            self.std_err.iter().map(|e| e / period_s).collect(),
        )
    }
}

/// The exponents and their standard errors per period from each exponent's Σ ln |R_jj| per
/// block over `periods` periods (period n in block min(n / per_block, BLOCKS − 1), per_block =
/// max(periods / BLOCKS, 1)): the mean over all periods, the error from the block means.
pub fn estimate_from_blocks(blocks: &[[f64; BLOCKS]], periods: u32) -> SpectrumEstimate {
    let per_block = (periods / BLOCKS as u32).max(1);
    let counted = (periods as usize).div_ceil(per_block as usize).min(BLOCKS);
    let sizes: Vec<f64> = (0..counted)
        .map(|b| {
            if b + 1 < counted {
                per_block as f64
            } else {
                (periods - b as u32 * per_block) as f64
            }
        })
        .collect();
    let (mut per_rev, mut std_err) = (Vec::with_capacity(blocks.len()), Vec::new());
    for b in blocks {
        let mean = b[..counted].iter().sum::<f64>() / periods as f64;
        let means: Vec<f64> = (0..counted).map(|i| b[i] / sizes[i]).collect();
        let var = if counted > 1 {
            means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (counted - 1) as f64
        } else {
            0.0
        };
        per_rev.push(mean);
        std_err.push((var / counted as f64).sqrt());
    }
    SpectrumEstimate {
        per_rev,
        std_err,
        revs: periods,
    }
}

/// 2^32, the rescaling step of a block product.
const TWO32: f64 = 4_294_967_296.0;

/// Multiplies `r` into the product (m, e), rescaling by 2^±32 as the kernel's `stretch` does.
pub fn stretch<E: Scalar>(m: &mut E, e: &mut E, r: E) {
    *m = *m * r;
    if *m > E::from_f64(TWO32) {
        *m = *m * E::from_f64(1.0 / TWO32);
        *e += E::from_f64(1.0);
    } else if *m < E::from_f64(1.0 / TWO32) {
        *m = *m * E::from_f64(TWO32);
        *e -= E::from_f64(1.0);
    }
}

/// Σ a_i b_i over the state in the kernel's grouping: three vec4 dot products, added.
fn dot<E: Scalar>(a: &State<E>, b: &State<E>) -> E {
    let part =
        |o: usize| a[o] * b[o] + a[o + 1] * b[o + 1] + a[o + 2] * b[o + 2] + a[o + 3] * b[o + 3];
    part(0) + part(4) + part(8)
}

/// One instance's state, tangent vectors and block products, advanced as the kernel does.
pub struct TangentTwin<E: Scalar> {
    inputs: KernelInputs<E>,
    table: PhaseTable<E>,
    balls: Balls<E>,
    cage_ratio: f64,
    /// Per component: the scale that makes a tangent vector dimensionless (m, m/s).
    scale: State<E>,
    pub state: State<E>,
    pub vectors: Vec<State<E>>,
    /// Per exponent and block: (m, e).
    pub blocks: Vec<[(E, E); BLOCKS]>,
    /// False once a vector collapsed or blew up, or the state left the sane range.
    pub ok: bool,
}

impl<E: Scalar> TangentTwin<E> {
    /// `k` tangent vectors along the first k axes (scaled), from `start`.
    pub fn new(
        inst: &Instance,
        start: &State<f64>,
        k: usize,
        steps_per_rev: u32,
        scale: &State<f64>,
    ) -> Self {
        let scale = scale.map(E::from_f64);
        TangentTwin {
            inputs: KernelInputs::new(inst, steps_per_rev),
            table: PhaseTable::new(steps_per_rev, inst.params.cage_ratio),
            balls: Balls::new(inst.params.n_b),
            cage_ratio: inst.params.cage_ratio,
            scale,
            state: start.map(E::from_f64),
            vectors: (0..k)
                .map(|j| std::array::from_fn(|c| if c == j { scale[c] } else { E::zero() }))
                .collect(),
            blocks: vec![[(E::from_f64(1.0), E::zero()); BLOCKS]; k],
            ok: true,
        }
    }

    /// Revolution `rev` (forcing phase 0 at its start), its period counted into block `b`.
    pub fn revolution(&mut self, rev: u64, b: usize) {
        let (c, h) = (&self.inputs.consts, self.inputs.h);
        let table = &self.table;
        let (pc, ps) = rev_cage::<E>(self.cage_ratio, rev);
        let (rc, rs) = rotate(self.inputs.cage0.0, self.inputs.cage0.1, pc, ps);
        let cage = |q: usize| rotate(rc, rs, table.cage_cos[q], table.cage_sin[q]);
        let a = RK4_A.map(E::from_f64);
        let bw = RK4_B.map(E::from_f64);
        let axpy = |y: &State<E>, a: E, k: &State<E>| -> State<E> {
            let ha = h * a;
            std::array::from_fn(|i| y[i] + ha * k[i])
        };
        let combine = |y: &State<E>, k: &[State<E>; 4]| -> State<E> {
            std::array::from_fn(|i| {
                y[i] + h * (bw[0] * k[0][i] + bw[1] * k[1][i] + bw[2] * k[2][i] + bw[3] * k[3][i])
            })
        };
        for j in 0..table.steps_per_rev as usize {
            let q = 2 * j;
            // The state's step, keeping its stage states.
            let mut ys = [self.state; 4];
            let mut ks = [[E::zero(); DIM]; 4];
            for st in 0..4 {
                if st > 0 {
                    ys[st] = axpy(&self.state, a[st - 1], &ks[st - 1]);
                }
                let qs = q + RK4_C_HALF_STEPS[st];
                let (cc, cs) = cage(qs);
                let ph = Phase {
                    fc: table.force_cos[qs],
                    fs: table.force_sin[qs],
                    cc,
                    cs,
                };
                ks[st] = eq::deriv(c, &self.balls, &ph, &ys[st]);
            }
            if self.ok {
                let stiff: [_; 4] = std::array::from_fn(|st| {
                    let (cc, cs) = cage(q + RK4_C_HALF_STEPS[st]);
                    eq::contact_stiffness(c, &self.balls, cc, cs, eq::journals(&ys[st]))
                });
                for v in self.vectors.iter_mut() {
                    let mut t = [[E::zero(); DIM]; 4];
                    let mut y = *v;
                    for st in 0..4 {
                        if st > 0 {
                            y = axpy(v, a[st - 1], &t[st - 1]);
                        }
                        t[st] = eq::tangent_with(c, stiff[st], &y);
                    }
                    *v = combine(v, &t);
                }
            }
            self.state = combine(&self.state, &ks);
        }
        if !self.ok {
            return;
        }
        if !self.state.iter().all(|x| x.to_f64().abs() < 1e3) {
            self.ok = false;
            return;
        }
        self.ok = self.orthonormalise(b);
    }

    /// Modified Gram–Schmidt in scaled coordinates, |R_jj| into block `b`; false if a vector
    /// collapsed or blew up.
    fn orthonormalise(&mut self, b: usize) -> bool {
        let sc = self.scale;
        for j in 0..self.vectors.len() {
            let mut w: State<E> = std::array::from_fn(|c| self.vectors[j][c] / sc[c]);
            for i in 0..j {
                let qi = self.vectors[i];
                let d = dot(&qi, &w);
                w = std::array::from_fn(|c| w[c] - d * qi[c]);
            }
            let r = dot(&w, &w).sqrt();
            if !(r > E::zero() && r < E::from_f64(1e30)) {
                return false;
            }
            let (m, e) = &mut self.blocks[j][b];
            stretch(m, e, r);
            self.vectors[j] = w.map(|x| x / r);
        }
        for v in self.vectors.iter_mut() {
            *v = std::array::from_fn(|c| v[c] * sc[c]);
        }
        true
    }

    /// Σ ln |R_jj| of each exponent and block, from the products.
    pub fn log_blocks(&self) -> Vec<[f64; BLOCKS]> {
        self.blocks
            .iter()
            .map(|bl| bl.map(|(m, e)| log_of_product(m.to_f64(), e.to_f64())))
            .collect()
    }
}

/// The leading `k` exponents of `inst` over `revs` revolutions from `start` at revolution
/// `rev0`, computed as the kernel computes them, in precision E.
pub fn twin_spectrum<E: Scalar>(
    inst: &Instance,
    start: &State<f64>,
    rev0: u64,
    k: usize,
    revs: u32,
    steps_per_rev: u32,
    scale: &State<f64>,
) -> Option<SpectrumEstimate> {
    let mut t = TangentTwin::<E>::new(inst, start, k, steps_per_rev, scale);
    let per_block = (revs / BLOCKS as u32).max(1);
    for n in 0..revs {
        t.revolution(rev0 + n as u64, ((n / per_block) as usize).min(BLOCKS - 1));
    }
    t.ok.then(|| estimate_from_blocks(&t.log_blocks(), revs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rescaled_product_in_f32_keeps_the_sum_of_logs() {
        // 3000 stretches of e^±0.7 would leave f32's range (e^±88) without the 2^±32 steps.
        for r in [0.7f64.exp(), (-0.7f64).exp()] {
            let (mut m, mut e) = (1.0f32, 0.0f32);
            for _ in 0..3000 {
                stretch(&mut m, &mut e, r as f32);
                assert!((2f32.powi(-32)..=2f32.powi(32)).contains(&m), "{m}");
            }
            let want = 3000.0 * r.ln();
            let got = log_of_product(m as f64, e as f64);
            assert!((got - want).abs() < 1e-3 * want.abs(), "{got} vs {want}");
            assert_eq!(
                e.abs(),
                (2100.0 / (32.0 * std::f64::consts::LN_2)).floor() as f32
            );
        }
    }
}
