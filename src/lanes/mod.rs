//! Struct-of-arrays lanes: the same joint of [`LANES`] agents side by side, so that one
//! SIMD instruction serves a whole pack (docs/performance.md, "Data layout"). The bottom layer:
//! it imports no other module of the crate.
//!
//! Lanes run across agents rather than across joints because agents of a crowd share the
//! skeleton: the rest offset of joint j is one broadcast value for the whole pack, and FK
//! walks the parent order once for all its agents. Plain `[f32; LANES]` loops are written
//! so that the compiler vectorises them on stable Rust (SSE2 by default, AVX2 in the
//! builds [`Kernel`] chooses at run time); `benches/sample_fk.rs` checks the effect
//! against the scalar path.
//!
//! The width is the one constant [`LANES`]. Code that holds only for 8 lanes (the
//! [`LaneBits`] masks, the transposes of [`store_agent_major`], the written-out lane
//! closures, the AVX2 builds) asserts it where it does, so that another width fails to
//! compile there.

// Indexing every component array by the lane number is the SoA idiom that vectorises.
#![allow(clippy::needless_range_loop)]

mod dispatch;
mod scalar;
mod store;
mod trig;
mod vector;

pub use dispatch::Kernel;
pub(crate) use scalar::{FLanes, MaskLanes};
pub(crate) use store::{store_agent_major, stream_agent_major};
pub(crate) use trig::{acos, atan2, sin_cos};
pub(crate) use vector::{Q4, V3};

use bytemuck::{Pod, Zeroable};
use glam::{Quat, Vec3};

/// Agents per pack.
pub const LANES: usize = 8;

/// One scalar per agent of a pack.
pub(crate) type Lane = [f32; LANES];

/// One bit per lane (bit `i` for lane `i`): which lanes of a pack a pass serves.
pub(crate) type LaneBits = u8;

/// Every lane of a pack in a [`LaneBits`].
pub(crate) const ALL_LANES: LaneBits = LaneBits::MAX;

const _: () = assert!(
    LANES == LaneBits::BITS as usize,
    "a LaneBits holds one bit per lane, and ALL_LANES is all of its bits: widen or narrow it with LANES"
);

/// One quaternion per lane.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, align(32))]
pub struct QuatLanes {
    pub x: Lane,
    pub y: Lane,
    pub z: Lane,
    pub w: Lane,
}

/// One vector per lane.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, align(32))]
pub struct Vec3Lanes {
    pub x: Lane,
    pub y: Lane,
    pub z: Lane,
}

/// One quaternion per lane, components stored as signed 16-bit fixed point.
///
/// Key postures are only read (twice per frame: the two ends of the segment), so storing
/// them at half width halves the largest memory stream of the sample pass; the
/// quantisation step (1/32767 per component) is far below a hundredth of a degree.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, align(16))]
pub(crate) struct QuatLanes16 {
    pub x: [i16; LANES],
    pub y: [i16; LANES],
    pub z: [i16; LANES],
    pub w: [i16; LANES],
}

/// Fixed-point scale of [`QuatLanes16`].
const Q16: f32 = 32767.0;

/// One [`QuatLanes16`] component as `f32`.
#[inline(always)]
fn widen(c: i16) -> f32 {
    f32::from(c) * (1.0 / Q16)
}

/// The quaternion that [`quantize`] stored as `c` (within about 3e-5 a component).
pub(crate) fn dequantize(c: [i16; 4]) -> Quat {
    Quat::from_xyzw(widen(c[0]), widen(c[1]), widen(c[2]), widen(c[3]))
}

