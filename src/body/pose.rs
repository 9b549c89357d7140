//! A full-body posture: what every stage after targeting produces and the engine plays.

use glam::{Quat, Vec3};

use super::{fk, Skeleton};

/// A full-body posture: one local rotation per joint plus the root's translation.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Local rotation of each joint relative to its parent (identity = rest).
    pub local: Vec<Quat>,
    /// World position of the root joint.
    pub root: Vec3,
}

impl Pose {
    /// The rest pose of `skel`: identity rotations, the root where the skeleton puts it.
    pub fn rest(skel: &Skeleton) -> Pose {
        Pose {
            local: vec![Quat::IDENTITY; skel.len()],
            root: skel.offsets()[0],
        }
    }

    /// World positions by forward kinematics.
    pub fn world_positions(&self, skel: &Skeleton) -> Vec<Vec3> {
        let mut rot = vec![Quat::IDENTITY; skel.len()];
        let mut pos = vec![Vec3::ZERO; skel.len()];
        fk::local_to_world(skel, &self.local, self.root, &mut rot, &mut pos);
        pos
    }
}
