//! A joint's XYZ Euler range for [`LANES`] arms at once: the range test and the clamp of
//! `joint_limits`, decided on the directions whose angles the Euler angles are (see
//! `ArcLanes`), without arctangents, sines or cosines.

use glam::Vec3;

use super::joint_limits::{Arc, Limits};
use crate::lanes::LANES;
use crate::lanes::{FLanes, MaskLanes, Q4, V3};

/// One Euler angle's range per lane: the lane form of `joint_limits::Arc`.
#[derive(Debug, Clone, Copy)]
struct ArcLanes {
    from: (FLanes, FLanes),
    to: (FLanes, FLanes),
    wide: MaskLanes,
    full: MaskLanes,
    empty: MaskLanes,
}

impl ArcLanes {
    /// `arcs[lane]` in each lane.
    fn gather(arcs: [&Arc; LANES]) -> ArcLanes {
        let f = |get: &dyn Fn(&Arc) -> f32| FLanes(arcs.map(get));
        let mut lanes = ArcLanes {
            from: (f(&|a| a.from.0), f(&|a| a.from.1)),
            to: (f(&|a| a.to.0), f(&|a| a.to.1)),
            wide: MaskLanes::NONE,
            full: MaskLanes::NONE,
            empty: MaskLanes::NONE,
        };
        for (lane, arc) in arcs.iter().enumerate() {
            lanes.wide.set(lane, arc.wide);
            lanes.full.set(lane, arc.full);
            lanes.empty.set(lane, arc.empty);
        }
        lanes
    }

    /// Whether the angle of the direction `(c, s)` lies on the arc.
    #[inline(always)]
    fn contains(&self, (c, s): (FLanes, FLanes)) -> MaskLanes {
        // Counter-clockwise from `from`, and `to` counter-clockwise from it.
        let after_from = (self.from.0 * s - self.from.1 * c).ge(0.0);
        let before_to = (c * self.to.1 - s * self.to.0).ge(0.0);
        let on = (after_from & before_to) | (self.wide & (after_from | before_to));
        (on | self.full) & !self.empty
    }
}

/// A pseudo-angle of the direction `(c, s)`: increasing with `atan2(s, c)` over
/// `[−π, π]`, from −2 to 2 (the sign of a zero `s` telling −π from π, as for `atan2`),
/// and free of arctangents.
#[inline(always)]
fn pseudo_angle((c, s): (FLanes, FLanes)) -> FLanes {
    let d = c.abs() + s.abs();
    let t = d.gt(0.0).select(1.0 - c / d, FLanes::ZERO);
    s.is_sign_negative().select(-t, t)
}

/// `(cos, sin)` of half the angle of the direction `(c, s)` (any length but zero, which
/// gives the zero angle's), from square roots: away from ±π by the cosine's half-angle
/// formula, near ±π by the sine's.
#[inline(always)]
fn half_angle((c, s): (FLanes, FLanes)) -> (FLanes, FLanes) {
    let r = (c * c + s * s).sqrt();
    let ok = r.gt(0.0);
    let (c, s) = (
        ok.select(c / r, FLanes::ONE),
        ok.select(s / r, FLanes::ZERO),
    );
    let near = (0.5 * (1.0 + c)).max(0.0).sqrt();
    let far = (0.5 * (1.0 - c)).max(0.0).sqrt().copysign(s);
    let front = c.ge(0.0);
    (
        front.select(near, s / (2.0 * far)),
        front.select(s / (2.0 * near), far),
    )
}

/// One end of an Euler angle's range: its pseudo-angle (±2 beyond ±π) and the
/// `(cos, sin)` of its half.
#[derive(Debug, Clone, Copy)]
struct BoundLanes {
    pseudo: FLanes,
    half: (FLanes, FLanes),
}

impl BoundLanes {
    fn gather(angles: [f32; LANES]) -> BoundLanes {
        let pseudo = angles.map(|a| {
            if a >= std::f32::consts::PI {
                2.0
            } else if a <= -std::f32::consts::PI {
                -2.0
            } else {
                pseudo_angle((FLanes::splat(a.cos()), FLanes::splat(a.sin()))).0[0]
            }
        });
        let half = |f: fn(f64) -> f64| FLanes(angles.map(|a| f(0.5 * f64::from(a)) as f32));
        BoundLanes {
            pseudo: FLanes(pseudo),
            half: (half(f64::cos), half(f64::sin)),
        }
    }
}

