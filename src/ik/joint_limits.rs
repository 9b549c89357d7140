//! Joint limits of the chain (skeleton data, XYZ Euler ranges): rotations rebuilt from the
//! particles are clamped into range, and what a joint cannot take goes up the chain.
//!
//! - Clavicle: each of the sternoclavicular and acromioclavicular rotations is the shortest
//!   arc from its rest bone to the particle's bone, clamped; the acromioclavicular joint
//!   then aims at the shoulder particle from wherever the clamped parent put it.
//! - Shoulder: a shoulder rotation out of range moves the swivel angle (the arm's only
//!   redundancy) to the nearest angle whose shoulder rotation is in range, searched outward
//!   from the preferred one; only when no swivel works is the shoulder clamped.
//! - Elbow: flexion is clamped by the closure; twist (local Y) is kept from the warm start
//!   or taken from the wrist target, clamped.
//! - Wrist: its orientation target's twist goes to the elbow first, the rest is clamped.

use glam::{Quat, Vec3};

use super::chain::{ArmChain, TwoBone, AC, ELBOW, SC, SHOULDER, WRIST};
use super::swivel::{close, elbow_direction, Closure};
use crate::body::JointLimits;

/// Slack on limit tests against rounding (radians).
pub(super) const LIMIT_SLACK: f32 = 1e-5;
/// Step of the outward swivel search (radians).
pub(super) const SWIVEL_STEP: f32 = 5.0 * std::f32::consts::PI / 180.0;
/// Steps on each side: the search covers the whole circle.
pub(super) const SWIVEL_STEPS: u32 = 36;
/// Ternary-search steps for a swivel window narrower than a step.
pub(super) const SWIVEL_REFINEMENTS: u32 = 24;
/// Bisections refining the first feasible swivel toward the preferred one (≈ 0.02°).
pub(super) const SWIVEL_BISECTIONS: u32 = 8;

/// One Euler angle's range (with [`LIMIT_SLACK`]) as a test on the direction whose
/// angle it is: the range is an arc of the circle, and a direction lies on it by the signs
/// of two cross products. This decides what `atan2` and two comparisons decide, for a
/// tenth of the instructions (the tests run at every relaxation step and swivel tried).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Arc {
    /// `(cos, sin)` of the arc's ends.
    pub from: (f32, f32),
    pub to: (f32, f32),
    /// Arcs longer than a half turn, the whole circle, and empty ranges.
    pub wide: bool,
    pub full: bool,
    pub empty: bool,
}

impl Arc {
    /// The arc `[lo − LIMIT_SLACK, hi + LIMIT_SLACK]`, cut to the `[−π, π]` that angles
    /// from `atan2` lie in.
    fn new(lo: f32, hi: f32) -> Arc {
        use std::f32::consts::PI;
        let lo = (lo - LIMIT_SLACK).max(-PI);
        let hi = (hi + LIMIT_SLACK).min(PI);
        Arc {
            from: (lo.cos(), lo.sin()),
            to: (hi.cos(), hi.sin()),
            wide: hi - lo > PI,
            full: lo <= -PI && hi >= PI,
            // Also a NaN bound: nothing compares within it.
            empty: lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()),
        }
    }

    /// Whether the angle of the direction `(c, s)` lies on the arc.
    #[inline(always)]
    fn contains(&self, (c, s): (f32, f32)) -> bool {
        // Counter-clockwise from `from`, and `to` counter-clockwise from it.
        let after_from = self.from.0 * s - self.from.1 * c >= 0.0;
        let before_to = c * self.to.1 - s * self.to.0 >= 0.0;
        let on = (after_from && before_to) || (self.wide && (after_from || before_to));
        (on || self.full) && !self.empty
    }
}

/// A chain joint's limits with the arcs of their three angle ranges, made once per chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Limits {
    pub range: JointLimits,
    pub arcs: [Arc; 3],
}

impl Limits {
    pub(super) fn new(range: JointLimits) -> Limits {
        let (min, max) = (range.min, range.max);
        Limits {
            range,
            arcs: [
                Arc::new(min.x, max.x),
                Arc::new(min.y, max.y),
                Arc::new(min.z, max.z),
            ],
        }
    }

    /// `range.contains(q, LIMIT_SLACK)`, decided on the Euler angles' directions.
    #[inline]
    pub(super) fn contains(&self, q: Quat) -> bool {
        let [x, y, z] = euler_xyz_directions(q);
        self.arcs[0].contains(x) && self.arcs[1].contains(y) && self.arcs[2].contains(z)
    }
}

