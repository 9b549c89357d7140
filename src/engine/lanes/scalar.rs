//! Lane scalars and masks with operators: the arithmetic of the batched passes (arm IK)
//! written once, branch-free, so that the compiler vectorises every operation across
//! the [`LANES`] lanes.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::vector::{Q4, V3};
use super::{Lane, LANES};

/// One scalar per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct F8(pub Lane);

/// One flag per lane (the result of a lane comparison), stored as an all-ones or all-zeros
/// word like a SIMD compare's result, so that comparisons and selects stay vector
/// instructions (`bool` lanes compile to one scalar compare and branch per lane).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(32))]
pub struct M8([u32; LANES]);

#[inline(always)]
fn flag(b: bool) -> u32 {
    if b {
        !0
    } else {
        0
    }
}

/// `[f(0), …, f(7)]`, written out: `std::array::from_fn` left some of these closures
/// out of line, compiled without the caller's AVX2 and called once per lane.
#[inline(always)]
pub(super) fn lanes<T>(mut f: impl FnMut(usize) -> T) -> [T; LANES] {
    [f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)]
}

macro_rules! f8_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                F8(lanes(|i| self.0[i] $op o.0[i]))
            }
        }
        impl $tr<f32> for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: f32) -> F8 {
                F8(lanes(|i| self.0[i] $op o))
            }
        }
        impl $tr<F8> for f32 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                F8(lanes(|i| self $op o.0[i]))
            }
        }
    };
}
f8_op!(Add, add, +);
f8_op!(Sub, sub, -);
f8_op!(Mul, mul, *);
f8_op!(Div, div, /);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        F8(lanes(|i| -self.0[i]))
    }
}

macro_rules! f8_cmp {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub fn $name(self, o: impl Into<F8>) -> M8 {
            let o = o.into();
            M8(lanes(|i| flag(self.0[i] $op o.0[i])))
        }
    };
}

impl From<f32> for F8 {
    #[inline(always)]
    fn from(v: f32) -> F8 {
        F8([v; LANES])
    }
}

impl F8 {
    pub const ZERO: F8 = F8([0.0; LANES]);
    pub const ONE: F8 = F8([1.0; LANES]);

    #[inline(always)]
    pub fn splat(v: f32) -> F8 {
        F8([v; LANES])
    }
    #[inline(always)]
    pub fn map(self, f: impl Fn(f32) -> f32) -> F8 {
        F8(lanes(|i| f(self.0[i])))
    }
    #[inline(always)]
    pub fn sqrt(self) -> F8 {
        self.map(f32::sqrt)
    }
    #[inline(always)]
    pub fn abs(self) -> F8 {
        self.map(f32::abs)
    }
    #[inline(always)]
    pub fn max(self, o: impl Into<F8>) -> F8 {
        let o = o.into();
        F8(lanes(|i| self.0[i].max(o.0[i])))
    }
    #[inline(always)]
    pub fn min(self, o: impl Into<F8>) -> F8 {
        let o = o.into();
        F8(lanes(|i| self.0[i].min(o.0[i])))
    }
    /// `f32::clamp` per lane (NaN stays NaN) without its panic on `lo > hi`.
    #[inline(always)]
    pub fn clamp(self, lo: impl Into<F8>, hi: impl Into<F8>) -> F8 {
        let (lo, hi) = (lo.into(), hi.into());
        F8(lanes(|i| {
            let v = self.0[i];
            let v = if v < lo.0[i] { lo.0[i] } else { v };
            if v > hi.0[i] {
                hi.0[i]
            } else {
                v
            }
        }))
    }
    /// The magnitude of `self` with the sign bit of `sign`.
    #[inline(always)]
    pub fn copysign(self, sign: F8) -> F8 {
        F8(lanes(|i| self.0[i].copysign(sign.0[i])))
    }
    #[inline(always)]
    pub fn is_finite(self) -> M8 {
        // Exponent not all ones (glam's and std's test, on the bits).
        M8(lanes(|i| {
            flag(self.0[i].to_bits() & 0x7f80_0000 != 0x7f80_0000)
        }))
    }
    #[inline(always)]
    pub fn is_sign_negative(self) -> M8 {
        M8(lanes(|i| flag((self.0[i].to_bits() as i32) < 0)))
    }
    f8_cmp!(lt, <);
    f8_cmp!(le, <=);
    f8_cmp!(gt, >);
    f8_cmp!(ge, >=);
}

impl M8 {
    pub const NONE: M8 = M8([0; LANES]);
    pub const ALL: M8 = M8([!0; LANES]);

    /// The flag of `lane`.
    #[inline(always)]
    pub fn get(self, lane: usize) -> bool {
        self.0[lane] != 0
    }
    #[inline(always)]
    pub fn set(&mut self, lane: usize, on: bool) {
        self.0[lane] = flag(on);
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |a, &m| a | m) != 0
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(!0, |a, &m| a & m) != 0
    }
    /// `a` where the flag is set, else `b` (a bitwise blend).
    #[inline(always)]
    pub fn select(self, a: F8, b: F8) -> F8 {
        F8(lanes(|i| {
            let m = self.0[i];
            f32::from_bits((a.0[i].to_bits() & m) | (b.0[i].to_bits() & !m))
        }))
    }
    #[inline(always)]
    pub fn select3(self, a: V3, b: V3) -> V3 {
        V3 {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
    #[inline(always)]
    pub fn select4(self, a: Q4, b: Q4) -> Q4 {
        Q4 {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
            w: self.select(a.w, b.w),
        }
    }
}

impl BitAnd for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitand(self, o: M8) -> M8 {
        M8(lanes(|i| self.0[i] & o.0[i]))
    }
}
impl BitOr for M8 {
    type Output = M8;
    #[inline(always)]
    fn bitor(self, o: M8) -> M8 {
        M8(lanes(|i| self.0[i] | o.0[i]))
    }
}
impl Not for M8 {
    type Output = M8;
    #[inline(always)]
    fn not(self) -> M8 {
        M8(lanes(|i| !self.0[i]))
    }
}
