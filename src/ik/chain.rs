//! The arm chain of one side, precomputed once per skeleton: joint ids, rest offsets,
//! limits, particle masses and the reach of the shoulder/elbow pair.
//!
//! Every solve works in the *base frame*: the world frame of the sternoclavicular joint's
//! parent (vt1 in H-ANIM), so that rest places and the swivel reference follow the torso.

use glam::{Quat, Vec3};

use super::joint_limits::Limits;
use crate::body::fk::joint_world;
use crate::body::Pose;
use crate::body::{JointId, Side, Skeleton};

/// Indices into the chain arrays (`ArmChain::joints` order).
pub(super) const SC: usize = 0;
pub(super) const AC: usize = 1;
pub(super) const SHOULDER: usize = 2;
pub(super) const ELBOW: usize = 3;
pub(super) const WRIST: usize = 4;

/// World transform of the chain's base (the sternoclavicular joint's parent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainBase {
    /// World rotation.
    pub rot: Quat,
    /// World position.
    pub pos: Vec3,
}

impl ChainBase {
    /// A world point in the base frame.
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        self.rot.inverse() * (p - self.pos)
    }

    /// A base-frame point in the world.
    pub fn to_world(&self, p: Vec3) -> Vec3 {
        self.pos + self.rot * p
    }

    /// Whether the transform is finite and its rotation not degenerate.
    pub fn is_finite(&self) -> bool {
        self.rot.is_finite() && self.pos.is_finite() && self.rot.length_squared() > 1e-12
    }
}

/// sternoclavicular → acromioclavicular → shoulder → elbow → wrist of one side.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmChain {
    pub(super) side: Side,
    pub(super) ids: [JointId; 5],
    pub(super) base_joint: JointId,
    /// Rest translation of each chain joint from its parent (index `SC` is from the base).
    pub(super) offsets: [Vec3; 5],
    /// The acromioclavicular and shoulder offsets' directions: where the clavicle's
    /// shortest arcs start ([`super::joint_limits::clavicle`]).
    pub(super) bone_dirs: [Vec3; 2],
    pub(super) limits: [Limits; 5],
    /// Particle masses of the acromioclavicular joint and the shoulder (skeleton data).
    pub(super) mass: [f32; 2],
    /// Rest places of the sternoclavicular, acromioclavicular and shoulder joints in the
    /// base frame (the holding springs' anchors).
    pub(super) rest: [Vec3; 3],
    /// Elbow flexion range (radians, flexion = −local X): `[least, most]`.
    pub(super) flexion: [f32; 2],
    /// Shoulder-to-wrist distance with the elbow as straight as its limits allow (no twist).
    pub(super) reach: f32,
    /// Shoulder-to-wrist distance with the elbow fully flexed (no twist).
    pub(super) nearest: f32,
    /// +1 or −1: orients the elbow hinge so that the elbow lies on the swivel direction.
    pub(super) hinge_sign: f32,
}

impl ArmChain {
    /// The chain of `side`, or `None` when a joint is missing or the chain is degenerate.
    pub fn new(skel: &Skeleton, side: Side) -> Option<ArmChain> {
        let names = [
            "sternoclavicular",
            "acromioclavicular",
            "shoulder",
            "elbow",
            "wrist",
        ];
        let mut ids = [0; 5];
        for (id, name) in ids.iter_mut().zip(names) {
            *id = skel.joint_on(side, name)?;
        }
        for k in 1..5 {
            if skel.parent(ids[k]) != Some(ids[k - 1]) {
                return None;
            }
        }
        let base_joint = skel.parent(ids[SC])?;
        let offsets = ids.map(|j| skel.offsets()[j]);
        if offsets[AC..].iter().any(|o| o.length() < 1e-4) {
            return None;
        }
        let limits = ids.map(|j| skel.limits()[j]);
        let flexion = [
            (-limits[ELBOW].max.x).max(0.0),
            (-limits[ELBOW].min.x).min(std::f32::consts::PI),
        ];
        if flexion[0] > flexion[1] {
            return None;
        }
        let sc = offsets[SC];
        let ac = sc + offsets[AC];
        let mut chain = ArmChain {
            side,
            ids,
            base_joint,
            offsets,
            bone_dirs: [offsets[AC].normalize(), offsets[SHOULDER].normalize()],
            limits: limits.map(Limits::new),
            mass: [skel.mass()[ids[AC]], skel.mass()[ids[SHOULDER]]],
            rest: [sc, ac, ac + offsets[SHOULDER]],
            flexion,
            reach: 0.0,
            nearest: 0.0,
            hinge_sign: 1.0,
        };
        let arm = chain.arm(Quat::IDENTITY);
        chain.reach = arm.distance(arm.straightest());
        chain.nearest = arm.distance(chain.flexion[1]);
        chain.hinge_sign = arm.hinge_sign();
        Some(chain)
    }

