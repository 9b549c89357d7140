//! World frames of one pose's joints, each found once: a key posture asks for the same
//! spine frames several times (the sector box, the lean's shoulders, both arms' bases),
//! and each walk from the root is some thirty levels to an arm.

use glam::{Quat, Vec3};

use crate::body::{JointId, Pose, Skeleton};

/// World rotation and position of the joints of one pose, each found on first request by
/// walking up to the nearest joint found before, with [`crate::body::fk::joint_world`]'s
/// arithmetic: the same frames to the bit. Cleared whenever the pose changes above the
/// joints asked for next.
#[derive(Debug, Clone)]
pub(crate) struct WorldFrames {
    known: Vec<Option<(Quat, Vec3)>>,
}

impl WorldFrames {
    /// Frames for a skeleton of `joints` joints, none known.
    pub(crate) fn new(joints: usize) -> WorldFrames {
        WorldFrames {
            known: vec![None; joints],
        }
    }

    /// Forgets every frame (the pose changed).
    pub(crate) fn clear(&mut self) {
        self.known.fill(None);
    }

    /// The world rotation and position of joint `j` in `pose` (the pose these frames
    /// were found in since they were last cleared).
    pub(crate) fn get(&mut self, skel: &Skeleton, pose: &Pose, j: JointId) -> (Quat, Vec3) {
        if let Some(f) = self.known[j] {
            return f;
        }
        let f = match skel.parent(j) {
            None => (pose.local[0], pose.root),
            Some(p) => {
                let (r, t) = self.get(skel, pose, p);
                (r * pose.local[j], t + r * skel.offsets()[j])
            }
        };
        self.known[j] = Some(f);
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::fk::joint_world;

    #[test]
    fn frames_are_joint_world_to_the_bit_and_clear_forgets_them() {
        let skel = Skeleton::default_body();
        let mut pose = Pose::rest(&skel);
        for (j, q) in pose.local.iter_mut().enumerate() {
            *q = Quat::from_euler(glam::EulerRot::XYZ, 0.01 * j as f32, -0.02, 0.015);
        }
        pose.root = Vec3::new(0.1, 0.9, -0.2);
        let bits = |(r, t): (Quat, Vec3)| {
            (
                r.to_array().map(f32::to_bits),
                t.to_array().map(f32::to_bits),
            )
        };
        let mut frames = WorldFrames::new(skel.len());
        // In an order that reuses frames found for other joints.
        let names = [
            "l_wrist",
            "vt1",
            "r_shoulder",
            "l_index3",
            "skullbase",
            "vl5",
        ];
        for n in names {
            let j = skel.joint(n).unwrap();
            let want = joint_world(&skel, &pose.local, pose.root, j);
            assert_eq!(bits(frames.get(&skel, &pose, j)), bits(want), "{n}");
        }
        let vt1 = skel.joint("vt1").unwrap();
        pose.local[skel.joint("vl5").unwrap()] = Quat::from_rotation_y(0.4);
        frames.clear();
        let want = joint_world(&skel, &pose.local, pose.root, vt1);
        assert_eq!(bits(frames.get(&skel, &pose, vt1)), bits(want));
    }
}
