//! Stages 2 and 3 of the arm solve for [`LANES`] arms at once: the clavicle rebuild with
//! limits, the elbow twist, and the closure on the swivel circle with the outward swivel
//! search, each the lane form of its scalar reference in `joint_limits.rs`, `swivel.rs` and
//! `chain.rs` (same formulas, same order of candidates; the limit test decides on the
//! directions whose angles the Euler angles are, see `limit_lanes.rs`).
//!
//! Early exits become masks: every lane runs the same instructions, a lane whose answer is
//! known keeps it through `select`, and a loop stops early only once every lane is done (so
//! a pack pays for its slowest arm, never per-lane branches).

use glam::{Quat, Vec3};

use super::chain::{ArmChain, AC, ELBOW, SC, SHOULDER, WRIST};
use super::joint_limits::{SWIVEL_BISECTIONS, SWIVEL_REFINEMENTS, SWIVEL_STEP, SWIVEL_STEPS};
use super::limit_lanes::LimitLanes;
use super::swivel::home;
use crate::lanes::LANES;
use crate::lanes::{FLanes, MaskLanes, Q4, V3};

/// The [`ArmChain`] constants of each lane's arm (lanes may mix sides).
#[derive(Debug, Clone, Copy)]
pub(super) struct ChainLanes {
    pub offsets: [V3; 5],
    pub limits: [LimitLanes; 5],
    pub rest: [V3; 3],
    /// Unit rest directions of the two clavicle bones and the half turns glam's
    /// `from_rotation_arc` uses when a bone points exactly backwards.
    pub rest_dir: [V3; 2],
    pub half_turn: [Q4; 2],
    pub bone_len: [FLanes; 2],
    pub flexion: [FLanes; 2],
    pub hinge_sign: FLanes,
    pub side_sign: FLanes,
    /// The swivel transport's home directions (`swivel::home`).
    pub home: V3,
    pub home_elbow: V3,
}

impl ChainLanes {
    /// The constants of `chains[lane]` in each lane.
    pub(super) fn new(chains: [&ArmChain; LANES]) -> ChainLanes {
        let f = |get: &dyn Fn(&ArmChain) -> f32| FLanes(std::array::from_fn(|i| get(chains[i])));
        let v = |get: &dyn Fn(&ArmChain) -> Vec3| V3 {
            x: f(&|c| get(c).x),
            y: f(&|c| get(c).y),
            z: f(&|c| get(c).z),
        };
        let half_turn = |k: usize| {
            let mut q = Q4::IDENTITY;
            for (i, c) in chains.iter().enumerate() {
                let axis = c.offsets[k].normalize().any_orthonormal_vector();
                q.set(i, Quat::from_axis_angle(axis, std::f32::consts::PI));
            }
            q
        };
        let limits = |k: usize| LimitLanes::gather(chains.map(|c| &c.limits[k]));
        ChainLanes {
            offsets: std::array::from_fn(|k| v(&|c| c.offsets[k])),
            limits: std::array::from_fn(limits),
            rest: std::array::from_fn(|k| v(&|c| c.rest[k])),
            rest_dir: [AC, SHOULDER].map(|k| v(&|c| c.offsets[k].normalize())),
            half_turn: [AC, SHOULDER].map(half_turn),
            bone_len: [AC, SHOULDER].map(|k| f(&|c| c.offsets[k].length())),
            flexion: [0, 1].map(|k| f(&|c| c.flexion[k])),
            hinge_sign: f(&|c| c.hinge_sign),
            side_sign: f(&|c| c.side.sign()),
            home: v(&|c| home(c.side).0),
            home_elbow: v(&|c| home(c.side).1),
        }
    }

    /// `joint_limits::clavicle`: sternoclavicular and acromioclavicular rotations toward the
    /// particles, clamped; the mask says where a limit bound.
    #[inline(always)]
    pub(super) fn clavicle(&self, particles: &[V3; 2]) -> ([Q4; 2], MaskLanes) {
        let sc_pos = self.rest[SC];
        let to_ac = (particles[0] - sc_pos).normalize_or(self.rest_dir[0]);
        let arc = Q4::from_rotation_arc(self.rest_dir[0], to_ac, self.half_turn[0]);
        let (q_sc, l0) = self.limits[SC].clamp(arc);
        let ac_pos = sc_pos + q_sc.rotate(self.offsets[AC]);
        let to_sh = q_sc
            .conjugate()
            .rotate(particles[1] - ac_pos)
            .normalize_or(self.rest_dir[1]);
        let arc = Q4::from_rotation_arc(self.rest_dir[1], to_sh, self.half_turn[1]);
        let (q_ac, l1) = self.limits[AC].clamp(arc);
        ([q_sc, q_ac], l0 | l1)
    }