    /// The chain's joints, sternoclavicular first.
    pub fn joints(&self) -> [JointId; 5] {
        self.ids
    }

    /// The arm the chain is for.
    pub fn side(&self) -> Side {
        self.side
    }

    /// Shoulder-to-wrist reach with the elbow as straight as its limits allow (metres).
    pub fn reach(&self) -> f32 {
        self.reach
    }

    /// The joint whose world frame is the base frame (the sternoclavicular's parent).
    pub fn base_joint(&self) -> JointId {
        self.base_joint
    }

    /// The base frame of this chain in `pose`.
    pub fn base(&self, skel: &Skeleton, pose: &Pose) -> ChainBase {
        let (rot, pos) = joint_world(skel, &pose.local, pose.root, self.base_joint);
        ChainBase { rot, pos }
    }

    /// The chain's local rotations in `pose`, sternoclavicular first.
    pub fn rotations(&self, pose: &Pose) -> [Quat; 5] {
        self.ids.map(|j| pose.local[j])
    }

    /// Base-frame position of each chain joint from its local rotations.
    pub fn forward(&self, rotations: &[Quat; 5]) -> [Vec3; 5] {
        self.positions(rotations)
    }

    /// The positions of the first `N` chain joints, composing no rotation past them: the
    /// solve's warm start needs the girdle's two, its outcome only the wrist's.
    pub(super) fn positions<const N: usize>(&self, rotations: &[Quat; 5]) -> [Vec3; N] {
        let mut pos = [Vec3::ZERO; N];
        let (mut r, mut p) = (Quat::IDENTITY, Vec3::ZERO);
        for k in 0..N {
            p += r * self.offsets[k];
            pos[k] = p;
            if k + 1 < N {
                r *= rotations[k];
            }
        }
        pos
    }

    /// The shoulder/elbow pair with the elbow twisted by `twist` (about its local Y).
    pub(super) fn arm(&self, twist: Quat) -> TwoBone {
        TwoBone {
            upper: self.offsets[ELBOW],
            fore: twist * self.offsets[WRIST],
            flexion: self.flexion,
        }
    }
}

/// The shoulder → elbow → wrist pair in the shoulder's frame: the elbow is a hinge about
/// its local X axis (flexion = −X) carrying the (twisted) forearm offset.
#[derive(Debug, Clone, Copy)]
pub(super) struct TwoBone {
    pub upper: Vec3,
    pub fore: Vec3,
    pub flexion: [f32; 2],
}

impl TwoBone {
    /// Shoulder-to-wrist vector in the shoulder frame at elbow flexion `theta`.
    pub(super) fn wrist(&self, theta: f32) -> Vec3 {
        self.upper + Quat::from_rotation_x(-theta) * self.fore
    }

    /// `|wrist(θ)|² = k + a·cos θ + b·sin θ`: the coefficients `(k, a, b)`.
    fn distance_coefficients(&self) -> (f32, f32, f32) {
        let (u, f) = (self.upper, self.fore);
        (
            u.length_squared() + f.length_squared() + 2.0 * u.x * f.x,
            2.0 * (u.y * f.y + u.z * f.z),
            2.0 * (u.y * f.z - u.z * f.y),
        )
    }