/// A unit quaternion's components `[x, y, z, w]` in [`QuatLanes16`]'s fixed point.
pub(crate) fn quantize(q: Quat) -> [i16; 4] {
    // Round half away from zero by hand: `f32::round` is a libm call on the baseline
    // target. The cast saturates, which clamps components that rounding put past ±1.
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // The same arithmetic on the four components at once (a clip quantizes every
        // key posture when it is planned): truncation, then signed saturation.
        // SAFETY: SSE2 is part of the x86-64 baseline; the store writes 8 bytes into
        // an 8-byte array.
        unsafe {
            let x = _mm_mul_ps(
                _mm_loadu_ps([q.x, q.y, q.z, q.w].as_ptr()),
                _mm_set1_ps(Q16),
            );
            let half = _mm_or_ps(_mm_and_ps(x, _mm_set1_ps(-0.0)), _mm_set1_ps(0.5));
            let wide = _mm_cvttps_epi32(_mm_add_ps(x, half));
            let mut out = [0i16; 4];
            _mm_storel_epi64(out.as_mut_ptr().cast(), _mm_packs_epi32(wide, wide));
            out
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    quantize_each(q)
}

/// [`quantize`] one component at a time (the reference of its SSE form).
#[cfg(any(test, not(target_arch = "x86_64")))]
fn quantize_each(q: Quat) -> [i16; 4] {
    let fix = |v: f32| {
        let x = v * Q16;
        (x + 0.5f32.copysign(x)) as i16
    };
    [fix(q.x), fix(q.y), fix(q.z), fix(q.w)]
}

impl QuatLanes16 {
    pub(crate) const IDENTITY: QuatLanes16 = QuatLanes16 {
        x: [0; LANES],
        y: [0; LANES],
        z: [0; LANES],
        w: [32767; LANES],
    };

    /// Stores a [`quantize`]d quaternion in `lane`.
    #[inline(always)]
    pub(crate) fn set(&mut self, lane: usize, [x, y, z, w]: [i16; 4]) {
        self.x[lane] = x;
        self.y[lane] = y;
        self.z[lane] = z;
        self.w[lane] = w;
    }

    /// The lanes widened to `f32` (not renormalised: slerp normalises its result).
    #[inline(always)]
    pub(crate) fn widen(&self) -> QuatLanes {
        let f = |v: &[i16; LANES]| v.map(widen);
        QuatLanes {
            x: f(&self.x),
            y: f(&self.y),
            z: f(&self.z),
            w: f(&self.w),
        }
    }

    /// Lane `lane` of [`QuatLanes16::widen`], components `[x, y, z, w]`.
    #[inline(always)]
    fn widen_lane(&self, lane: usize) -> [f32; 4] {
        [self.x, self.y, self.z, self.w].map(|v| widen(v[lane]))
    }
}

impl QuatLanes {
    pub const IDENTITY: QuatLanes = QuatLanes {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
        w: [1.0; LANES],
    };

    pub fn get(&self, lane: usize) -> Quat {
        Quat::from_xyzw(self.x[lane], self.y[lane], self.z[lane], self.w[lane])
    }

    /// Lane `lane`'s components `[x, y, z, w]`.
    #[inline(always)]
    fn components(&self, lane: usize) -> [f32; 4] {
        [self.x[lane], self.y[lane], self.z[lane], self.w[lane]]
    }

    #[inline(always)]
    fn set_components(&mut self, lane: usize, [x, y, z, w]: [f32; 4]) {
        self.x[lane] = x;
        self.y[lane] = y;
        self.z[lane] = z;
        self.w[lane] = w;
    }

    pub fn set(&mut self, lane: usize, q: Quat) {
        self.x[lane] = q.x;
        self.y[lane] = q.y;
        self.z[lane] = q.z;
        self.w[lane] = q.w;
    }
}

impl Vec3Lanes {
    pub const ZERO: Vec3Lanes = Vec3Lanes {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };

    pub fn get(&self, lane: usize) -> Vec3 {
        Vec3::new(self.x[lane], self.y[lane], self.z[lane])
    }

    pub fn set(&mut self, lane: usize, v: Vec3) {
        self.x[lane] = v.x;
        self.y[lane] = v.y;
        self.z[lane] = v.z;
    }
}

/// Parameter correction that turns nlerp into a close approximation of slerp.
///
/// nlerp moves too fast near the ends and too slowly in the middle of an arc; bending `t`
/// by a cubic whose gain depends on the cosine `d` between the quaternions cancels most
/// of that. The polynomial coefficients are the least-squares fit published by
/// A. Kapoulkine ("Approximating slerp", 2015). The worst error against exact slerp is
/// measured in the tests (well under 0.1°) and needs no trigonometry, so it vectorises.
#[inline(always)]
fn corrected_t(t: f32, d: f32) -> f32 {
    let a = 1.0904 + d * (-3.2452 + d * (3.55645 - d * 1.43519));
    let b = 0.848_013 + d * (-1.06021 + d * 0.215_638);
    let c = t - 0.5;
    let k = a * c * c + b;
    t + t * c * (t - 1.0) * k
}

/// `out = slerp(a, b, t)` per lane (shortest arc), approximated as documented on
/// [`corrected_t`]; results are unit quaternions.
#[inline(always)]
pub(crate) fn slerp(a: &QuatLanes, b: &QuatLanes, t: &Lane, out: &mut QuatLanes) {
    for i in 0..LANES {
        out.set_components(i, slerp_components(a.components(i), b.components(i), t[i]));
    }
}

/// [`slerp`] of lane `lane` alone, from fixed point (the same arithmetic as widening
/// both and slerping): posing one agent of a pack costs one lane.
#[inline(always)]
pub(crate) fn slerp_lane(a: &QuatLanes16, b: &QuatLanes16, t: f32, lane: usize) -> Quat {
    let [x, y, z, w] = slerp_components(a.widen_lane(lane), b.widen_lane(lane), t);
    Quat::from_xyzw(x, y, z, w)
}

/// One lane of [`slerp`], components `[x, y, z, w]`.
#[inline(always)]
fn slerp_components(a: [f32; 4], b: [f32; 4], t: f32) -> [f32; 4] {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    let sign = 1.0f32.copysign(dot);
    let ct = corrected_t(t, dot.abs());
    weighted_unit(a, b, 1.0 - ct, ct * sign)
}

/// `a·wa + b·wb`, normalised.
#[inline(always)]
fn weighted_unit(a: [f32; 4], b: [f32; 4], wa: f32, wb: f32) -> [f32; 4] {
    let x = a[0] * wa + b[0] * wb;
    let y = a[1] * wa + b[1] * wb;
    let z = a[2] * wa + b[2] * wb;
    let w = a[3] * wa + b[3] * wb;
    let inv = 1.0 / (x * x + y * y + z * z + w * w).sqrt();
    [x * inv, y * inv, z * inv, w * inv]
}

/// `out = normalize(a + (±b − a)·t)` per lane, `b` on `a`'s side (shortest arc): a
/// point on the arc from `a` to `b`, for `t` in [0, 1] (`t = 1` gives `b`).
#[inline(always)]
pub(crate) fn nlerp(a: &QuatLanes, b: &QuatLanes, t: f32, out: &mut QuatLanes) {
    for i in 0..LANES {
        let (qa, qb) = (a.components(i), b.components(i));
        let dot = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3];
        out.set_components(i, weighted_unit(qa, qb, 1.0 - t, t.copysign(dot)));
    }
}

