//! Legs: posture `LEGS_*` lexemes on a standing body. Each hip abducts by its spread and
//! its ankle turns back by as much as its limits allow, so the feet stay flat; the pelvis
//! does not move (the feet rise by the leg's length × (1 − cos spread), under 4 mm at the
//! lexicon's 5°).

use glam::{Quat, Vec3};

use crate::body::{JointId, Pose, Side, Skeleton};

/// The joints a legs pose turns, found once per skeleton.
#[derive(Debug, Clone)]
pub(crate) struct Legs {
    /// Per side (left, right): hip and ankle.
    joints: [(Option<JointId>, Option<JointId>); 2],
}

impl Legs {
    /// The legs of `skel` (joints it lacks are skipped).
    pub(crate) fn new(skel: &Skeleton) -> Legs {
        Legs {
            joints: Side::BOTH.map(|s| (skel.joint_on(s, "hip"), skel.joint_on(s, "ankle"))),
        }
    }

    /// The joints this sets.
    pub(crate) fn joints(&self) -> impl Iterator<Item = JointId> + '_ {
        self.joints
            .iter()
            .flat_map(|&(h, a)| h.into_iter().chain(a))
    }

    /// Spreads the (left, right) legs by `spread.x`, `spread.y` radians (0: together at
    /// rest), within the joints' limits.
    pub(crate) fn set(&self, skel: &Skeleton, pose: &mut Pose, spread: Vec3) {
        for (side, (hip, ankle)) in Side::BOTH.into_iter().zip(self.joints) {
            let a = if side == Side::Left {
                spread.x
            } else {
                spread.y
            };
            // Abduction turns the foot outward: about +Z on the left, −Z on the right.
            let out = Quat::from_rotation_z(side.sign() * a);
            if let Some(h) = hip {
                pose.local[h] = skel.limits()[h].clamp(out);
            }
            if let Some(k) = ankle {
                pose.local[k] = skel.limits()[k].clamp(out.inverse());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_legs_move_the_feet_apart_and_keep_them_level() {
        let skel = Skeleton::default_body();
        let legs = Legs::new(&skel);
        let mut pose = Pose::rest(&skel);
        let rest = pose.world_positions(&skel);
        legs.set(&skel, &mut pose, Vec3::new(0.09, 0.09, 0.0));
        let w = pose.world_positions(&skel);
        for side in Side::BOTH {
            let ankle = skel.joint_on(side, "ankle").unwrap();
            let toe = skel.joint_on(side, "metatarsal").unwrap();
            // Outward by about sin(5°) of the leg, on its own side.
            let moved = side.sign() * (w[ankle].x - rest[ankle].x);
            assert!((0.06..0.1).contains(&moved), "{side:?} {moved}");
            // The foot keeps its level: toe and ankle heights change alike.
            let dy = (w[toe].y - w[ankle].y) - (rest[toe].y - rest[ankle].y);
            assert!(dy.abs() < 0.004, "{side:?} {dy}");
        }
    }
}