    /// The flexion at which the arm is longest (unclamped).
    fn longest(&self) -> f32 {
        let (_, a, b) = self.distance_coefficients();
        b.atan2(a)
    }

    /// The flexion within limits that gives the longest arm.
    pub(super) fn straightest(&self) -> f32 {
        self.longest().clamp(self.flexion[0], self.flexion[1])
    }

    /// Flexion within limits whose shoulder-to-wrist distance is nearest `d`, on the branch
    /// that flexes more as `d` shrinks (the only one for a human elbow).
    pub(super) fn flexion_for(&self, d: f32) -> f32 {
        let (k, a, b) = self.distance_coefficients();
        let r = a.hypot(b).max(1e-12);
        let c = ((d * d - k) / r).clamp(-1.0, 1.0);
        // `longest` and `straightest`, from the coefficients found once.
        let longest = b.atan2(a);
        let straightest = longest.clamp(self.flexion[0], self.flexion[1]);
        (longest + c.acos()).clamp(straightest, self.flexion[1])
    }

    pub(super) fn distance(&self, theta: f32) -> f32 {
        self.wrist(theta).length()
    }

    /// +1 when the elbow lies on the side of `wrist × X` for a mid-range flexion, else −1.
    fn hinge_sign(&self) -> f32 {
        let theta = 0.5 * (self.straightest() + self.flexion[1]);
        let w = self.wrist(theta).normalize_or(Vec3::NEG_Y);
        if self.upper.dot(w.cross(Vec3::X)) <= 0.0 {
            1.0
        } else {
            -1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_chain_geometry() {
        let skel = Skeleton::default_body();
        let chain = ArmChain::new(&skel, Side::Left).unwrap();
        let arm = skel.arm_length(Side::Left).unwrap();
        assert!((chain.reach() - arm).abs() < 1e-5, "{}", chain.reach());
        assert_eq!(chain.hinge_sign, 1.0);
        let two = chain.arm(Quat::IDENTITY);
        for d in [0.2, 0.3, 0.45, 0.5] {
            let theta = two.flexion_for(d);
            assert!((two.distance(theta) - d).abs() < 1e-5, "{d}");
        }
        // The chain FK agrees with the skeleton's rest positions relative to the base.
        let rest = skel.rest_positions();
        let pos = chain.forward(&[Quat::IDENTITY; 5]);
        for (k, &j) in chain.joints().iter().enumerate() {
            let want = rest[j] - rest[chain.base_joint];
            assert!(pos[k].distance(want) < 1e-5);
        }
    }

    /// The flexion for a distance, with the arm's longest flexion found once, is the
    /// one the two-step formula (`longest`, then `straightest`) gives, to the bit.
    #[test]
    fn flexion_for_is_the_two_step_formula() {
        let skel = Skeleton::default_body();
        for side in Side::BOTH {
            let chain = ArmChain::new(&skel, side).unwrap();
            for twist in [-1.2, -0.3, 0.0, 0.7, 1.5] {
                let two = chain.arm(Quat::from_rotation_y(twist));
                for i in 0..=200 {
                    let d = i as f32 * 0.004;
                    let (k, a, b) = two.distance_coefficients();
                    let c = ((d * d - k) / a.hypot(b).max(1e-12)).clamp(-1.0, 1.0);
                    let want = (two.longest() + c.acos()).clamp(two.straightest(), two.flexion[1]);
                    assert_eq!(two.flexion_for(d).to_bits(), want.to_bits(), "{d} {twist}");
                }
            }
        }
    }

    #[test]
    fn euler_xyz_is_intrinsic_x_then_y_then_z() {
        // The limits are XYZ Euler angles; the solver relies on this convention.
        let (a, b, c) = (0.3, -0.5, 0.7);
        let q = Quat::from_euler(glam::EulerRot::XYZ, a, b, c);
        let p = Quat::from_rotation_x(a) * Quat::from_rotation_y(b) * Quat::from_rotation_z(c);
        assert!(q.dot(p).abs() > 1.0 - 1e-6);
    }
}