    /// `joint_limits::elbow_twist`: the twist about local Y of `q`, clamped.
    #[inline(always)]
    fn elbow_twist(&self, q: Q4) -> (Q4, MaskLanes) {
        let flip = q.w.lt(0.0);
        let (y, w) = (flip.select(-q.y, q.y), flip.select(-q.w, q.w));
        let angle = 2.0 * crate::lanes::atan2(y, w);
        let lim = &self.limits[ELBOW];
        let clamped = angle.clamp(lim.min.y, lim.max.y);
        (
            Q4::from_rotation_y(clamped),
            !clamped.ge(angle) | !clamped.le(angle),
        )
    }

    /// `swivel::reference` for unit arm directions `n`.
    #[inline(always)]
    fn reference(&self, n: V3) -> V3 {
        let (home, he) = (self.home, self.home_elbow);
        let k = home.cross(n);
        let c = home.dot(n);
        let turned = he.scale(c) + k.cross(he) + k.scale(k.dot(he) / (1.0 + c));
        let w = (1.0 + c).gt(1e-6).select3(turned, he);
        let w = w - n.scale(w.dot(n));
        let rcp = 1.0 / w.length();
        (rcp.is_finite() & rcp.gt(0.0)).select3(w.scale(rcp), n.any_orthonormal())
    }

    /// Stage 3 from relaxed particles (`ArmChain::finish` without a wrist orientation):
    /// the chain rotations and where a limit bound.
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub(super) fn finish(
        &self,
        warm: &[Q4; 5],
        t: V3,
        particles: &[V3; 2],
        phi: FLanes,
    ) -> ([Q4; 5], MaskLanes) {
        let ([q_sc, q_ac], clavicle_limited) = self.clavicle(particles);
        let parent = q_sc.mul_quat(q_ac);
        let shoulder =
            self.rest[SC] + q_sc.rotate(self.offsets[AC]) + parent.rotate(self.offsets[SHOULDER]);
        let to = t - shoulder;
        let d = to.length();
        let hang = parent
            .rotate(self.offsets[ELBOW] + self.offsets[WRIST])
            .normalize_or(V3::splat(Vec3::NEG_Y));
        let n = d.gt(1e-6).select3(to.scale(1.0 / d), hang);
        let (twist, twist_limited) = self.elbow_twist(warm[ELBOW]);
        let two = TwoBoneLanes {
            upper: self.offsets[ELBOW],
            fore: twist.rotate(self.offsets[WRIST]),
            flexion: self.flexion,
        };
        let (q_sh, flexion, shoulder_limited) = self.close_within_limits(&two, parent, n, d, phi);
        let rotations = [
            q_sc,
            q_ac,
            q_sh,
            Q4::from_rotation_x(-flexion).mul_quat(twist),
            warm[WRIST],
        ];
        (
            rotations,
            clavicle_limited | twist_limited | shoulder_limited,
        )
    }

    /// `joint_limits::close_within_limits`: the shoulder rotation and elbow flexion closing the
    /// arm toward `n` at `d`, the swivel as near `phi` as the shoulder's limits allow.
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn close_within_limits(
        &self,
        two: &TwoBoneLanes,
        parent: Q4,
        n: V3,
        d: FLanes,
        phi: FLanes,
    ) -> (Q4, FLanes, MaskLanes) {
        let close = Closer::new(self, two, parent, n, d);
        let lim = &self.limits[SHOULDER];
        let preferred = close.at(phi);
        let inside = lim.contains(preferred);
        if inside.all() {
            return (preferred, close.flexion, MaskLanes::NONE);
        }
        // Outward scan, alternating sides, outward first; `done` lanes keep their answer.
        let sides = [self.side_sign, -self.side_sign];
        let mut done = inside;
        let (mut bad, mut good, mut best) = (phi, phi, preferred);
        'scan: for k in 1..=SWIVEL_STEPS {
            for dir in sides {
                let hit = phi + dir * (k as f32 * SWIVEL_STEP);
                let found = close.at(hit);
                let first = lim.contains(found) & !done;
                bad = first.select(hit - dir * SWIVEL_STEP, bad);
                good = first.select(hit, good);
                best = first.select4(found, best);
                done = done | first;
                if done.all() {
                    break 'scan;
                }
            }
        }
        let found = done & !inside;
        if found.any() {
            for _ in 0..SWIVEL_BISECTIONS {
                let mid = (bad + good) * 0.5;
                let c = close.at(mid);
                let ok = lim.contains(c) & found;
                good = ok.select(mid, good);
                best = ok.select4(c, best);
                bad = (found & !ok).select(mid, bad);
            }
        }
        let shoulder = if done.all() {
            best
        } else {
            done.select4(best, least_violating(lim, &close, phi, &sides, done))
        };
        (inside.select4(preferred, shoulder), close.flexion, !inside)
    }
}

