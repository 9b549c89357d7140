//! Lane vectors and quaternions with operators. Values mirror glam's formulas
//! (`Quat::from_rotation_arc`, `from_mat3`, XYZ Euler angles) so that batched passes
//! follow their scalar references; checked against glam in the tests.

use std::ops::{Add, Neg, Sub};

use glam::{Quat, Vec3};

use super::scalar::{FLanes, MaskLanes};
use super::trig::{atan2, sin_cos};
use super::{QuatLanes, Vec3Lanes};

/// One vector per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3 {
    pub x: FLanes,
    pub y: FLanes,
    pub z: FLanes,
}

impl V3 {
    pub const ZERO: V3 = V3 {
        x: FLanes::ZERO,
        y: FLanes::ZERO,
        z: FLanes::ZERO,
    };

    #[inline(always)]
    pub fn splat(v: Vec3) -> V3 {
        V3 {
            x: v.x.into(),
            y: v.y.into(),
            z: v.z.into(),
        }
    }
    #[inline(always)]
    pub fn get(&self, lane: usize) -> Vec3 {
        Vec3::new(self.x.0[lane], self.y.0[lane], self.z.0[lane])
    }
    #[inline(always)]
    pub fn set(&mut self, lane: usize, v: Vec3) {
        (self.x.0[lane], self.y.0[lane], self.z.0[lane]) = (v.x, v.y, v.z);
    }
    #[inline(always)]
    pub fn scale(self, s: FLanes) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    pub fn dot(self, o: V3) -> FLanes {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn cross(self, o: V3) -> V3 {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }
    #[inline(always)]
    pub fn length_squared(self) -> FLanes {
        self.dot(self)
    }
    #[inline(always)]
    pub fn length(self) -> FLanes {
        self.length_squared().sqrt()
    }
    #[inline(always)]
    pub fn is_finite(self) -> MaskLanes {
        self.x.is_finite() & self.y.is_finite() & self.z.is_finite()
    }
    /// glam's `normalize_or`: `fallback` where the length is zero or not finite.
    #[inline(always)]
    pub fn normalize_or(self, fallback: V3) -> V3 {
        let rcp = 1.0 / self.length();
        (rcp.is_finite() & rcp.gt(0.0)).select3(self.scale(rcp), fallback)
    }
    /// glam's `any_orthonormal_vector` for unit `self` (Pixar's branchless basis).
    #[inline(always)]
    pub fn any_orthonormal(self) -> V3 {
        let sign = FLanes::ONE.copysign(self.z);
        let a = -1.0 / (sign + self.z);
        V3 {
            x: self.x * self.y * a,
            y: sign + self.y * self.y * a,
            z: -self.y,
        }
    }
}

macro_rules! v3_op {
    ($tr:ident, $f:ident) => {
        impl $tr for V3 {
            type Output = V3;
            #[inline(always)]
            fn $f(self, o: V3) -> V3 {
                V3 {
                    x: self.x.$f(o.x),
                    y: self.y.$f(o.y),
                    z: self.z.$f(o.z),
                }
            }
        }
    };
}
v3_op!(Add, add);
v3_op!(Sub, sub);

impl Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

impl From<Vec3Lanes> for V3 {
    #[inline(always)]
    fn from(v: Vec3Lanes) -> V3 {
        V3 {
            x: FLanes(v.x),
            y: FLanes(v.y),
            z: FLanes(v.z),
        }
    }
}

impl From<V3> for Vec3Lanes {
    #[inline(always)]
    fn from(v: V3) -> Vec3Lanes {
        Vec3Lanes {
            x: v.x.0,
            y: v.y.0,
            z: v.z.0,
        }
    }
}

/// One quaternion per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Q4 {
    pub x: FLanes,
    pub y: FLanes,
    pub z: FLanes,
    pub w: FLanes,
}

impl Q4 {
    pub const IDENTITY: Q4 = Q4 {
        x: FLanes::ZERO,
        y: FLanes::ZERO,
        z: FLanes::ZERO,
        w: FLanes::ONE,
    };