/// The XYZ Euler angles of `q` as directions `(c, s)`, the angle being `atan2(s, c)` as in
/// glam's `to_euler(EulerRot::XYZ)`.
#[inline]
pub(super) fn euler_xyz_directions(q: Quat) -> [(f32, f32); 3] {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let (x2, y2, z2) = (x + x, y + y, z + z);
    let (xx, xy, xz) = (x * x2, x * y2, x * z2);
    let (yy, yz, zz) = (y * y2, y * z2, z * z2);
    let (wx, wy, wz) = (w * x2, w * y2, w * z2);
    let (c0x, c1x) = (1.0 - (yy + zz), xy - wz);
    let (c1y, c1z) = (1.0 - (xx + zz), yz + wx);
    let (c2x, c2y, c2z) = (xz + wy, yz - wx, 1.0 - (xx + yy));
    let cy = (c0x * c0x + c1x * c1x).sqrt();
    // Near the gimbal lock glam takes X from the second column and sets Z to zero.
    if cy > 16.0 * f32::EPSILON {
        [(c2z, -c2y), (cy, c2x), (c0x, -c1x)]
    } else {
        [(c1y, c1z), (cy, c2x), (1.0, 0.0)]
    }
}

/// `q` clamped into `limits`, and whether it had to be.
pub(super) fn clamp(limits: &Limits, q: Quat) -> (Quat, bool) {
    if limits.contains(q) {
        (q, false)
    } else {
        (limits.range.clamp(q).normalize(), true)
    }
}

/// Clavicle rotations (sternoclavicular, acromioclavicular) that put the acromioclavicular
/// joint and the shoulder as near the particles as the limits allow; `true` if clamped.
pub(super) fn clavicle(chain: &ArmChain, particles: &[Vec3; 2]) -> ([Quat; 2], bool) {
    let sc_pos = chain.rest[SC];
    let [rest_ac, rest_sh] = chain.bone_dirs;
    let to_ac = (particles[0] - sc_pos).normalize_or(rest_ac);
    let (q_sc, l0) = clamp(&chain.limits[SC], Quat::from_rotation_arc(rest_ac, to_ac));
    let ac_pos = sc_pos + q_sc * chain.offsets[AC];
    let to_sh = (q_sc.inverse() * (particles[1] - ac_pos)).normalize_or(rest_sh);
    let (q_ac, l1) = clamp(&chain.limits[AC], Quat::from_rotation_arc(rest_sh, to_sh));
    ([q_sc, q_ac], l0 || l1)
}

/// The elbow's twist about its local Y axis (the forearm) in `q`, clamped to its limits,
/// and whether it had to be.
pub(super) fn elbow_twist(chain: &ArmChain, q: Quat) -> (Quat, bool) {
    let lim = &chain.limits[ELBOW].range;
    // The twist of a swing·twist split about Y: the angle of (w, y), folded into (−π, π].
    let q = if q.w < 0.0 { -q } else { q };
    let angle = 2.0 * q.y.atan2(q.w);
    let clamped = angle.clamp(lim.min.y, lim.max.y);
    (Quat::from_rotation_y(clamped), clamped != angle)
}

/// How far `q` lies outside `limits`: the summed excess of its XYZ Euler angles (radians).
fn violation(limits: &JointLimits, q: Quat) -> f32 {
    let e = crate::body::to_xyz(q);
    ((limits.min - e).max(Vec3::ZERO) + (e - limits.max).max(Vec3::ZERO)).element_sum()
}