/// For lanes not `done` (no swivel step in range: the scan tried every one), the
/// least-violating step, refined by a ternary search on the violation, and clamped. Rare
/// (near the Euler gimbal lock), so kept out of line and out of the common path's code.
#[cold]
#[inline(never)]
fn least_violating(
    lim: &LimitLanes,
    close: &Closer,
    phi: FLanes,
    sides: &[FLanes; 2],
    done: MaskLanes,
) -> Q4 {
    let viol = |phi: FLanes| lim.violation(close.at(phi));
    let mut least = (viol(phi), phi);
    for k in 1..=SWIVEL_STEPS {
        for &dir in sides {
            let hit = phi + dir * (k as f32 * SWIVEL_STEP);
            let v = viol(hit);
            let lower = !done & v.lt(least.0);
            least = (lower.select(v, least.0), lower.select(hit, least.1));
        }
    }
    let (mut lo, mut hi) = (least.1 - SWIVEL_STEP, least.1 + SWIVEL_STEP);
    for _ in 0..SWIVEL_REFINEMENTS {
        let third = (hi - lo) * (1.0 / 3.0);
        let (a, b) = (lo + third, hi - third);
        let left = viol(a).lt(viol(b));
        hi = left.select(b, hi);
        lo = left.select(lo, a);
    }
    lim.clamp(close.at((lo + hi) * 0.5)).0
}

/// `chain::TwoBone` per lane.
struct TwoBoneLanes {
    upper: V3,
    fore: V3,
    flexion: [FLanes; 2],
}

impl TwoBoneLanes {
    #[inline(always)]
    fn wrist(&self, theta: FLanes) -> V3 {
        self.upper + Q4::from_rotation_x(-theta).rotate(self.fore)
    }

    /// `TwoBone::flexion_for`.
    #[inline(always)]
    fn flexion_for(&self, d: FLanes) -> FLanes {
        let (u, f) = (self.upper, self.fore);
        let k = u.length_squared() + f.length_squared() + 2.0 * u.x * f.x;
        let a = 2.0 * (u.y * f.y + u.z * f.z);
        let b = 2.0 * (u.y * f.z - u.z * f.y);
        let longest = crate::lanes::atan2(b, a);
        let straightest = longest.clamp(self.flexion[0], self.flexion[1]);
        let r = (a * a + b * b).sqrt().max(1e-12);
        let c = ((d * d - k) / r).clamp(-1.0, 1.0);
        (longest + crate::lanes::acos(c)).clamp(straightest, self.flexion[1])
    }
}

/// `swivel::close` with what does not depend on the swivel angle computed once.
struct Closer {
    flexion: FLanes,
    /// Shoulder-frame basis of the arm: wrist direction, hinge, and their cross product.
    local: [V3; 3],
    n: V3,
    reference: V3,
    n_cross_reference: V3,
    hinge_sign: FLanes,
    parent_inv: Q4,
}

impl Closer {
    #[inline(always)]
    fn new(chain: &ChainLanes, two: &TwoBoneLanes, parent: Q4, n: V3, d: FLanes) -> Closer {
        let flexion = two.flexion_for(d);
        let ws = two.wrist(flexion);
        let ws = ws.scale(1.0 / ws.length());
        let x = V3::splat(Vec3::X);
        let hinge = x - ws.scale(ws.x);
        let hinge = hinge.scale(1.0 / hinge.length());
        let reference = chain.reference(n);
        Closer {
            flexion,
            local: [ws, hinge, ws.cross(hinge)],
            n,
            reference,
            n_cross_reference: n.cross(reference),
            hinge_sign: chain.hinge_sign,
            parent_inv: parent.conjugate(),
        }
    }

    /// The shoulder rotation (in its parent's frame) with the elbow at swivel `phi`.
    #[inline(always)]
    fn at(&self, phi: FLanes) -> Q4 {
        let (s, c) = crate::lanes::sin_cos(phi);
        let w = self.reference.scale(c) + self.n_cross_reference.scale(s);
        let n = self.n;
        let h = n.cross(w).scale(self.hinge_sign);
        let b = n.cross(h);
        let [l0, l1, l2] = self.local;
        // world · localᵀ, column by column.
        let rot = Q4::from_cols(
            n.scale(l0.x) + h.scale(l1.x) + b.scale(l2.x),
            n.scale(l0.y) + h.scale(l1.y) + b.scale(l2.y),
            n.scale(l0.z) + h.scale(l1.z) + b.scale(l2.z),
        );
        self.parent_inv.mul_quat(rot.normalize()).normalize()
    }
}