/// `out = a + (b − a)·t` per lane.
#[inline(always)]
pub(crate) fn lerp(a: &Vec3Lanes, b: &Vec3Lanes, t: &Lane, out: &mut Vec3Lanes) {
    for i in 0..LANES {
        out.x[i] = a.x[i] + (b.x[i] - a.x[i]) * t[i];
        out.y[i] = a.y[i] + (b.y[i] - a.y[i]) * t[i];
        out.z[i] = a.z[i] + (b.z[i] - a.z[i]) * t[i];
    }
}

/// One FK step for a pack: child world rotation `pr·local` and position `pp + pr·offset`,
/// with the rest offset shared by every lane.
#[inline(always)]
pub(crate) fn fk_step(
    pr: &QuatLanes,
    pp: &Vec3Lanes,
    local: &QuatLanes,
    offset: Vec3,
    rot: &mut QuatLanes,
    pos: &mut Vec3Lanes,
) {
    for i in 0..LANES {
        let (qx, qy, qz, qw) = (pr.x[i], pr.y[i], pr.z[i], pr.w[i]);
        let (lx, ly, lz, lw) = (local.x[i], local.y[i], local.z[i], local.w[i]);
        rot.w[i] = qw * lw - qx * lx - qy * ly - qz * lz;
        rot.x[i] = qw * lx + qx * lw + qy * lz - qz * ly;
        rot.y[i] = qw * ly - qx * lz + qy * lw + qz * lx;
        rot.z[i] = qw * lz + qx * ly - qy * lx + qz * lw;
        // v' = v + w·t + u×t with t = 2·(u×v), u the vector part.
        let (vx, vy, vz) = (offset.x, offset.y, offset.z);
        let tx = 2.0 * (qy * vz - qz * vy);
        let ty = 2.0 * (qz * vx - qx * vz);
        let tz = 2.0 * (qx * vy - qy * vx);
        pos.x[i] = pp.x[i] + vx + qw * tx + (qy * tz - qz * ty);
        pos.y[i] = pp.y[i] + vy + qw * ty + (qz * tx - qx * tz);
        pos.z[i] = pp.z[i] + vz + qw * tz + (qx * ty - qy * tx);
    }
}

/// A deterministic xorshift stream in [-1, 1), for tests.
#[cfg(test)]
pub(crate) fn signed_noise(seed: u32) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s as f32 / u32::MAX as f32) * 2.0 - 1.0
    }
}