/// The arm closed from the shoulder toward `n` at distance `d`, with the swivel as near
/// `phi` as the shoulder's limits allow. Returns the closure and whether a limit bound.
///
/// The swivel circle is scanned outward from `phi` (alternating sides, outward first so
/// that left and right mirror); the first in-range step is refined by bisection toward
/// `phi`. When no swivel is in range, the least-violating one (refined) is used and clamped.
pub(super) fn close_within_limits(
    chain: &ArmChain,
    two: &TwoBone,
    parent: Quat,
    n: Vec3,
    d: f32,
    phi: f32,
) -> (Closure, bool) {
    let side = chain.side;
    let lim = &chain.limits[SHOULDER];
    let at = |phi: f32| close(chain, two, parent, n, d, elbow_direction(n, phi, side));
    let preferred = at(phi);
    if lim.contains(preferred.shoulder) {
        return (preferred, false);
    }
    let mut least = (violation(&lim.range, preferred.shoulder), phi);
    for k in 1..=SWIVEL_STEPS {
        for dir in [side.sign(), -side.sign()] {
            let hit = phi + dir * k as f32 * SWIVEL_STEP;
            let found = at(hit);
            if lim.contains(found.shoulder) {
                let (mut bad, mut good, mut best) = (hit - dir * SWIVEL_STEP, hit, found);
                for _ in 0..SWIVEL_BISECTIONS {
                    let mid = 0.5 * (bad + good);
                    let c = at(mid);
                    if lim.contains(c.shoulder) {
                        (good, best) = (mid, c);
                    } else {
                        bad = mid;
                    }
                }
                return (best, true);
            }
            let v = violation(&lim.range, found.shoulder);
            if v < least.0 {
                least = (v, hit);
            }
        }
    }
    // In range only in a window narrower than a step (near the Euler gimbal lock): a
    // ternary search on the violation around the least-violating step.
    let (mut lo, mut hi) = (least.1 - SWIVEL_STEP, least.1 + SWIVEL_STEP);
    for _ in 0..SWIVEL_REFINEMENTS {
        let (a, b) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if violation(&lim.range, at(a).shoulder) < violation(&lim.range, at(b).shoulder) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let closest = at(0.5 * (lo + hi));
    let (shoulder, _) = clamp(lim, closest.shoulder);
    (
        Closure {
            shoulder,
            ..closest
        },
        true,
    )
}

/// Splits the wrist's wanted local rotation (`wanted`, relative to the untwisted elbow
/// frame) into an elbow twist within limits and a wrist rotation clamped to its limits;
/// `true` if either limit bound.
pub(super) fn wrist_split(chain: &ArmChain, wanted: Quat) -> (Quat, Quat, bool) {
    let (twist, twist_limited) = elbow_twist(chain, wanted);
    let (wrist, wrist_limited) =
        clamp(&chain.limits[WRIST], (twist.inverse() * wanted).normalize());
    (twist, wrist, twist_limited || wrist_limited)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use glam::EulerRot;
    use std::f32::consts::PI;

    /// Angle ranges to test on: narrow, wide, whole-circle, past ±π, empty, touching ±π.
    pub(crate) fn ranges() -> [(f32, f32); 8] {
        [
            (-0.3, 0.8),
            (-2.5, 1.9),
            (-PI, PI),
            (-4.0, 4.0),
            (0.5, -0.5),
            (-PI, -1.0),
            (2.0, PI),
            (-1.0, 1.0),
        ]
    }

    /// Limits whose three ranges are drawn from `ranges` (Y within ±1.5: past the gimbal
    /// lock its angle test means nothing).
    pub(crate) fn random_limits(
        next: &mut impl FnMut() -> f32,
        ranges: &[(f32, f32)],
    ) -> JointLimits {
        let mut pick = || ranges[((next() + 1.0) * 4.0) as usize % ranges.len()];
        let (x, y, z) = (pick(), pick(), pick());
        JointLimits {
            min: Vec3::new(x.0, y.0.clamp(-1.5, 1.5), z.0),
            max: Vec3::new(x.1, y.1.clamp(-1.5, 1.5), z.1),
        }
    }

    /// The arc test agrees with the angle test of `JointLimits::contains` for every
    /// rotation whose Euler angles are not within rounding of a bound.
    #[test]
    fn arc_test_decides_as_the_euler_angle_test() {
        let mut next = crate::lanes::signed_noise(0x1234_5678_u32);
        let (mut checked, mut inside) = (0, 0);
        for _ in 0..30_000 {
            let l = random_limits(&mut next, &ranges());
            let r = Quat::from_xyzw(next(), next(), next(), next()).normalize();
            let (x, y, z) = r.to_euler(EulerRot::XYZ);
            let e = Vec3::new(x, y, z);
            let near = |b: Vec3| (e - b).abs().min_element() < 1e-3;
            if near(l.min) || near(l.max) || (e.abs() - PI).abs().min_element() < 1e-4 {
                continue;
            }
            let want = l.contains(r, LIMIT_SLACK);
            assert_eq!(Limits::new(l).contains(r), want, "{l:?} {e}");
            checked += 1;
            inside += usize::from(want);
        }
        assert!(checked > 25_000 && inside > 1500, "{checked} {inside}");
    }
}