/// One joint's XYZ Euler range per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct LimitLanes {
    pub(super) min: V3,
    pub(super) max: V3,
    arcs: [ArcLanes; 3],
    /// The ranges' ends per axis, for [`LimitLanes::clamp`].
    lo: [BoundLanes; 3],
    hi: [BoundLanes; 3],
}

impl LimitLanes {
    /// `limits[lane]` in each lane.
    pub(super) fn gather(limits: [&Limits; LANES]) -> LimitLanes {
        let f = |get: &dyn Fn(&Limits) -> f32| FLanes(limits.map(get));
        let v = |get: &dyn Fn(&Limits) -> Vec3| V3 {
            x: f(&|l| get(l).x),
            y: f(&|l| get(l).y),
            z: f(&|l| get(l).z),
        };
        let bound = |k: usize, end: &dyn Fn(&Limits) -> Vec3| {
            BoundLanes::gather(limits.map(|l| end(l).to_array()[k]))
        };
        LimitLanes {
            min: v(&|l| l.range.min),
            max: v(&|l| l.range.max),
            arcs: std::array::from_fn(|k| ArcLanes::gather(limits.map(|l| &l.arcs[k]))),
            lo: std::array::from_fn(|k| bound(k, &|l| l.range.min)),
            hi: std::array::from_fn(|k| bound(k, &|l| l.range.max)),
        }
    }

    /// Whether the Euler angles of `q` lie within the range (with [`LIMIT_SLACK`]).
    #[inline(always)]
    pub(super) fn contains(&self, q: Q4) -> MaskLanes {
        self.contains_directions(&q.euler_xyz_directions())
    }

    /// [`LimitLanes::contains`] on the Euler angles' directions.
    #[inline(always)]
    fn contains_directions(&self, [x, y, z]: &[(FLanes, FLanes); 3]) -> MaskLanes {
        self.arcs[0].contains(*x) & self.arcs[1].contains(*y) & self.arcs[2].contains(*z)
    }

    /// `joint_limits::clamp`: `q` where it is in range, else its clamped Euler angles; the mask
    /// says which lanes were clamped. The angles stay directions: each is compared with
    /// its range's ends by pseudo-angle and rebuilt from its half's cosine and sine, so no
    /// arctangent, sine or cosine is evaluated.
    #[inline(always)]
    pub(super) fn clamp(&self, q: Q4) -> (Q4, MaskLanes) {
        let dirs = q.euler_xyz_directions();
        let inside = self.contains_directions(&dirs);
        if inside.all() {
            return (q, MaskLanes::NONE);
        }
        // A loop: a closure (`array::from_fn`'s) can land out of line, compiled without
        // the caller's AVX2.
        let mut halves = [(FLanes::splat(0.0), FLanes::splat(0.0)); 3];
        for (k, half) in halves.iter_mut().enumerate() {
            let (lo, hi) = (&self.lo[k], &self.hi[k]);
            // As `min(max(e, lo), hi)`, which gives `hi` for a range with `lo > hi`.
            let p = pseudo_angle(dirs[k]);
            let below = p.lt(lo.pseudo);
            let above = below.select(lo.pseudo, p).gt(hi.pseudo);
            let (c, s) = half_angle(dirs[k]);
            *half = (
                above.select(hi.half.0, below.select(lo.half.0, c)),
                above.select(hi.half.1, below.select(lo.half.1, s)),
            );
        }
        (
            inside.select4(q, Q4::from_euler_xyz_halves(halves).normalize()),
            !inside,
        )
    }

    /// `joint_limits::violation`: the summed excess of the Euler angles of `q` (radians).
    #[inline(always)]
    pub(super) fn violation(&self, q: Q4) -> FLanes {
        let e = q.to_euler_xyz();
        let ex = |v: FLanes, lo: FLanes, hi: FLanes| (lo - v).max(0.0) + (v - hi).max(0.0);
        ex(e.x, self.min.x, self.max.x)
            + ex(e.y, self.min.y, self.max.y)
            + ex(e.z, self.min.z, self.max.z)
    }
}

#[cfg(test)]
mod tests {
    use glam::Quat;