/// Hints the cache line at `value` into L1 (x86-64; elsewhere nothing): for data
/// the next pack reads behind a pointer, fetched while this pack computes.
#[inline(always)]
pub(crate) fn prefetch<T>(value: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch only hints the cache: it never faults nor changes memory.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(value.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// [`prefetch`] of every cache line that `items` lie on.
#[inline(always)]
pub(crate) fn prefetch_slice<T>(items: &[T]) {
    const LINE: usize = 64;
    let bytes: *const u8 = items.as_ptr().cast();
    let lead = bytes as usize % LINE;
    let first = bytes.wrapping_sub(lead);
    for offset in (0..lead + std::mem::size_of_val(items)).step_by(LINE) {
        prefetch(first.wrapping_add(offset));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four-wide quantization is the per-component one, on rounding ties, on
    /// components past ±1 and on every component of random quaternions.
    #[test]
    fn quantize_rounds_as_the_reference() {
        let tie = 0.5 / Q16;
        let edges = [
            0.0,
            -0.0,
            tie,
            -tie,
            3.0 * tie,
            -3.0 * tie,
            1.0,
            -1.0,
            1.0001,
            -1.0001,
        ];
        for w in edges.chunks(2) {
            let q = Quat::from_xyzw(w[0], w[1], -w[0], -w[1]);
            assert_eq!(quantize(q), quantize_each(q), "{q}");
        }
        let mut next = signed_noise(0x51ed_270b_u32);
        for _ in 0..10_000 {
            let q = Quat::from_xyzw(next(), next(), next(), next());
            assert_eq!(quantize(q), quantize_each(q), "{q}");
        }
    }

    /// A deterministic stream of unit quaternions covering all angles.
    fn quats(n: usize) -> Vec<Quat> {
        let mut next = crate::lanes::signed_noise(0x9e37_79b9_u32);
        (0..n)
            .map(|_| Quat::from_xyzw(next(), next(), next(), next()).normalize())
            .collect()
    }

    /// Exact slerp in f64, the reference.
    fn slerp_f64(a: Quat, b: Quat, t: f64) -> glam::DQuat {
        let a = a.as_dquat();
        let mut b = b.as_dquat();
        if a.dot(b) < 0.0 {
            b = -b;
        }
        let d = a.dot(b).clamp(-1.0, 1.0);
        let theta = d.acos();
        if theta < 1e-9 {
            return a;
        }
        let s = theta.sin();
        a * (((1.0 - t) * theta).sin() / s) + b * ((t * theta).sin() / s)
    }

    #[test]
    fn approximate_slerp_within_a_tenth_of_a_degree() {
        let qs = quats(4096);
        let mut worst = 0.0f64;
        for pair in qs.chunks(2 * LANES) {
            let (mut a, mut b, mut out) = (
                QuatLanes::IDENTITY,
                QuatLanes::IDENTITY,
                QuatLanes::IDENTITY,
            );
            for l in 0..LANES {
                a.set(l, pair[l]);
                b.set(l, pair[LANES + l]);
            }
            for step in 0..=16 {
                let t = step as f32 / 16.0;
                slerp(&a, &b, &[t; LANES], &mut out);
                for l in 0..LANES {
                    let exact = slerp_f64(a.get(l), b.get(l), t as f64);
                    let got = out.get(l).as_dquat();
                    let angle = 2.0 * got.dot(exact).abs().min(1.0).acos();
                    worst = worst.max(angle.to_degrees());
                }
            }
        }
        assert!(worst < 0.1, "worst slerp error {worst}°");
    }

    #[test]
    fn fk_step_matches_glam() {
        let qs = quats(3 * LANES);
        let (mut pr, mut local, mut rot) = (
            QuatLanes::IDENTITY,
            QuatLanes::IDENTITY,
            QuatLanes::IDENTITY,
        );
        let (mut pp, mut pos) = (Vec3Lanes::ZERO, Vec3Lanes::ZERO);
        let offset = Vec3::new(0.1, -0.3, 0.05);
        for l in 0..LANES {
            pr.set(l, qs[l]);
            local.set(l, qs[LANES + l]);
            pp.set(l, Vec3::splat(l as f32));
        }
        fk_step(&pr, &pp, &local, offset, &mut rot, &mut pos);
        for l in 0..LANES {
            let r = qs[l] * qs[LANES + l];
            assert!(rot.get(l).dot(r).abs() > 1.0 - 1e-6);
            let p = Vec3::splat(l as f32) + qs[l] * offset;
            assert!(pos.get(l).distance(p) < 1e-6);
        }
    }
}
