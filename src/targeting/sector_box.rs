//! The sector box follows the torso (paper §3.5, Gesture Volume, second level): planned
//! wrist positions live in the gesture space of the rest pose; at posture time they are
//! carried by the torso, rotated by the rotation vl5 has after forward kinematics and
//! scaled by `s = |P'vt1 − P'vl5| / |Pvt1 − Pvl5|`, about vl5.

use glam::{Quat, Vec3};

use crate::body::fk::{joint_world, joint_world_from};
use crate::body::Pose;
use crate::body::{JointId, Skeleton};

/// The torso joints that carry the sector box, found once per skeleton.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectorBox {
    vl5: JointId,
    vt1: JointId,
    rest_vl5: Vec3,
    rest_length: f32,
}

impl SectorBox {
    /// `None` when the skeleton lacks vl5 or vt1 (targets then stay where planned).
    pub fn new(skel: &Skeleton) -> Option<SectorBox> {
        let (vl5, vt1) = (skel.joint("vl5")?, skel.joint("vt1")?);
        let rest = skel.rest_positions();
        let rest_length = (rest[vt1] - rest[vl5]).length();
        (rest_length > 1e-6).then_some(SectorBox {
            vl5,
            vt1,
            rest_vl5: rest[vl5],
            rest_length,
        })
    }

    /// The joints whose world transforms carry the box: vl5 (rotation and pivot) and vt1
    /// (scale).
    pub fn joints(&self) -> (JointId, JointId) {
        (self.vl5, self.vt1)
    }

    /// vl5 in the rest pose, and its distance to vt1 there.
    pub fn rest(&self) -> (Vec3, f32) {
        (self.rest_vl5, self.rest_length)
    }

    /// The rotation, scale and pivot (vl5's world position) the torso of `pose` applies
    /// to the box.
    pub fn factors(&self, skel: &Skeleton, pose: &Pose) -> (Quat, f32, Vec3) {
        let (rot, vl5) = joint_world(skel, &pose.local, pose.root, self.vl5);
        self.factors_by(|j| {
            if j == self.vl5 {
                (rot, vl5)
            } else {
                joint_world_from(skel, pose, (self.vl5, rot, vl5), j)
            }
        })
    }

    /// [`SectorBox::factors`] from the world frames (rotation, position) of the pose's
    /// joints, as `world` gives them.
    pub(crate) fn factors_by(
        &self,
        mut world: impl FnMut(JointId) -> (Quat, Vec3),
    ) -> (Quat, f32, Vec3) {
        let (rot, vl5) = world(self.vl5);
        let (_, vt1) = world(self.vt1);
        (rot, (vt1 - vl5).length() / self.rest_length, vl5)
    }

    /// A planned (rest-box) world point carried by the torso of `pose`.
    pub fn carry(&self, skel: &Skeleton, pose: &Pose, p: Vec3) -> Vec3 {
        self.carry_by(self.factors(skel, pose), p)
    }

    /// [`SectorBox::carry`] by [`SectorBox::factors`] already found (points carried by
    /// one torso share them).
    pub fn carry_by(&self, (rot, scale, vl5): (Quat, f32, Vec3), p: Vec3) -> Vec3 {
        vl5 + rot * ((p - self.rest_vl5) * scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_turns_with_vl5_and_stays_put_at_rest() {
        let skel = Skeleton::default_body();
        let sb = SectorBox::new(&skel).unwrap();
        let mut pose = Pose::rest(&skel);
        let p = Vec3::new(0.2, 1.2, 0.4);
        assert!((sb.carry(&skel, &pose, p) - p).length() < 1e-5);
        let vl5 = skel.joint("vl5").unwrap();
        pose.local[vl5] = Quat::from_rotation_y(0.3);
        let q = sb.carry(&skel, &pose, p);
        // Same distance from vl5, turned by 0.3 rad about the vertical.
        let (a, b) = (p - sb.rest_vl5, q - sb.rest_vl5);
        assert!((a.length() - b.length()).abs() < 1e-5);
        let angle = Vec3::new(a.x, 0.0, a.z).angle_between(Vec3::new(b.x, 0.0, b.z));
        assert!((angle - 0.3).abs() < 1e-4, "{angle}");
        assert!((sb.factors(&skel, &pose).1 - 1.0).abs() < 1e-5);
    }
}
