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

use glam::{EulerRot, Quat, Vec3};

use super::chain::{ArmChain, TwoBone, AC, ELBOW, SC, SHOULDER, WRIST};
use super::swivel::{close, elbow_direction, Closure};
use crate::skeleton::JointLimits;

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

/// `q` clamped into `limits`, and whether it had to be.
pub(super) fn clamp(limits: &JointLimits, q: Quat) -> (Quat, bool) {
    if limits.contains(q, LIMIT_SLACK) {
        (q, false)
    } else {
        (limits.clamp(q).normalize(), true)
    }
}

/// Clavicle rotations (sternoclavicular, acromioclavicular) that put the acromioclavicular
/// joint and the shoulder as near the particles as the limits allow; `true` if clamped.
pub(super) fn clavicle(chain: &ArmChain, particles: &[Vec3; 2]) -> ([Quat; 2], bool) {
    let sc_pos = chain.rest[SC];
    let rest_ac = chain.offsets[AC].normalize();
    let to_ac = (particles[0] - sc_pos).normalize_or(rest_ac);
    let (q_sc, l0) = clamp(&chain.limits[SC], Quat::from_rotation_arc(rest_ac, to_ac));
    let ac_pos = sc_pos + q_sc * chain.offsets[AC];
    let rest_sh = chain.offsets[SHOULDER].normalize();
    let to_sh = (q_sc.inverse() * (particles[1] - ac_pos)).normalize_or(rest_sh);
    let (q_ac, l1) = clamp(&chain.limits[AC], Quat::from_rotation_arc(rest_sh, to_sh));
    ([q_sc, q_ac], l0 || l1)
}

/// The elbow's twist about its local Y axis (the forearm) in `q`, clamped to its limits,
/// and whether it had to be.
pub(super) fn elbow_twist(chain: &ArmChain, q: Quat) -> (Quat, bool) {
    let lim = &chain.limits[ELBOW];
    // The twist of a swing·twist split about Y: the angle of (w, y), folded into (−π, π].
    let q = if q.w < 0.0 { -q } else { q };
    let angle = 2.0 * q.y.atan2(q.w);
    let clamped = angle.clamp(lim.min.y, lim.max.y);
    (Quat::from_rotation_y(clamped), clamped != angle)
}

/// How far `q` lies outside `limits`: the summed excess of its XYZ Euler angles (radians).
fn violation(limits: &JointLimits, q: Quat) -> f32 {
    let (x, y, z) = q.to_euler(EulerRot::XYZ);
    let e = Vec3::new(x, y, z);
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
    if lim.contains(preferred.shoulder, LIMIT_SLACK) {
        return (preferred, false);
    }
    let mut least = (violation(lim, preferred.shoulder), phi);
    for k in 1..=SWIVEL_STEPS {
        for dir in [side.sign(), -side.sign()] {
            let hit = phi + dir * k as f32 * SWIVEL_STEP;
            let found = at(hit);
            if lim.contains(found.shoulder, LIMIT_SLACK) {
                let (mut bad, mut good, mut best) = (hit - dir * SWIVEL_STEP, hit, found);
                for _ in 0..SWIVEL_BISECTIONS {
                    let mid = 0.5 * (bad + good);
                    let c = at(mid);
                    if lim.contains(c.shoulder, LIMIT_SLACK) {
                        (good, best) = (mid, c);
                    } else {
                        bad = mid;
                    }
                }
                return (best, true);
            }
            let v = violation(lim, found.shoulder);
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
        if violation(lim, at(a).shoulder) < violation(lim, at(b).shoulder) {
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
