//! The classical RK4 tableau, the single source of truth the CPU paths and the WGSL kernel's
//! generated prelude are built from, and one RK4 step written for any `Real`.

use crate::model::real::{Real, Scalar};
/// Classical RK4 nodes c_i (fractions of the step).
pub const RK4_C: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
/// Sub-diagonal of the RK4 matrix: stage i+1 = y + h·RK4_A[i]·k_i (all other entries are zero).
pub const RK4_A: [f64; 3] = [0.5, 0.5, 1.0];
/// RK4 weights b_i.
pub const RK4_B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// Node c_i of RK4 in half steps (0, 1, 1, 2): fixed-step phase tables are tabulated at half steps.
pub const RK4_C_HALF_STEPS: [usize; 4] = [0, 1, 1, 2];

/// The right-hand side y' = f(stage, y) at RK4 node `stage`. The SIMD ensemble implements it on
/// a struct whose `eval` is `#[inline(always)]`: a closure's body is a function of its own, which
/// LLVM may leave out of line, and out of line it is compiled for the baseline instruction set,
/// not the AVX-512/AVX2 of the `#[target_feature]` block that calls it (measured: the whole
/// derivative ran in SSE2 registers, two f64 lanes an instruction, before this).
pub trait Rhs<T, const D: usize> {
    fn eval(&mut self, stage: usize, y: &[T; D]) -> [T; D];
}

/// A closure as a `Rhs`.
struct FnRhs<F>(F);

impl<T, const D: usize, F: FnMut(usize, &[T; D]) -> [T; D]> Rhs<T, D> for FnRhs<F> {
    #[inline(always)]
    fn eval(&mut self, stage: usize, y: &[T; D]) -> [T; D] {
        (self.0)(stage, y)
    }
}

/// One classical RK4 step of size `h` for y' = f(stage, y); `f` receives the stage index so a
/// caller can supply tabulated time-dependent terms at node RK4_C[stage].
#[inline(always)]
pub fn rk4_step<T: Real, const D: usize>(
    h: T,
    y: &[T; D],
    f: impl FnMut(usize, &[T; D]) -> [T; D],
) -> [T; D] {
    rk4_step_rhs(h, y, &mut FnRhs(f))
}

/// `rk4_step` for any `Rhs`: the one RK4 sequence.
#[inline(always)]
pub fn rk4_step_rhs<T: Real, const D: usize>(h: T, y: &[T; D], f: &mut impl Rhs<T, D>) -> [T; D] {
    let a = RK4_A.map(|v| T::splat(<T::Elem as Scalar>::from_f64(v)));
    let b = RK4_B.map(|v| T::splat(<T::Elem as Scalar>::from_f64(v)));
    // Plain loops over a copy rather than array::from_fn, whose loop was not inlined for the
    // SIMD ensemble's 64-byte lane elements (perf). Same operations, same order.
    let stage = |k: &[T; D], ak: T| {
        let mut out = *y;
        for i in 0..D {
            out[i] = y[i] + h * ak * k[i];
        }
        out
    };
    let k1 = f.eval(0, y);
    let k2 = f.eval(1, &stage(&k1, a[0]));
    let k3 = f.eval(2, &stage(&k2, a[1]));
    let k4 = f.eval(3, &stage(&k3, a[2]));
    let mut out = *y;
    for i in 0..D {
        out[i] = y[i] + h * (b[0] * k1[i] + b[1] * k2[i] + b[2] * k3[i] + b[3] * k4[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::dop853::tests::{oscillator, oscillator_exact};

    #[test]
    fn rk4_tableau_satisfies_fourth_order_conditions() {
        let (b, c) = (RK4_B, RK4_C);
        let sum = |f: &dyn Fn(usize) -> f64| (0..4).map(f).sum::<f64>();
        assert!((sum(&|i| b[i]) - 1.0).abs() < 1e-15);
        assert!((sum(&|i| b[i] * c[i]) - 0.5).abs() < 1e-15);
        assert!((sum(&|i| b[i] * c[i] * c[i]) - 1.0 / 3.0).abs() < 1e-15);
        assert!((sum(&|i| b[i] * c[i].powi(3)) - 0.25).abs() < 1e-15);
        // a_{i+1,i} = c_{i+1} (row sums), Σ b_i a_ij c_j = 1/6, Σ b_i c_i a_ij c_j = 1/8,
        // Σ b a a c = 1/24
        for i in 0..3 {
            assert_eq!(RK4_A[i], c[i + 1]);
            assert_eq!(RK4_C_HALF_STEPS[i + 1] as f64, 2.0 * c[i + 1]);
        }
        let bac: f64 = (1..4).map(|i| b[i] * RK4_A[i - 1] * c[i - 1]).sum();
        assert!((bac - 1.0 / 6.0).abs() < 1e-15);
        let bcac: f64 = (1..4).map(|i| b[i] * c[i] * RK4_A[i - 1] * c[i - 1]).sum();
        assert!((bcac - 1.0 / 8.0).abs() < 1e-15);
        let baac: f64 = (2..4)
            .map(|i| b[i] * RK4_A[i - 1] * RK4_A[i - 2] * c[i - 2])
            .sum();
        assert!((baac - 1.0 / 24.0).abs() < 1e-15);
    }

    #[test]
    fn rk4_error_falls_sixteen_fold_per_halving() {
        let t_end = 10.0;
        let mut errs = vec![];
        for n in [50usize, 100, 200, 400] {
            let h = t_end / n as f64;
            let mut y = [1.0, 0.0];
            for i in 0..n {
                let t = i as f64 * h;
                y = rk4_step(h, &y, |s, yy| oscillator(t + RK4_C[s] * h, yy));
            }
            let ex = oscillator_exact(t_end);
            errs.push(((y[0] - ex[0]).powi(2) + (y[1] - ex[1]).powi(2)).sqrt());
        }
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (14.0..18.5).contains(&ratio),
                "ratio {ratio}, errors {errs:?}"
            );
        }
    }
}