    use super::*;
    use crate::ik::joint_limits::tests::{random_limits, ranges};

    /// Random limits and a random rotation for each lane.
    fn random_lanes(next: &mut impl FnMut() -> f32) -> ([Limits; LANES], Q4) {
        let lim = std::array::from_fn(|_| Limits::new(random_limits(&mut *next, &ranges())));
        let mut q = Q4::IDENTITY;
        for lane in 0..LANES {
            q.set(
                lane,
                Quat::from_xyzw(next(), next(), next(), next()).normalize(),
            );
        }
        (lim, q)
    }

    /// The lane form decides as the scalar arc test, lane by lane, on every rotation
    /// (`joint_limits::tests` checks the scalar test against the Euler angles).
    #[test]
    fn lane_arc_test_decides_as_the_scalar_one() {
        let mut next = crate::lanes::signed_noise(0x1234_5678_u32);
        let mut inside = 0;
        for _ in 0..4000 {
            let (lim, q) = random_lanes(&mut next);
            let got = LimitLanes::gather(std::array::from_fn(|i| &lim[i])).contains(q);
            for (lane, l) in lim.iter().enumerate() {
                let want = l.contains(q.get(lane));
                assert_eq!(got.get(lane), want, "{l:?} {}", q.get(lane));
                inside += usize::from(want);
            }
        }
        assert!(inside > 2000, "{inside}");
    }

    /// The trig-free clamp gives the scalar reference's rotation (`joint_limits::clamp`:
    /// Euler angles by `atan2`, clamped, rebuilt by `sin_cos`) lane by lane, to 1e-6 rad,
    /// and clamps the same lanes.
    #[test]
    fn lane_clamp_gives_the_scalar_clamp() {
        let mut next = crate::lanes::signed_noise(0x0bad_cafe_u32);
        let (mut clamped, mut worst) = (0, 0.0f32);
        for _ in 0..4000 {
            let (lim, q) = random_lanes(&mut next);
            let (got, mask) = LimitLanes::gather(std::array::from_fn(|i| &lim[i])).clamp(q);
            for (lane, l) in lim.iter().enumerate() {
                let (want, limited) = crate::ik::joint_limits::clamp(l, q.get(lane));
                if !mask.any() {
                    assert!(!limited);
                    continue;
                }
                assert_eq!(mask.get(lane), limited, "{l:?} {}", q.get(lane));
                clamped += usize::from(limited);
                // The angle between the two, accurate near zero (unlike `angle_between`).
                let r = got.get(lane).inverse() * want;
                worst = worst.max(2.0 * r.xyz().length().atan2(r.w.abs()));
            }
        }
        assert!(clamped > 4000, "{clamped}");
        assert!(worst < 1e-6, "worst {worst} rad");
    }

    /// The pseudo-angle orders directions as their `atan2` does, ±π apart by the sign of
    /// a zero sine; the half angle's cosine and sine are those of half the `atan2`.
    #[test]
    fn pseudo_and_half_angles_follow_atan2() {
        let mut next = crate::lanes::signed_noise(0x5eed_u32);
        let mut last = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        let mut angles: Vec<(f32, f32)> = (0..20_000)
            .map(|_| {
                let (c, s) = (next(), next());
                (
                    s.atan2(c),
                    pseudo_angle((FLanes::splat(c), FLanes::splat(s))).0[0],
                )
            })
            .collect();
        angles.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (a, p) in angles {
            assert!(p >= last.1 || a == last.0, "{a}: {p} after {last:?}");
            last = (a, p);
        }
        let (pi, m_pi) = (
            pseudo_angle((FLanes::splat(-1.0), FLanes::splat(0.0))).0[0],
            pseudo_angle((FLanes::splat(-1.0), FLanes::splat(-0.0))).0[0],
        );
        assert_eq!((pi, m_pi), (2.0, -2.0));
        for _ in 0..20_000 {
            let (c, s) = (next(), next());
            let (hc, hs) = half_angle((FLanes::splat(c), FLanes::splat(s)));
            let half = 0.5 * f64::from(s).atan2(f64::from(c));
            let err =
                (f64::from(hc.0[0]) - half.cos()).abs() + (f64::from(hs.0[0]) - half.sin()).abs();
            assert!(err < 1e-6, "({c}, {s}): {err}");
        }
    }
}
