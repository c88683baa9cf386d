//! Arithmetic abstraction shared by the scalar (f32/f64) and the lane-parallel (SIMD-friendly)
//! code paths, so that the model and the RK4 step are written once.
//!
//! `Lanes<T, L>` holds L independent instances side by side (structure of arrays); its operators
//! are element-wise loops the compiler turns into vector instructions. Because every lane performs
//! exactly the scalar sequence of IEEE operations (no fused multiply-add is ever introduced), a
//! lane result is bit-identical to the scalar result for the same instance.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// Anything the model can be evaluated in: a scalar float or a bundle of lanes.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// The scalar element type (f32 or f64).
    type Elem: Scalar;
    fn splat(x: Self::Elem) -> Self;
    fn sqrt(self) -> Self;
    /// max(self, 0): the `[δ]₊` of the contact law.
    fn pos(self) -> Self;
    /// The larger of the two (`self` when `o` is not larger, so NaN in `o` is ignored).
    fn max(self, o: Self) -> Self;
    /// 1 where self > 0, else 0: counts loaded balls without a branch.
    fn indicator(self) -> Self;
    /// Whether any lane is above 0 (false for NaN): a ball out of contact in every lane is
    /// skipped.
    fn any_positive(self) -> bool;
}

/// A scalar floating-point type usable as a lane element.
pub trait Scalar:
    Real<Elem = Self> + PartialOrd + std::fmt::Debug + std::fmt::Display + Send + Sync + 'static
{
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn is_finite(self) -> bool;
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
}

macro_rules! impl_scalar {
    ($t:ty) => {
        impl Real for $t {
            type Elem = $t;
            #[inline(always)]
            fn splat(x: $t) -> $t {
                x
            }
            #[inline(always)]
            fn sqrt(self) -> $t {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn pos(self) -> $t {
                if self > 0.0 { self } else { 0.0 }
            }
            #[inline(always)]
            fn max(self, o: $t) -> $t {
                if o > self { o } else { self }
            }
            #[inline(always)]
            fn indicator(self) -> $t {
                if self > 0.0 { 1.0 } else { 0.0 }
            }
            #[inline(always)]
            fn any_positive(self) -> bool {
                self > 0.0
            }
        }
        impl Scalar for $t {
            #[inline(always)]
            fn from_f64(x: f64) -> $t {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}
impl_scalar!(f32);
impl_scalar!(f64);

/// L instances side by side.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<T, const L: usize>(pub [T; L]);

macro_rules! lane_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Scalar, const L: usize> $tr for Lanes<T, L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self;
                for i in 0..L {
                    r.0[i] = self.0[i] $op o.0[i];
                }
                r
            }
        }
    };
}
lane_binop!(Add, add, +);
lane_binop!(Sub, sub, -);
lane_binop!(Mul, mul, *);
lane_binop!(Div, div, /);

impl<T: Scalar, const L: usize> Neg for Lanes<T, L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self;
        for i in 0..L {
            r.0[i] = -self.0[i];
        }
        r
    }
}
impl<T: Scalar, const L: usize> AddAssign for Lanes<T, L> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Scalar, const L: usize> SubAssign for Lanes<T, L> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<T: Scalar, const L: usize> Real for Lanes<T, L> {
    type Elem = T;
    #[inline(always)]
    fn splat(x: T) -> Self {
        Lanes([x; L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut r = self;
        for i in 0..L {
            r.0[i] = self.0[i].sqrt();
        }
        r
    }
    #[inline(always)]
    fn pos(self) -> Self {
        let mut r = self;
        for i in 0..L {
            r.0[i] = self.0[i].pos();
        }
        r
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        let mut r = self;
        for i in 0..L {
            r.0[i] = self.0[i].max(o.0[i]);
        }
        r
    }
    #[inline(always)]
    fn indicator(self) -> Self {
        let mut r = self;
        for i in 0..L {
            r.0[i] = self.0[i].indicator();
        }
        r
    }
    #[inline(always)]
    fn any_positive(self) -> bool {
        // No early exit: one vector compare and mask test.
        self.0.iter().fold(false, |a, &x| a | x.any_positive())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_scalar_bitwise() {
        let a = Lanes::<f64, 4>([1.5, -2.0, 3.25, 1e-7]);
        let b = Lanes::<f64, 4>([0.3, 0.7, -1.1, 2e-9]);
        let r = ((a * b + a) / b - a).pos().sqrt();
        for i in 0..4 {
            let s = ((a.0[i] * b.0[i] + a.0[i]) / b.0[i] - a.0[i]).pos().sqrt();
            assert_eq!(r.0[i].to_bits(), s.to_bits());
        }
        assert_eq!((-2.0f32).pos(), 0.0);
        assert_eq!(3.0f32.pos(), 3.0);
        assert_eq!(a.max(b).0, [1.5, 0.7, 3.25, 1e-7]);
        assert_eq!((a - b).indicator().0, [1.0, 0.0, 1.0, 1.0]);
        assert_eq!(0.0f64.indicator(), 0.0);
        assert!(a.any_positive() && !Lanes::<f64, 4>([0.0, -1.0, f64::NAN, -0.0]).any_positive());
    }
}