    #[inline(always)]
    pub fn splat(q: Quat) -> Q4 {
        Q4 {
            x: q.x.into(),
            y: q.y.into(),
            z: q.z.into(),
            w: q.w.into(),
        }
    }
    #[inline(always)]
    pub fn get(&self, lane: usize) -> Quat {
        Quat::from_xyzw(
            self.x.0[lane],
            self.y.0[lane],
            self.z.0[lane],
            self.w.0[lane],
        )
    }
    #[inline(always)]
    pub fn set(&mut self, lane: usize, q: Quat) {
        (
            self.x.0[lane],
            self.y.0[lane],
            self.z.0[lane],
            self.w.0[lane],
        ) = (q.x, q.y, q.z, q.w);
    }
    /// The inverse of a unit quaternion.
    #[inline(always)]
    pub fn conjugate(self) -> Q4 {
        Q4 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
            w: self.w,
        }
    }
    #[inline(always)]
    pub fn length_squared(self) -> FLanes {
        self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w
    }
    #[inline(always)]
    pub fn is_finite(self) -> MaskLanes {
        self.x.is_finite() & self.y.is_finite() & self.z.is_finite() & self.w.is_finite()
    }
    #[inline(always)]
    pub fn normalize(self) -> Q4 {
        let inv = 1.0 / self.length_squared().sqrt();
        Q4 {
            x: self.x * inv,
            y: self.y * inv,
            z: self.z * inv,
            w: self.w * inv,
        }
    }
    /// Hamilton product `self · o`.
    #[inline(always)]
    pub fn mul_quat(self, o: Q4) -> Q4 {
        let (a, b) = (self, o);
        Q4 {
            w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
            x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        }
    }
    /// `self · v · self⁻¹` for unit `self`: `v + w·t + u×t` with `t = 2·(u×v)`.
    #[inline(always)]
    pub fn rotate(self, v: V3) -> V3 {
        let u = V3 {
            x: self.x,
            y: self.y,
            z: self.z,
        };
        let t = u.cross(v);
        let t = t + t;
        v + t.scale(self.w) + u.cross(t)
    }
    /// Rotation by `angle` about X.
    #[inline(always)]
    pub fn from_rotation_x(angle: FLanes) -> Q4 {
        let (s, c) = sin_cos(angle * 0.5);
        Q4 {
            x: s,
            y: FLanes::ZERO,
            z: FLanes::ZERO,
            w: c,
        }
    }
    /// Rotation by `angle` about Y.
    #[inline(always)]
    pub fn from_rotation_y(angle: FLanes) -> Q4 {
        let (s, c) = sin_cos(angle * 0.5);
        Q4 {
            x: FLanes::ZERO,
            y: s,
            z: FLanes::ZERO,
            w: c,
        }
    }
    /// glam's `from_rotation_arc` for unit vectors; `half_turn` is the rotation used when
    /// `to ≈ −from` (glam: π about `from.any_orthonormal_vector()`), precomputed per lane.
    #[inline(always)]
    pub fn from_rotation_arc(from: V3, to: V3, half_turn: Q4) -> Q4 {
        const ONE_MINUS_EPS: f32 = 1.0 - 2.0 * f32::EPSILON;
        let dot = from.dot(to);
        let c = from.cross(to);
        let arc = Q4 {
            x: c.x,
            y: c.y,
            z: c.z,
            w: 1.0 + dot,
        }
        .normalize();
        let q = dot.lt(-ONE_MINUS_EPS).select4(half_turn, arc);
        dot.gt(ONE_MINUS_EPS).select4(Q4::IDENTITY, q)
    }
    /// glam's `Quat::from_mat3` (DirectXMath's branch on the largest component, here by
    /// selects) for the rotation with columns `c0, c1, c2`.
    #[inline(always)]
    pub fn from_cols(c0: V3, c1: V3, c2: V3) -> Q4 {
        let (m00, m01, m02) = (c0.x, c0.y, c0.z);
        let (m10, m11, m12) = (c1.x, c1.y, c1.z);
        let (m20, m21, m22) = (c2.x, c2.y, c2.z);
        let low = m22.le(0.0);
        let dif10 = m11 - m00;
        let sum10 = m11 + m00;
        let x_big = low & dif10.le(0.0);
        let y_big = low & !dif10.le(0.0);
        let z_big = !low & sum10.le(0.0);
        // A macro, not a closure: closures are not always inlined (see `scalar::lanes`).
        macro_rules! pick {
            ($x:expr, $y:expr, $z:expr, $w:expr) => {
                x_big.select($x, y_big.select($y, z_big.select($z, $w)))
            };
        }
        let four = pick!(
            (1.0 - m22) - dif10,
            (1.0 - m22) + dif10,
            (1.0 + m22) - sum10,
            (1.0 + m22) + sum10
        );
        let inv = 0.5 / four.sqrt();
        let (s01, s12, s20) = (m01 + m10, m12 + m21, m20 + m02);
        let (d12, d20, d01) = (m12 - m21, m20 - m02, m01 - m10);
        Q4 {
            x: pick!(four, s01, s20, d12) * inv,
            y: pick!(s01, four, s12, d20) * inv,
            z: pick!(s20, s12, four, d01) * inv,
            w: pick!(d12, d20, d01, four) * inv,
        }
    }
    /// glam's `to_euler(EulerRot::XYZ)`.
    #[inline(always)]
    pub fn to_euler_xyz(self) -> V3 {
        let [x, y, z] = self.euler_xyz_directions();
        V3 {
            x: atan2(x.1, x.0),
            y: atan2(y.1, y.0),
            z: atan2(z.1, z.0),
        }
    }
    /// The XYZ Euler angles as directions `(c, s)`, the angle being `atan2(s, c)`: what a
    /// range test on the angles needs without the arctangents.
    #[inline(always)]
    pub fn euler_xyz_directions(self) -> [(FLanes, FLanes); 3] {
        let (x, y, z, w) = (self.x, self.y, self.z, self.w);
        let (x2, y2, z2) = (x + x, y + y, z + z);
        let (xx, xy, xz) = (x * x2, x * y2, x * z2);
        let (yy, yz, zz) = (y * y2, y * z2, z * z2);
        let (wx, wy, wz) = (w * x2, w * y2, w * z2);
        let (c0x, c1x) = (1.0 - (yy + zz), xy - wz);
        let (c1y, c1z) = (1.0 - (xx + zz), yz + wx);
        let (c2x, c2y, c2z) = (xz + wy, yz - wx, 1.0 - (xx + yy));
        let cy = (c0x * c0x + c1x * c1x).sqrt();
        // Near the gimbal lock glam takes X from the second column and sets Z to zero.
        let regular = cy.gt(16.0 * f32::EPSILON);
        [
            (regular.select(c2z, c1y), regular.select(-c2y, c1z)),
            (cy, c2x),
            (
                regular.select(c0x, FLanes::ONE),
                -regular.select(c1x, FLanes::ZERO),
            ),
        ]
    }
    /// glam's `Quat::from_euler(EulerRot::XYZ, x, y, z)` from the `(cos, sin)` of each
    /// angle's half.
    #[inline(always)]
    pub fn from_euler_xyz_halves([(ci, si), (cj, sj), (ch, sh)]: [(FLanes, FLanes); 3]) -> Q4 {
        let sj = -sj;
        let (cc, cs, sc, ss) = (ci * ch, ci * sh, si * ch, si * sh);
        Q4 {
            x: cj * sc - sj * cs,
            y: -(cj * ss + sj * cc),
            z: cj * cs - sj * sc,
            w: cj * cc + sj * ss,
        }
    }
}

