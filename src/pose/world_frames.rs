//! World frames of one pose's joints, each found once: a key posture asks for the same
//! spine frames several times (the sector box, the lean's shoulders, both arms' bases),
//! and each walk from the root is some thirty levels to an arm.

use glam::{Quat, Vec3};

use crate::body::{JointId, Pose, Skeleton};

/// World rotation and position of the joints of one pose, each found on first request by
/// walking up to the nearest joint found before and composing back down, with
/// [`crate::body::fk::joint_world`]'s arithmetic: the same frames to the bit. Cleared
/// whenever the pose changes above the joints asked for next (in constant time: a frame
/// counts as known only if stamped since the last clear).
#[derive(Debug, Clone)]
pub(crate) struct WorldFrames {
    frames: Vec<(Quat, Vec3)>,
    /// Per joint, the clear its frame was found after (`now`: known).
    stamps: Vec<u32>,
    now: u32,
    /// Scratch: the joints below the nearest known one, from the asked joint up.
    walk: Vec<JointId>,
}

impl WorldFrames {
    /// Frames for a skeleton of `joints` joints, none known.
    pub(crate) fn new(joints: usize) -> WorldFrames {
        WorldFrames {
            frames: vec![(Quat::IDENTITY, Vec3::ZERO); joints],
            stamps: vec![0; joints],
            now: 1,
            walk: Vec::with_capacity(joints),
        }
    }

    /// Forgets every frame (the pose changed).
    pub(crate) fn clear(&mut self) {
        if self.now == u32::MAX {
            self.stamps.fill(0);
            self.now = 0;
        }
        self.now += 1;
    }

    /// The world rotation and position of joint `j` in `pose` (the pose these frames
    /// were found in since they were last cleared).
    pub(crate) fn get(&mut self, skel: &Skeleton, pose: &Pose, j: JointId) -> (Quat, Vec3) {
        if self.stamps[j] == self.now {
            return self.frames[j];
        }
        self.walk.clear();
        let mut k = j;
        let (mut r, mut t) = loop {
            match skel.parent(k) {
                None => {
                    let root = (pose.local[0], pose.root);
                    self.frames[k] = root;
                    self.stamps[k] = self.now;
                    break root;
                }
                Some(p) => {
                    self.walk.push(k);
                    if self.stamps[p] == self.now {
                        break self.frames[p];
                    }
                    k = p;
                }
            }
        };
        while let Some(k) = self.walk.pop() {
            (r, t) = (r * pose.local[k], t + r * skel.offsets()[k]);
            self.frames[k] = (r, t);
            self.stamps[k] = self.now;
        }
        (r, t)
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
        // A clear forgets even when the stamps wrap around.
        frames.now = u32::MAX;
        frames.stamps.fill(u32::MAX);
        pose.local[vt1] = Quat::from_rotation_x(0.3);
        frames.clear();
        let wrist = skel.joint("l_wrist").unwrap();
        let want = joint_world(&skel, &pose.local, pose.root, wrist);
        assert_eq!(bits(frames.get(&skel, &pose, wrist)), bits(want));
    }
}