impl From<QuatLanes> for Q4 {
    #[inline(always)]
    fn from(q: QuatLanes) -> Q4 {
        Q4 {
            x: FLanes(q.x),
            y: FLanes(q.y),
            z: FLanes(q.z),
            w: FLanes(q.w),
        }
    }
}

impl From<Q4> for QuatLanes {
    #[inline(always)]
    fn from(q: Q4) -> QuatLanes {
        QuatLanes {
            x: q.x.0,
            y: q.y.0,
            z: q.z.0,
            w: q.w.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::LANES;

    #[test]
    fn rotations_match_glam() {
        let mut next = crate::lanes::signed_noise(0x2545_f491_u32);
        for _ in 0..500 {
            let mut q = Q4::IDENTITY;
            let (mut a, mut b) = (V3::ZERO, V3::ZERO);
            for i in 0..LANES {
                q.set(
                    i,
                    Quat::from_xyzw(next(), next(), next(), next()).normalize(),
                );
                a.set(i, Vec3::new(next(), next(), next()).normalize());
                b.set(i, Vec3::new(next(), next(), next()).normalize());
            }
            let e = q.to_euler_xyz();
            let half = |a: FLanes| {
                let (s, c) = sin_cos(a * 0.5);
                (c, s)
            };
            let back = Q4::from_euler_xyz_halves([half(e.x), half(e.y), half(e.z)]);
            let m = glam::Mat3::from_quat;
            let cols = |i: usize| {
                let m = m(q.get(i));
                (m.x_axis, m.y_axis, m.z_axis)
            };
            let mut c = [V3::ZERO; 3];
            for i in 0..LANES {
                let (x, y, z) = cols(i);
                c[0].set(i, x);
                c[1].set(i, y);
                c[2].set(i, z);
            }
            let from_m = Q4::from_cols(c[0], c[1], c[2]);
            let half = Q4::splat(Quat::IDENTITY);
            let arc = Q4::from_rotation_arc(a, b, half);
            let rotated = q.rotate(a);
            for i in 0..LANES {
                let g = q.get(i);
                let (x, y, z) = g.to_euler(glam::EulerRot::XYZ);
                assert!(e.get(i).distance(Vec3::new(x, y, z)) < 1e-5, "{g}");
                assert!(back.get(i).dot(g).abs() > 1.0 - 1e-6);
                assert!(from_m.get(i).dot(g).abs() > 1.0 - 1e-6);
                let ga = Quat::from_rotation_arc(a.get(i), b.get(i));
                assert!(arc.get(i).dot(ga).abs() > 1.0 - 1e-6);
                assert!(rotated.get(i).distance(g * a.get(i)) < 1e-6);
                let p = q.get(i) * Quat::from_rotation_x(0.3);
                assert!(
                    q.mul_quat(Q4::splat(Quat::from_rotation_x(0.3)))
                        .get(i)
                        .dot(p)
                        > 1.0 - 1e-6
                );
            }
        }
    }
}
